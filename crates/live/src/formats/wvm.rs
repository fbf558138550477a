//! Our own vehicle-motion packet: `WVM1` (64 bytes) and its authenticated form `WVM2` (80
//! bytes, the same body with a tag keyed by [`InputKey`]). The layout, the key policy and the
//! acceptance rules are specified in docs/protocols.md, "UDP vehicle input".
use nalgebra::Vector3;
use washout_cueing::VehicleMotion;
use washout_scenario::{MAX_ACCEL, MAX_OMEGA};

use crate::formats::key::{InputKey, TAG_LEN};
use crate::formats::packet::{f64_at, u32_at, AxisMap, PacketError};

/// Packet magic: the bytes `W V M 1` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"WVM1");
/// Magic of the authenticated packet: the bytes `W V M 2`.
pub const MAGIC_AUTH: u32 = u32::from_le_bytes(*b"WVM2");
/// Packet size, bytes.
pub const PACKET_LEN: usize = 64;
/// Size of an authenticated (`WVM2`) packet, bytes.
pub const AUTH_PACKET_LEN: usize = PACKET_LEN + TAG_LEN;
/// Largest accepted step of the sequence number from one accepted packet to the next while
/// the stream is live (10 s of a 100 Hz stream lost in between).
pub const MAX_SEQ_JUMP: u32 = 1000;
/// Names of the packet's six channels, in the order of [`crate::formats::packet::RawMotion::channels`].
pub const CHANNELS: [&str; 6] = ["ax", "ay", "az", "wx", "wy", "wz"];
/// The packet is in our vehicle frame: every channel maps to itself.
pub const DEFAULT_MAP: AxisMap = AxisMap::identity();

/// One decoded vehicle-motion packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionPacket {
    /// Sequence number.
    pub seq: u32,
    /// Sender time, s.
    pub t: f64,
    /// Acceleration without gravity (x forward, y left, z up), m/s².
    pub accel: [f64; 3],
    /// Angular velocity, rad/s.
    pub omega: [f64; 3],
}

