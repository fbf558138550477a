//! BeamNG's MotionSim packet (`BNG1`, 88 bytes), decoded for `beamng://ADDR` and encoded by
//! `washout send --format beamng`; the layout and the axes are specified in docs/protocols.md,
//! "Simulator inputs".
use nalgebra::Vector3;

use crate::formats::packet::{f32_at, AxisMap, PacketError, RawMotion};

/// Size of a BeamNG MotionSim packet: the magic and 21 little-endian f32.
pub const BEAMNG_LEN: usize = 88;
/// Magic of a BeamNG MotionSim packet, the ASCII bytes `BNG1`.
pub const BEAMNG_MAGIC: [u8; 4] = *b"BNG1";
/// Names of the packet's six channels used, in the order of [`RawMotion::channels`].
pub const CHANNELS: [&str; 6] = ["accX", "accY", "accZ", "rollRate", "pitchRate", "yawRate"];
/// The default mapping onto our vehicle frame: BeamNG's vehicle frame has forward along −y and
/// up along +z, so +x is left (right-handed); `accX = −sensorX` etc. is the acceleration
/// without gravity.
pub const DEFAULT_MAP: AxisMap = AxisMap {
    src: [(1, -1.0), (0, 1.0), (2, 1.0), (3, 1.0), (4, 1.0), (5, 1.0)],
};

/// Decode a BeamNG MotionSim packet (88 bytes: `BNG1`, then position, velocity, acceleration,
/// up vector, roll/pitch/yaw angles, rates and angular accelerations, 3 × f32 each). Only the
/// acceleration (bytes 28..40) and the rates (bytes 64..76) are used.
pub fn decode_beamng(b: &[u8]) -> Result<RawMotion, PacketError> {
    if b.len() != BEAMNG_LEN {
        return Err(PacketError::WrongSize);
    }
    if b[0..4] != BEAMNG_MAGIC {
        return Err(PacketError::BadMagic);
    }
    let c = [
        f32_at(b, 28),
        f32_at(b, 32),
        f32_at(b, 36),
        f32_at(b, 64),
        f32_at(b, 68),
        f32_at(b, 72),
    ];
    if c.iter().any(|x| !x.is_finite()) {
        return Err(PacketError::NonFinite);
    }
    Ok(RawMotion {
        seq: None,
        t: None,
        channels: c,
    })
}

/// BeamNG MotionSim packet for acceleration `a` (without gravity, our frame) and rates `w`:
/// the inverse of [`DEFAULT_MAP`] (`accX = ay`, `accY = −ax`, `accZ = az`, rates as they
/// are), up vector +z, other fields zero.
pub fn encode_beamng(a: &Vector3<f64>, w: &Vector3<f64>) -> [u8; BEAMNG_LEN] {
    let mut f = [0.0f32; 21];
    f[6] = a.y as f32;
    f[7] = -a.x as f32;
    f[8] = a.z as f32;
    f[11] = 1.0;
    f[15] = w.x as f32;
    f[16] = w.y as f32;
    f[17] = w.z as f32;
    let mut b = [0u8; BEAMNG_LEN];
    b[0..4].copy_from_slice(&BEAMNG_MAGIC);
    for (i, v) in f.iter().enumerate() {
        b[4 + 4 * i..8 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    b
}
