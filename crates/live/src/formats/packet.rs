//! What the input formats share: why a datagram is rejected ([`PacketError`]), a datagram
//! decoded into its publisher's channels ([`RawMotion`]) and the mapping of those channels onto
//! our vehicle frame ([`AxisMap`]; docs/protocols.md, "Simulator inputs").

/// Why a datagram was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    /// Not a size of the format.
    #[error("wrong size")]
    WrongSize,
    /// Not the format's magic.
    #[error("wrong magic")]
    BadMagic,
    /// A NaN or infinite field.
    #[error("non-finite field")]
    NonFinite,
    /// A component beyond [`washout_scenario::MAX_ACCEL`] or [`washout_scenario::MAX_OMEGA`].
    #[error("value out of range")]
    OutOfRange,
    /// A plain packet while a key is configured, or a keyed packet without one.
    #[error("unauthenticated")]
    Unauthenticated,
    /// A keyed packet whose tag does not match.
    #[error("bad authentication tag")]
    BadTag,
}

/// Our channel `i` (`ax, ay, az, wx, wy, wz` of the vehicle frame) is `sign · raw[src]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisMap {
    /// Per output channel: the source channel's index and the sign (±1).
    pub src: [(usize, f64); 6],
}

/// Our channel names, the keys of a URL query.
pub const OUR_CHANNELS: [&str; 6] = ["ax", "ay", "az", "wx", "wy", "wz"];

impl AxisMap {
    /// Every channel to itself.
    pub const fn identity() -> AxisMap {
        AxisMap {
            src: [(0, 1.0), (1, 1.0), (2, 1.0), (3, 1.0), (4, 1.0), (5, 1.0)],
        }
    }

    /// Acceleration (without gravity, m/s²) and angular velocity (rad/s) in our frame.
    pub fn apply(&self, raw: &[f64; 6]) -> ([f64; 3], [f64; 3]) {
        let v = |i: usize| self.src[i].1 * raw[self.src[i].0];
        ([v(0), v(1), v(2)], [v(3), v(4), v(5)])
    }
}

/// One telemetry datagram, decoded into the publisher's vehicle frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawMotion {
    /// A sequence number when the format has one (OutSim: its time in ms).
    pub seq: Option<u32>,
    /// The sender's time when the format has one, s.
    pub t: Option<f64>,
    /// The six source channels (`CHANNELS` of the format's module).
    pub channels: [f64; 6],
}

/// The little-endian f32 at byte `o` of `b`, widened.
pub(crate) fn f32_at(b: &[u8], o: usize) -> f64 {
    f64::from(f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]))
}

/// The little-endian f64 at byte `o` of `b`.
pub(crate) fn f64_at(b: &[u8], o: usize) -> f64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[o..o + 8]);
    f64::from_le_bytes(w)
}

/// The little-endian u32 at byte `o` of `b`.
pub(crate) fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