impl MotionPacket {
    /// Encode into the 64-byte wire format.
    pub fn encode(&self) -> [u8; PACKET_LEN] {
        let mut b = [0u8; PACKET_LEN];
        b[0..4].copy_from_slice(&MAGIC.to_le_bytes());
        b[4..8].copy_from_slice(&self.seq.to_le_bytes());
        let vals = [
            self.t,
            self.accel[0],
            self.accel[1],
            self.accel[2],
            self.omega[0],
            self.omega[1],
            self.omega[2],
        ];
        for (i, v) in vals.iter().enumerate() {
            b[8 + 8 * i..16 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// Encode into the 80-byte authenticated `WVM2` format.
    pub fn encode_authenticated(&self, key: &InputKey) -> [u8; AUTH_PACKET_LEN] {
        let mut b = [0u8; AUTH_PACKET_LEN];
        b[..PACKET_LEN].copy_from_slice(&self.encode());
        b[0..4].copy_from_slice(&MAGIC_AUTH.to_le_bytes());
        let tag = key.tag(&b[..PACKET_LEN]);
        b[PACKET_LEN..].copy_from_slice(&tag);
        b
    }

    /// Decode and validate a `WVM1` packet (size, magic, finite values, plausibility ranges).
    pub fn decode(bytes: &[u8]) -> Result<MotionPacket, PacketError> {
        MotionPacket::decode_with(bytes, None)
    }

    /// Decode and validate under the key policy of the module documentation: with `key` only a
    /// `WVM2` packet with a valid tag, without one only `WVM1`.
    pub fn decode_with(bytes: &[u8], key: Option<&InputKey>) -> Result<MotionPacket, PacketError> {
        let magic = |b: &[u8]| {
            b.get(0..4)
                .map(|m| u32::from_le_bytes([m[0], m[1], m[2], m[3]]))
        };
        let body = match (key, bytes.len()) {
            (None, PACKET_LEN) => match magic(bytes) {
                Some(MAGIC) => bytes,
                Some(MAGIC_AUTH) => return Err(PacketError::Unauthenticated),
                _ => return Err(PacketError::BadMagic),
            },
            (None, AUTH_PACKET_LEN) if magic(bytes) == Some(MAGIC_AUTH) => {
                return Err(PacketError::Unauthenticated)
            }
            (Some(_), PACKET_LEN) if magic(bytes) == Some(MAGIC) => {
                return Err(PacketError::Unauthenticated)
            }
            (Some(k), AUTH_PACKET_LEN) => {
                if magic(bytes) != Some(MAGIC_AUTH) {
                    return Err(PacketError::BadMagic);
                }
                let (body, tag) = bytes.split_at(PACKET_LEN);
                if !k.verify(body, tag) {
                    return Err(PacketError::BadTag);
                }
                body
            }
            _ => return Err(PacketError::WrongSize),
        };
        MotionPacket::decode_body(body)
    }

    /// The fields of a 64-byte body whose magic has been checked.
    fn decode_body(bytes: &[u8]) -> Result<MotionPacket, PacketError> {
        let mut v = [0.0f64; 7];
        for (i, x) in v.iter_mut().enumerate() {
            *x = f64_at(bytes, 8 + 8 * i);
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(PacketError::NonFinite);
        }
        if v[1..4].iter().any(|a| a.abs() > MAX_ACCEL)
            || v[4..7].iter().any(|w| w.abs() > MAX_OMEGA)
        {
            return Err(PacketError::OutOfRange);
        }
        Ok(MotionPacket {
            seq: u32_at(bytes, 4),
            t: v[0],
            accel: [v[1], v[2], v[3]],
            omega: [v[4], v[5], v[6]],
        })
    }

    /// The vehicle motion it carries.
    pub fn motion(&self) -> VehicleMotion {
        VehicleMotion::from_acceleration(Vector3::from(self.accel), Vector3::from(self.omega))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A valid packet with sequence number `seq`.
    pub(crate) fn packet(seq: u32) -> MotionPacket {
        MotionPacket {
            seq,
            t: 1.5,
            accel: [1.0, -2.0, 0.25],
            omega: [0.1, -0.2, 0.3],
        }
    }

    #[test]
    fn packet_layout_is_little_endian_at_the_documented_offsets() {
        let b = packet(7).encode();
        assert_eq!(&b[0..4], b"WVM1");
        assert_eq!(&b[4..8], &[7, 0, 0, 0]);
        assert_eq!(&b[8..16], &1.5f64.to_le_bytes());
        assert_eq!(&b[24..32], &(-2.0f64).to_le_bytes());
        assert_eq!(&b[56..64], &0.3f64.to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Ok(packet(7)));
        let m = packet(7).motion();
        assert_eq!(m.specific_force.z, 0.25 + washout_kinematics::G);
    }

    #[test]
    fn bad_packets_are_rejected() {
        let good = packet(1).encode();
        assert_eq!(
            MotionPacket::decode(&good[..63]),
            Err(PacketError::WrongSize)
        );
        let mut long = [0u8; 65];
        long[..64].copy_from_slice(&good);
        assert_eq!(MotionPacket::decode(&long), Err(PacketError::WrongSize));
        let mut b = good;
        b[0] = b'X';
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::BadMagic));
        let mut b = good;
        b[16..24].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::NonFinite));
        let mut b = good;
        b[48..56].copy_from_slice(&10.5f64.to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::OutOfRange));
        let mut b = good;
        b[32..40].copy_from_slice(&(-50.5f64).to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::OutOfRange));
    }

    /// A valid key.
    pub(crate) fn key() -> InputKey {
        InputKey::new(b"0123456789abcdef0123456789abcdef").unwrap()
    }

    #[test]
    fn authenticated_packet_tag_matches_an_independent_hmac() {
        // Tag computed with Python's hmac/hashlib (HMAC-SHA-256, first 16 bytes) over the
        // packet(7) body with the magic WVM2.
        let b = packet(7).encode_authenticated(&key());
        assert_eq!(&b[0..4], b"WVM2");
        assert_eq!(&b[4..64], &packet(7).encode()[4..64]);
        let hex: String = b[64..].iter().map(|x| format!("{x:02x}")).collect();
        assert_eq!(hex, "3d8e66bfbec1c7d6bf3ef8bc1a0bb5ec");
        assert_eq!(MotionPacket::decode_with(&b, Some(&key())), Ok(packet(7)));
        // Every single-bit flip anywhere is refused.
        for i in 0..AUTH_PACKET_LEN {
            let mut t = b;
            t[i] ^= 0x10;
            assert!(
                MotionPacket::decode_with(&t, Some(&key())).is_err(),
                "byte {i}"
            );
        }
        // The policy: no WVM1 with a key, no WVM2 without.
        let plain = packet(7).encode();
        assert_eq!(
            MotionPacket::decode_with(&plain, Some(&key())),
            Err(PacketError::Unauthenticated)
        );
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::Unauthenticated));
        let other = InputKey::new(b"another key of 16+ bytes").unwrap();
        assert_eq!(
            MotionPacket::decode_with(&b, Some(&other)),
            Err(PacketError::BadTag)
        );
        assert!(InputKey::new(b"short").is_err());
    }

    #[cfg(unix)]
    #[test]
    fn key_files_must_be_private_and_long_enough() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("washout-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("input.key");
        std::fs::write(&path, "0123456789abcdef0123456789abcdef\n").unwrap();
        let mode =
            |m: u32| std::fs::set_permissions(&path, std::fs::Permissions::from_mode(m)).unwrap();
        mode(0o644);
        let e = InputKey::from_file(&path).unwrap_err().to_string();
        assert!(e.contains("readable by group or others (mode 644)"), "{e}");
        mode(0o600);
        // The trailing newline is not part of the key: tags match the in-memory key.
        let k = InputKey::from_file(&path).unwrap();
        assert_eq!(
            packet(1).encode_authenticated(&k),
            packet(1).encode_authenticated(&key())
        );
        std::fs::write(&path, "short\n").unwrap();
        let e = InputKey::from_file(&path).unwrap_err().to_string();
        assert!(e.contains("5 bytes long: at least 16"), "{e}");
        let e = InputKey::from_file(&dir.join("missing.key"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.key"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn random_payloads_with_the_right_magic_do_not_pass_the_key() {
        // The defect: 60 random bytes behind the magic were taken as motion.
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut accepted_plain = 0;
        for _ in 0..2000 {
            let mut b = [0u8; AUTH_PACKET_LEN];
            b[0..4].copy_from_slice(b"WVM2");
            for byte in b[4..].iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *byte = x as u8;
            }
            assert!(MotionPacket::decode_with(&b, Some(&key())).is_err());
            let mut p = [0u8; PACKET_LEN];
            p.copy_from_slice(&b[..PACKET_LEN]);
            p[0..4].copy_from_slice(b"WVM1");
            accepted_plain += MotionPacket::decode(&p).is_ok() as u32;
        }
        // Without a key some such payloads decode (small floats are plausible): that is why
        // the key exists. The count shows the test exercises the case.
        assert!(accepted_plain > 0);
    }
}
