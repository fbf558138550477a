//! The `--udp-input URL` of `washout drive`: its scheme chooses the format, its query the
//! mapping of the format's channels onto our vehicle frame (docs/protocols.md, "Simulator
//! inputs"):
//!
//! * `wvm1://ADDR` or a bare `ADDR`: our own `WVM1`/`WVM2` packet ([`crate::formats::wvm`]);
//! * `beamng://ADDR`: BeamNG's MotionSim packet ([`crate::formats::beamng`]);
//! * `outsim://ADDR`: Live for Speed's OutSim packet ([`crate::formats::outsim`]).
//!
//! Each publisher's channels are first brought into its own vehicle frame (for OutSim: rotated
//! into the car), then mapped onto ours (x forward, y left, z up) by an [`AxisMap`]: every
//! output channel is one of the format's channels with a sign. The defaults follow the
//! publishers' documentation; the query changes them, e.g.
//! `beamng://0.0.0.0:4444?wx=-rollRate&wy=-pitchRate`.
use std::net::SocketAddr;
use std::str::FromStr;

use crate::formats::packet::{AxisMap, OUR_CHANNELS};
use crate::formats::{beamng, outsim, wvm};

/// Which telemetry a `--udp-input` socket decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFormat {
    /// Our `WVM1` (or keyed `WVM2`) packet.
    Wvm1,
    /// BeamNG MotionSim (`BNG1`).
    BeamNg,
    /// Live for Speed OutSim.
    OutSim,
}

impl InputFormat {
    /// The URL scheme.
    pub fn scheme(self) -> &'static str {
        match self {
            InputFormat::Wvm1 => "wvm1",
            InputFormat::BeamNg => "beamng",
            InputFormat::OutSim => "outsim",
        }
    }

    /// Names of the format's six source channels (after the frame rotation for OutSim), in the
    /// order of [`crate::formats::packet::RawMotion::channels`].
    pub fn channel_names(self) -> [&'static str; 6] {
        match self {
            InputFormat::Wvm1 => wvm::CHANNELS,
            InputFormat::BeamNg => beamng::CHANNELS,
            InputFormat::OutSim => outsim::CHANNELS,
        }
    }

    /// The default mapping onto our vehicle frame (docs/protocols.md, "Simulator inputs").
    pub fn default_map(self) -> AxisMap {
        match self {
            InputFormat::Wvm1 => wvm::DEFAULT_MAP,
            InputFormat::BeamNg => beamng::DEFAULT_MAP,
            InputFormat::OutSim => outsim::DEFAULT_MAP,
        }
    }
}

/// `--udp-input`: format, address and axis mapping.
#[derive(Debug, Clone, PartialEq)]
pub struct InputUrl {
    /// The decoder.
    pub format: InputFormat,
    /// The address to listen on.
    pub addr: SocketAddr,
    /// Source channels → our vehicle frame.
    pub map: AxisMap,
}

impl std::fmt::Display for InputUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}://{}", self.format.scheme(), self.addr)
    }
}

/// Why a `--udp-input` URL was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--udp-input {url}: {problem}")]
pub struct InputUrlError {
    /// The URL given.
    pub url: String,
    /// What is wrong with it.
    pub problem: InputUrlProblem,
}

/// What is wrong with a `--udp-input` URL.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputUrlProblem {
    /// A scheme other than `wvm1`, `beamng`, `outsim`.
    #[error("unknown scheme `{0}` (wvm1, beamng or outsim)")]
    Scheme(String),
    /// The address does not parse.
    #[error("address `{addr}`: {source}")]
    Address {
        /// The address given.
        addr: String,
        /// Cause.
        source: std::net::AddrParseError,
    },
    /// A query pair without `=`.
    #[error("`{0}` is not OURS=[-]SOURCE")]
    Pair(String),
    /// A key that is not one of our channels.
    #[error("`{0}` is not one of {OUR_CHANNELS:?}")]
    Ours(String),
    /// A value that is not one of the format's channels.
    #[error("`{name}` is not a {scheme} channel ({names:?})")]
    Source {
        /// The channel named.
        name: String,
        /// The format's scheme.
        scheme: &'static str,
        /// The format's channels.
        names: [&'static str; 6],
    },
}

impl FromStr for InputUrl {
    type Err = InputUrlError;

