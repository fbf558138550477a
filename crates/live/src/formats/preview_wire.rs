//! The preview datagram `WVP1` (`WVP2` keyed): the host's predicted vehicle motion over the
//! next seconds, on the same socket and from the same sender as the motion packets, decoded by
//! the drive and encoded by `washout send --preview-s`. The layout and the key policy are
//! specified in docs/protocols.md, "Preview channel".
use crate::formats::key::{InputKey, TAG_LEN};
use crate::formats::packet::{f64_at, u32_at, PacketError};
use crate::preview::{PreviewFrame, MAX_SAMPLES};

/// Magic of a plain preview.
pub const PREVIEW_MAGIC: [u8; 4] = *b"WVP1";
/// Magic of a keyed preview.
pub const PREVIEW_MAGIC_AUTH: [u8; 4] = *b"WVP2";
/// Header size, bytes.
pub const HEADER_LEN: usize = 32;
/// Size of one sample, bytes.
pub const SAMPLE_LEN: usize = 48;
/// Largest preview datagram (128 samples, keyed), bytes.
pub const MAX_PREVIEW_LEN: usize = HEADER_LEN + SAMPLE_LEN * MAX_SAMPLES + TAG_LEN;

/// Is this datagram a preview (by its magic)?
pub fn is_preview(b: &[u8]) -> bool {
    b.len() >= 4 && (b[0..4] == PREVIEW_MAGIC || b[0..4] == PREVIEW_MAGIC_AUTH)
}

/// A decoded preview header; the samples are in the caller's buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewHeader {
    /// Sequence number.
    pub seq: u32,
    /// Sender time of sample 0, s.
    pub t0: f64,
    /// Sample interval, s.
    pub interval: f64,
    /// Samples decoded into the buffer.
    pub count: usize,
}

/// Decode a preview into `samples` (at least [`MAX_SAMPLES`] long) under the key policy of
/// `WVM1`/`WVM2` (with a key only a keyed preview with a valid tag, without one only `WVP1`).
/// Ranges (interval, values) are checked by the channel ([`crate::preview`]).
pub fn decode_preview(
    b: &[u8],
    key: Option<&InputKey>,
    samples: &mut [[f64; 6]],
) -> Result<PreviewHeader, PacketError> {
    if b.len() < HEADER_LEN {
        return Err(PacketError::WrongSize);
    }
    let keyed = b[0..4] == PREVIEW_MAGIC_AUTH;
    if !keyed && b[0..4] != PREVIEW_MAGIC {
        return Err(PacketError::BadMagic);
    }
    if keyed != key.is_some() {
        return Err(PacketError::Unauthenticated);
    }
    let count = u32_at(b, 24) as usize;
    let tag = if keyed { TAG_LEN } else { 0 };
    if count == 0 || count > MAX_SAMPLES || b.len() != HEADER_LEN + SAMPLE_LEN * count + tag {
        return Err(PacketError::WrongSize);
    }
    if let Some(k) = key {
        let (body, t) = b.split_at(b.len() - tag);
        if !k.verify(body, t) {
            return Err(PacketError::BadTag);
        }
    }
    let (t0, interval) = (f64_at(b, 8), f64_at(b, 16));
    if !(t0.is_finite() && interval.is_finite()) {
        return Err(PacketError::NonFinite);
    }
    for (i, s) in samples.iter_mut().take(count).enumerate() {
        for (c, v) in s.iter_mut().enumerate() {
            *v = f64_at(b, HEADER_LEN + SAMPLE_LEN * i + 8 * c);
            if !v.is_finite() {
                return Err(PacketError::NonFinite);
            }
        }
    }
    Ok(PreviewHeader {
        seq: u32_at(b, 4),
        t0,
        interval,
        count,
    })
}

/// Encode a preview (the sender, `washout send`).
pub fn encode_preview(seq: u32, frame: &PreviewFrame<'_>, key: Option<&InputKey>) -> Vec<u8> {
    let n = frame.samples.len();
    let mut b = Vec::with_capacity(MAX_PREVIEW_LEN);
    b.extend_from_slice(if key.is_some() {
        &PREVIEW_MAGIC_AUTH
    } else {
        &PREVIEW_MAGIC
    });
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&frame.t0.to_le_bytes());
    b.extend_from_slice(&frame.interval.to_le_bytes());
    b.extend_from_slice(&(n as u32).to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    for s in frame.samples {
        for v in s {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    if let Some(k) = key {
        let tag = k.tag(&b);
        b.extend_from_slice(&tag);
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::formats::wvm::tests::key;

    #[test]
    fn layout_by_hand_and_round_trip() {
        // Two samples built byte by byte from the documented layout.
        let mut b = Vec::new();
        b.extend_from_slice(b"WVP1");
        b.extend_from_slice(&9u32.to_le_bytes());
        b.extend_from_slice(&12.5f64.to_le_bytes());
        b.extend_from_slice(&0.05f64.to_le_bytes());
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(&[0; 4]);
        for i in 0..12 {
            b.extend_from_slice(&(i as f64).to_le_bytes());
        }
        let mut buf = [[0.0; 6]; MAX_SAMPLES];
        let h = decode_preview(&b, None, &mut buf).unwrap();
        assert_eq!(
            h,
            PreviewHeader {
                seq: 9,
                t0: 12.5,
                interval: 0.05,
                count: 2
            }
        );
        assert_eq!(buf[0], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(buf[1][5], 11.0);
        let frame = PreviewFrame {
            t0: 12.5,
            interval: 0.05,
            samples: &buf[..2],
        };
        assert_eq!(encode_preview(9, &frame, None), b);
        // Keyed: WVP2 with a tag; every bit flip is refused; the policy as for WVM1/WVM2.
        let k = encode_preview(9, &frame, Some(&key()));
        assert_eq!(&k[0..4], b"WVP2");
        assert_eq!(k.len(), b.len() + 16);
        assert!(decode_preview(&k, Some(&key()), &mut buf).is_ok());
        for i in 0..k.len() {
            let mut t = k.clone();
            t[i] ^= 0x04;
            assert!(
                decode_preview(&t, Some(&key()), &mut buf).is_err(),
                "byte {i}"
            );
        }
        assert_eq!(
            decode_preview(&b, Some(&key()), &mut buf),
            Err(PacketError::Unauthenticated)
        );
        assert_eq!(
            decode_preview(&k, None, &mut buf),
            Err(PacketError::Unauthenticated)
        );
    }

    #[test]
    fn bad_previews_are_refused() {
        let s = [[0.0; 6]; 3];
        let frame = PreviewFrame {
            t0: 0.0,
            interval: 0.1,
            samples: &s,
        };
        let good = encode_preview(1, &frame, None);
        let mut buf = [[0.0; 6]; MAX_SAMPLES];
        assert_eq!(
            decode_preview(&good[..good.len() - 1], None, &mut buf),
            Err(PacketError::WrongSize)
        );
        let mut b = good.clone();
        b[24] = 4; // count 4 with 3 samples
        assert_eq!(
            decode_preview(&b, None, &mut buf),
            Err(PacketError::WrongSize)
        );
        let mut b = good.clone();
        b[24] = 0;
        assert_eq!(
            decode_preview(&b, None, &mut buf),
            Err(PacketError::WrongSize)
        );
        let mut b = good.clone();
        b[40..48].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(
            decode_preview(&b, None, &mut buf),
            Err(PacketError::NonFinite)
        );
        let mut b = good;
        b[3] = b'3';
        assert_eq!(
            decode_preview(&b, None, &mut buf),
            Err(PacketError::BadMagic)
        );
    }
}
