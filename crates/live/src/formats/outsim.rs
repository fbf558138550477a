//! Live for Speed's OutSim packet (64 bytes, or 68 with `OutSim ID`), decoded for
//! `outsim://ADDR` and encoded by `washout send --format outsim`; the layout, the frames and
//! the rotation are specified in docs/protocols.md, "Simulator inputs".
use nalgebra::{Matrix3, Vector3};

use crate::formats::packet::{f32_at, AxisMap, PacketError, RawMotion};

/// Size of a Live for Speed OutSim packet without the optional ID.
pub const OUTSIM_LEN: usize = 64;
/// Size of an OutSim packet with the optional ID (`OutSim ID` non-zero in LFS's cfg.txt).
pub const OUTSIM_ID_LEN: usize = 68;
/// Names of the six channels after the rotation into LFS's car frame (X right, Y forward,
/// Z up), in the order of [`RawMotion::channels`].
pub const CHANNELS: [&str; 6] = ["ax", "ay", "az", "wx", "wy", "wz"];
/// The default mapping from LFS's car frame (X right, Y forward, Z up) onto ours: x = Y,
/// y = −X, z = Z.
pub const DEFAULT_MAP: AxisMap = AxisMap {
    src: [(1, 1.0), (0, -1.0), (2, 1.0), (4, 1.0), (3, -1.0), (5, 1.0)],
};

/// The rotation from LFS's car frame (X right, Y forward, Z up) to its world frame for heading
/// `h` (about Z, anticlockwise from above), pitch `p` (about X, anticlockwise seen from the
/// right) and roll `r` (about Y, anticlockwise seen from the front), applied in that order:
/// `R = Rz(h) · Rx(p) · Ry(r)`.
pub fn outsim_rotation(h: f64, p: f64, r: f64) -> Matrix3<f64> {
    let (sh, ch) = h.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sr, cr) = r.sin_cos();
    let rz = Matrix3::new(ch, -sh, 0.0, sh, ch, 0.0, 0.0, 0.0, 1.0);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp);
    let ry = Matrix3::new(cr, 0.0, sr, 0.0, 1.0, 0.0, -sr, 0.0, cr);
    rz * rx * ry
}

/// Decode a Live for Speed OutSim packet (64 bytes, or 68 with the optional ID): `Time` (u32,
/// ms), `AngVel` (3 × f32, rad/s), `Heading`, `Pitch`, `Roll` (f32, rad), `Accel` (3 × f32,
/// m/s²), `Vel` (3 × f32, m/s), `Pos` (3 × i32, 1 m = 65536), [`ID` (i32)]. The world-frame
/// acceleration and angular velocity are rotated into the car frame ([`outsim_rotation`]).
pub fn decode_outsim(b: &[u8]) -> Result<RawMotion, PacketError> {
    if b.len() != OUTSIM_LEN && b.len() != OUTSIM_ID_LEN {
        return Err(PacketError::WrongSize);
    }
    let time = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let w = Vector3::new(f32_at(b, 4), f32_at(b, 8), f32_at(b, 12));
    let (h, p, r) = (f32_at(b, 16), f32_at(b, 20), f32_at(b, 24));
    let a = Vector3::new(f32_at(b, 28), f32_at(b, 32), f32_at(b, 36));
    if !(w.iter().chain(a.iter()).all(|x| x.is_finite())
        && h.is_finite()
        && p.is_finite()
        && r.is_finite())
    {
        return Err(PacketError::NonFinite);
    }
    let rt = outsim_rotation(h, p, r).transpose();
    let (ac, wc) = (rt * a, rt * w);
    Ok(RawMotion {
        seq: Some(time),
        t: Some(f64::from(time) * 1e-3),
        channels: [ac.x, ac.y, ac.z, wc.x, wc.y, wc.z],
    })
}

/// Live for Speed OutSim packet at time `t` (s) with heading `heading` (rad, level road):
/// acceleration and angular velocity rotated from our vehicle frame into LFS's car frame
/// (X right = −y, Y forward = x, Z up) and then into its world frame.
pub fn encode_outsim(t: f64, heading: f64, a: &Vector3<f64>, w: &Vector3<f64>) -> [u8; OUTSIM_LEN] {
    let r = outsim_rotation(heading, 0.0, 0.0);
    let car = |v: &Vector3<f64>| Vector3::new(-v.y, v.x, v.z);
    let (aw, ww) = (r * car(a), r * car(w));
    let mut b = [0u8; OUTSIM_LEN];
    let ms = (t * 1e3).round().clamp(0.0, u32::MAX as f64) as u32;
    b[0..4].copy_from_slice(&ms.to_le_bytes());
    let floats = [
        ww.x, ww.y, ww.z, heading, 0.0, 0.0, aw.x, aw.y, aw.z, 0.0, 0.0, 0.0,
    ];
    for (i, v) in floats.iter().enumerate() {
        b[4 + 4 * i..8 + 4 * i].copy_from_slice(&(*v as f32).to_le_bytes());
    }
    b
}