    /// `ADDR`, `wvm1://ADDR`, `beamng://ADDR[?MAP]` or `outsim://ADDR[?MAP]`, MAP being
    /// `&`-separated `OURS=[-]SOURCE` pairs (`OURS` one of `ax ay az wx wy wz`, `SOURCE` one
    /// of the format's channel names); channels not named keep their default.
    fn from_str(s: &str) -> Result<InputUrl, InputUrlError> {
        let err = |problem| InputUrlError {
            url: s.to_string(),
            problem,
        };
        let (format, rest) = match s.split_once("://") {
            None => (InputFormat::Wvm1, s),
            Some(("wvm1", r)) => (InputFormat::Wvm1, r),
            Some(("beamng", r)) => (InputFormat::BeamNg, r),
            Some(("outsim", r)) => (InputFormat::OutSim, r),
            Some((other, _)) => return Err(err(InputUrlProblem::Scheme(other.to_string()))),
        };
        let (addr, query) = rest.split_once('?').unwrap_or((rest, ""));
        let addr: SocketAddr = addr.parse().map_err(|source| {
            err(InputUrlProblem::Address {
                addr: addr.to_string(),
                source,
            })
        })?;
        let mut map = format.default_map();
        let names = format.channel_names();
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| err(InputUrlProblem::Pair(pair.to_string())))?;
            let out = OUR_CHANNELS
                .iter()
                .position(|c| *c == key)
                .ok_or_else(|| err(InputUrlProblem::Ours(key.to_string())))?;
            let (sign, name) = match value.strip_prefix('-') {
                Some(n) => (-1.0, n),
                None => (1.0, value.strip_prefix('+').unwrap_or(value)),
            };
            let src = names.iter().position(|c| *c == name).ok_or_else(|| {
                err(InputUrlProblem::Source {
                    name: name.to_string(),
                    scheme: format.scheme(),
                    names,
                })
            })?;
            map.src[out] = (src, sign);
        }
        Ok(InputUrl { format, addr, map })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::beamng::{decode_beamng, encode_beamng, BEAMNG_LEN};
    use crate::formats::outsim::{
        decode_outsim, encode_outsim, outsim_rotation, OUTSIM_ID_LEN, OUTSIM_LEN,
    };
    use crate::formats::packet::PacketError;
    use nalgebra::Vector3;
    use washout_kinematics::G;

    // Packets are built byte by byte from the publishers' layouts (not with an encoder of ours).

    /// A BNG1 packet: magic, then 21 f32 at offset 4 + 4 i.
    fn bng1(fields: &[(usize, f32)]) -> Vec<u8> {
        let mut b = Vec::with_capacity(88);
        b.extend_from_slice(b"BNG1");
        for i in 0..21 {
            let v = fields.iter().find(|(k, _)| *k == i).map_or(0.0, |f| f.1);
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }

    // Field indices of the BNG1 struct (after the magic).
    const ACC_X: usize = 6;
    const ACC_Y: usize = 7;
    const UP_Z: usize = 11;
    const ROLL_RATE: usize = 15;
    const YAW_RATE: usize = 17;

    fn decode(url: &str, b: &[u8]) -> ([f64; 3], [f64; 3]) {
        let u: InputUrl = url.parse().unwrap();
        let raw = match u.format {
            InputFormat::BeamNg => decode_beamng(b),
            InputFormat::OutSim => decode_outsim(b),
            InputFormat::Wvm1 => unreachable!(),
        }
        .unwrap();
        u.map.apply(&raw.channels)
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() < 1e-5)
    }

    #[test]
    fn beamng_braking_left_turn_and_left_roll() {
        let url = "beamng://127.0.0.1:4444";
        // Braking at 6 m/s²: the car's acceleration points to its rear, BeamNG's +y.
        let b = bng1(&[(ACC_Y, 6.0), (UP_Z, 1.0)]);
        assert_eq!(b.len(), BEAMNG_LEN);
        let (a, w) = decode(url, &b);
        assert!(close(a, [-6.0, 0.0, 0.0]), "{a:?}");
        assert!(close(w, [0.0; 3]));
        // A left turn: centripetal acceleration to the left (BeamNG's +x), yaw rate positive.
        let (a, w) = decode(url, &bng1(&[(ACC_X, 4.0), (YAW_RATE, 0.3)]));
        assert!(close(a, [0.0, 4.0, 0.0]), "{a:?}");
        assert!(close(w, [0.0, 0.0, 0.3]), "{w:?}");
        // A left roll (left side down) is a negative roll rate in our frame; with BeamNG's rate
        // sign undocumented the default passes rollRate through, the query flips it.
        let (_, w) = decode(url, &bng1(&[(ROLL_RATE, -0.2)]));
        assert!(close(w, [-0.2, 0.0, 0.0]), "{w:?}");
        let (_, w) = decode(
            "beamng://127.0.0.1:4444?wx=-rollRate",
            &bng1(&[(ROLL_RATE, 0.2)]),
        );
        assert!(close(w, [-0.2, 0.0, 0.0]), "{w:?}");
    }

    #[test]
    fn beamng_rejects_bad_packets() {
        let good = bng1(&[]);
        assert_eq!(decode_beamng(&good[..87]), Err(PacketError::WrongSize));
        let mut b = good.clone();
        b[3] = b'2';
        assert_eq!(decode_beamng(&b), Err(PacketError::BadMagic));
        let mut b = good.clone();
        b[28..32].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(decode_beamng(&b), Err(PacketError::NonFinite));
        // Unused fields (the position) may hold anything finite or not.
        let mut b = good;
        b[4..8].copy_from_slice(&f32::INFINITY.to_le_bytes());
        assert!(decode_beamng(&b).is_ok());
    }

    /// An OutSim packet: Time, AngVel, Heading, Pitch, Roll, Accel, Vel, Pos[, ID].
    fn outsim(time: u32, w: [f32; 3], hpr: [f32; 3], acc: [f32; 3], id: Option<i32>) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&time.to_le_bytes());
        for v in w.iter().chain(hpr.iter()).chain(acc.iter()) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [0.0f32, 25.0, 0.0] {
            b.extend_from_slice(&v.to_le_bytes()); // Vel
        }
        for v in [65536i32 * 10, -65536 * 3, 0] {
            b.extend_from_slice(&v.to_le_bytes()); // Pos
        }
        if let Some(id) = id {
            b.extend_from_slice(&id.to_le_bytes());
        }
        b
    }

    #[test]
    fn outsim_braking_rotated_by_the_heading() {
        let url = "outsim://127.0.0.1:4123";
        use std::f32::consts::FRAC_PI_2;
        // Heading 0: the car faces world +Y. Braking at 5 m/s²: world acceleration −Y.
        let b = outsim(1000, [0.0; 3], [0.0; 3], [0.0, -5.0, 0.0], None);
        assert_eq!(b.len(), OUTSIM_LEN);
        let (a, _) = decode(url, &b);
        assert!(close(a, [-5.0, 0.0, 0.0]), "{a:?}");
        // Heading +90° (anticlockwise from above): the car faces world −X; braking is then a
        // world acceleration +X, the same braking in the car.
        let b = outsim(
            1010,
            [0.0; 3],
            [FRAC_PI_2, 0.0, 0.0],
            [5.0, 0.0, 0.0],
            Some(7),
        );
        assert_eq!(b.len(), OUTSIM_ID_LEN);
        let (a, _) = decode(url, &b);
        assert!(close(a, [-5.0, 0.0, 0.0]), "{a:?}");
        let raw = decode_outsim(&b).unwrap();
        assert_eq!((raw.seq, raw.t), (Some(1010), Some(1.01)));
    }

    #[test]
    fn outsim_left_turn_and_left_roll() {
        let url = "outsim://127.0.0.1:4123";
        use std::f32::consts::PI;
        // Facing world −Y (heading 180°), turning left: the centripetal acceleration points to
        // the car's left, which is world +X; the yaw rate is anticlockwise from above, +Z.
        let (a, w) = decode(
            url,
            &outsim(0, [0.0, 0.0, 0.4], [PI, 0.0, 0.0], [3.0, 0.0, 0.0], None),
        );
        assert!(close(a, [0.0, 3.0, 0.0]), "{a:?}");
        assert!(close(w, [0.0, 0.0, 0.4]), "{w:?}");
        // A left roll (left side down) while facing world +Y: the rotation is about the forward
        // axis, clockwise seen from the front, i.e. −Y in the world; ours: negative roll rate.
        let (_, w) = decode(url, &outsim(0, [0.0, -0.25, 0.0], [0.0; 3], [0.0; 3], None));
        assert!(close(w, [-0.25, 0.0, 0.0]), "{w:?}");
        // The same roll rate with the car already rolled 0.1 rad to the left and pitched: the
        // body rate about the car's own forward axis is unchanged.
        let r = outsim_rotation(0.3, 0.05, -0.1);
        let fwd = r * Vector3::new(0.0, 1.0, 0.0);
        let wf = fwd * -0.25;
        let b = outsim(
            0,
            [wf.x as f32, wf.y as f32, wf.z as f32],
            [0.3, 0.05, -0.1],
            [0.0; 3],
            None,
        );
        let (_, w) = decode(url, &b);
        assert!(close(w, [-0.25, 0.0, 0.0]), "{w:?}");
        // Gravity: at rest OutSim's acceleration is zero (gravity excluded), so f_z = G.
        let (a, _) = decode(url, &outsim(0, [0.0; 3], [0.0; 3], [0.0; 3], None));
        let f =
            washout_cueing::VehicleMotion::from_acceleration(Vector3::from(a), Vector3::zeros());
        assert!((f.specific_force.z - G).abs() < 1e-12);
    }

    #[test]
    fn outsim_rejects_bad_packets() {
        let good = outsim(0, [0.0; 3], [0.0; 3], [0.0; 3], None);
        assert_eq!(decode_outsim(&good[..63]), Err(PacketError::WrongSize));
        let mut long = good.clone();
        long.extend_from_slice(&[0; 8]);
        assert_eq!(decode_outsim(&long), Err(PacketError::WrongSize));
        let mut b = good;
        b[16..20].copy_from_slice(&f32::NAN.to_le_bytes()); // heading
        assert_eq!(decode_outsim(&b), Err(PacketError::NonFinite));
    }

    #[test]
    fn urls_parse_with_defaults_and_overrides() {
        let u: InputUrl = "127.0.0.1:9000".parse().unwrap();
        assert_eq!(u.format, InputFormat::Wvm1);
        assert_eq!(u.map, AxisMap::identity());
        let u: InputUrl = "wvm1://127.0.0.1:9000".parse().unwrap();
        assert_eq!(u.format, InputFormat::Wvm1);
        let u: InputUrl = "beamng://0.0.0.0:4444?wz=-yawRate&ay=-accX"
            .parse()
            .unwrap();
        assert_eq!(u.map.src[5], (5, -1.0));
        assert_eq!(u.map.src[1], (0, -1.0));
        assert_eq!(u.map.src[0], (1, -1.0)); // default kept
        assert_eq!(u.to_string(), "beamng://0.0.0.0:4444");
        for bad in [
            "udp://1.2.3.4:5",
            "beamng://nowhere",
            "beamng://1.2.3.4:5?ax",
            "beamng://1.2.3.4:5?q=accX",
            "outsim://1.2.3.4:5?ax=accX",
        ] {
            let e = bad.parse::<InputUrl>().unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    /// The encoders invert the decoders' default mappings (the decoders themselves are tested
    /// on hand-built packets above).
    #[test]
    fn encoders_round_trip_through_the_decoders() {
        let a = Vector3::new(-3.0, 1.5, 0.25);
        let w = Vector3::new(0.1, -0.05, 0.3);
        let close = |x: [f64; 3], y: &Vector3<f64>| (0..3).all(|i| (x[i] - y[i]).abs() < 1e-5);
        let raw = decode_beamng(&encode_beamng(&a, &w)).unwrap();
        let (ra, rw) = InputFormat::BeamNg.default_map().apply(&raw.channels);
        assert!(close(ra, &a) && close(rw, &w), "{ra:?} {rw:?}");
        for heading in [0.0, 1.0, 4.0] {
            let raw = decode_outsim(&encode_outsim(12.345, heading, &a, &w)).unwrap();
            let (ra, rw) = InputFormat::OutSim.default_map().apply(&raw.channels);
            assert!(close(ra, &a) && close(rw, &w), "{heading}: {ra:?} {rw:?}");
            assert_eq!(raw.seq, Some(12345));
        }
    }
}
