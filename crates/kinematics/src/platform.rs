use std::path::Path;

use nalgebra::{Vector3, Vector6};
use serde::Deserialize;

use crate::{Pose, LEGS};

/// The default platform file (`problems/platforms/ifv-hydraulic.toml`), embedded in the binary.
pub const DEFAULT_PLATFORM_TOML: &str =
    include_str!("../../../problems/platforms/ifv-hydraulic.toml");

/// Smallest accepted ratio of the smallest to the largest singular value of the leg Jacobian
/// [`Platform::jacobian_pose`] at the neutral pose; below it the layout is rejected as singular.
pub const SINGULAR_RATIO: f64 = 1e-6;

/// Why a platform file was rejected. Messages name the field, the value and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlatformError {
    /// The file could not be read.
    #[error("cannot read platform file {path}: {reason}")]
    Io {
        /// The path given.
        path: String,
        /// The operating system's reason.
        reason: String,
    },
    /// TOML syntax error, a missing field, or a value of the wrong type.
    #[error("platform file {origin}: {message}")]
    Parse {
        /// File name or `<embedded>`.
        origin: String,
        /// The parser's message (names the field and line).
        message: String,
    },
    /// A field has an invalid value.
    #[error("platform field `{field}` = {value}: {reason}")]
    Field {
        /// Dotted field name, e.g. `actuators.stroke_min`.
        field: String,
        /// The offending value as written.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The joint layout cannot make a working platform.
    #[error("degenerate geometry: {0}")]
    Geometry(String),
    /// A value that is valid but outside the plausible range of a real 6-DOF motion base
    /// (`PLAUSIBLE`): accepted only when the file lists the key in `allow_implausible`.
    #[error(
        "platform field `{field}` = {value} is outside the plausible range {range} ({why}); \
         if it is deliberate, add `allow_implausible = [\"{field}\"]` at the top of the file"
    )]
    Implausible {
        /// Dotted field name, e.g. `actuators.max_speed`.
        field: String,
        /// The value as written, with its unit.
        value: String,
        /// The plausible range, with its unit.
        range: String,
        /// Why values beyond it are implausible.
        why: String,
    },
    /// A [`Field`](PlatformError::Field) or [`Geometry`](PlatformError::Geometry) error of a
    /// named file (what [`Platform::from_file`] and [`Platform::from_toml_str`] return).
    #[error("platform file {origin}: {source}")]
    InFile {
        /// File name or `<embedded>`.
        origin: String,
        /// The problem.
        source: Box<PlatformError>,
    },
}

impl PlatformError {
    /// The problem itself, without the file it was found in.
    pub fn cause(&self) -> &PlatformError {
        match self {
            PlatformError::InFile { source, .. } => source.cause(),
            other => other,
        }
    }
}

/// Smallest stroke on either side of neutral, m (`stroke_min <= -MIN_STROKE`,
/// `stroke_max >= MIN_STROKE`): below a millimetre a platform cannot cue anything and the limit
/// checks would be swamped by rounding.
pub const MIN_STROKE: f64 = 1e-3;

/// A plausibility limit of the platform file: values of `field` beyond `max` (in absolute
/// value, in the file's unit) are refused unless the file lists `field` in `allow_implausible`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlausibleLimit {
    /// Dotted field name (the name to list in `allow_implausible`).
    pub field: &'static str,
    /// Largest plausible magnitude, in the file's unit.
    pub max: f64,
    /// The unit in the file.
    pub unit: &'static str,
    /// Why values beyond it are implausible (one line, for the error message and the README).
    pub why: &'static str,
}

/// The plausibility limits of a platform file (../../../docs/configuration.md, "Platform file"): what hydraulic and
/// electric 6-DOF motion bases reach. Pose limits are `[min, max]` pairs; both ends are checked.
pub const PLAUSIBLE: [PlausibleLimit; 10] = [
    PlausibleLimit {
        field: "actuators.max_speed",
        max: 1.5,
        unit: "m/s",
        why: "the fastest hydraulic and electric motion-base pistons run at about 1-1.5 m/s",
    },
    PlausibleLimit {
        field: "actuators.max_accel",
        max: 30.0,
        unit: "m/s^2",
        why: "motion-base pistons reach about 2-3 g; more is beyond servo valves and payloads",
    },
    PlausibleLimit {
        field: "actuators.stroke_min",
        max: 1.0,
        unit: "m",
        why: "the longest motion-base cylinders travel about 1 m each way from mid-stroke",
    },
    PlausibleLimit {
        field: "actuators.stroke_max",
        max: 1.0,
        unit: "m",
        why: "the longest motion-base cylinders travel about 1 m each way from mid-stroke",
    },
    PlausibleLimit {
        field: "pose_limits.x",
        max: 1.5,
        unit: "m",
        why: "inclined legs with the longest plausible stroke (1 m) reach about 1.5 m per axis",
    },
    PlausibleLimit {
        field: "pose_limits.y",
        max: 1.5,
        unit: "m",
        why: "inclined legs with the longest plausible stroke (1 m) reach about 1.5 m per axis",
    },
    PlausibleLimit {
        field: "pose_limits.z",
        max: 1.5,
        unit: "m",
        why: "inclined legs with the longest plausible stroke (1 m) reach about 1.5 m per axis",
    },
    PlausibleLimit {
        field: "pose_limits.roll_deg",
        max: 35.0,
        unit: "deg",
        why: "6-DOF bases tilt about 30-35 deg; beyond it the occupant hangs in the belts",
    },
    PlausibleLimit {
        field: "pose_limits.pitch_deg",
        max: 35.0,
        unit: "deg",
        why: "6-DOF bases tilt about 30-35 deg; beyond it the occupant hangs in the belts",
    },
    PlausibleLimit {
        field: "pose_limits.yaw_deg",
        max: 45.0,
        unit: "deg",
        why: "6-DOF bases turn about 25-45 deg in yaw before legs or joints collide",
    },
];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlatformFile {
    /// Keys of [`PLAUSIBLE`] whose implausible values are accepted deliberately.
    allow_implausible: Option<Vec<String>>,
    name: String,
    geometry: GeometryFile,
    actuators: ActuatorFile,
    pose_limits: PoseLimitsFile,
    cab: CabFile,
    hydraulics: Option<toml::Table>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct GeometryFile {
    z0: f64,
    base_joints: Option<Vec<[f64; 3]>>,
    top_joints: Option<Vec<[f64; 3]>>,
    base_radius: Option<f64>,
    base_half_angle_deg: Option<f64>,
    top_radius: Option<f64>,
    top_half_angle_deg: Option<f64>,
}

/// `actuators.v0`: one number for all legs, or one per leg.
#[derive(Debug, Clone)]
enum OneOrSix {
    One(f64),
    Six(Vec<f64>),
}

impl<'de> Deserialize<'de> for OneOrSix {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = OneOrSix;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a length in m, or an array of 6 lengths (one per leg)")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<OneOrSix, E> {
                Ok(OneOrSix::One(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<OneOrSix, E> {
                Ok(OneOrSix::One(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<OneOrSix, E> {
                Ok(OneOrSix::One(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<OneOrSix, A::Error> {
                let mut out = Vec::with_capacity(LEGS);
                while let Some(x) = seq.next_element::<f64>()? {
                    out.push(x);
                }
                Ok(OneOrSix::Six(out))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorFile {
    v0: Option<OneOrSix>,
    stroke_min: f64,
    stroke_max: f64,
    max_speed: f64,
    max_accel: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseLimitsFile {
    x: [f64; 2],
    y: [f64; 2],
    z: [f64; 2],
    roll_deg: [f64; 2],
    pitch_deg: [f64; 2],
    yaw_deg: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CabFile {
    head: [f64; 3],
}

/// Per-axis pose limits (m and rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseLimits {
    /// Lower limits.
    pub min: Pose,
    /// Upper limits.
    pub max: Pose,
}

/// A validated 6-6 Stewart platform.
#[derive(Debug, Clone, PartialEq)]
pub struct Platform {
    /// Human-readable name.
    pub name: String,
    /// Lower joints `b_i` in the fixed frame O1, m.
    pub base: [Vector3<f64>; LEGS],
    /// Upper joints `a_i` in the moving frame O2, m.
    pub top: [Vector3<f64>; LEGS],
    /// Height of O2 above O1 at neutral, m.
    pub z0: f64,
    /// Cylinder length at neutral, per leg, m (`v0` of eq. 6).
    pub v0: Vector6<f64>,
    /// Smallest allowed piston displacement `v` (eq. 6), m (negative: retracted from neutral).
    pub stroke_min: f64,
    /// Largest allowed piston displacement `v`, m.
    pub stroke_max: f64,
    /// Largest piston speed (hydraulic flow limit), m/s.
    pub max_speed: f64,
    /// Largest piston acceleration, m/s^2.
    pub max_accel: f64,
    /// Per-axis pose limits.
    pub pose_limits: PoseLimits,
    /// The cab's reference point (driver's head) in the upper frame O2, m.
    pub head: Vector3<f64>,
    /// The `[hydraulics]` table, untouched: read by the simulated rig (`washout-rig`).
    pub hydraulics: Option<toml::Table>,
}

/// A number for a message: plain when short, in exponent form for extremes (`1e300`,
/// `1e-308`), so an absurd value never prints as hundreds of digits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compact(pub f64);

impl std::fmt::Display for Compact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// Four decimals, or exponent form for magnitudes of 1e9 and beyond.
struct Fixed4(f64);

impl std::fmt::Display for Fixed4 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.abs() < 1e9 {
            write!(f, "{:.4}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

fn field_err(
    field: &str,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> PlatformError {
    PlatformError::Field {
        field: field.to_string(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

fn finite(field: &str, v: f64) -> Result<f64, PlatformError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(field_err(field, Compact(v), "must be a finite number"))
    }
}

fn positive(field: &str, v: f64) -> Result<f64, PlatformError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(field_err(field, Compact(v), "must be positive"))
    }
}

fn range(
    field: &str,
    r: [f64; 2],
    scale: f64,
    must_contain_zero: bool,
) -> Result<(f64, f64), PlatformError> {
    let shown = format!("[{}, {}]", Compact(r[0]), Compact(r[1]));
    if !r[0].is_finite() || !r[1].is_finite() {
        return Err(field_err(field, shown, "limits must be finite numbers"));
    }
    if r[0] >= r[1] {
        return Err(field_err(field, shown, "minimum must be below maximum"));
    }
    if must_contain_zero && !(r[0] < 0.0 && r[1] > 0.0) {
        return Err(field_err(
            field,
            shown,
            "the neutral value 0 must lie strictly inside",
        ));
    }
    Ok((r[0] * scale, r[1] * scale))
}

fn joints(field: &str, pts: &[[f64; 3]]) -> Result<[Vector3<f64>; LEGS], PlatformError> {
    if pts.len() != LEGS {
        return Err(field_err(
            field,
            format!("{} points", pts.len()),
            "exactly 6 joints are needed",
        ));
    }
    let mut out = [Vector3::zeros(); LEGS];
    for (i, p) in pts.iter().enumerate() {
        for v in p {
            if !v.is_finite() {
                return Err(field_err(
                    &format!("{field}[{i}]"),
                    format!("{p:?}"),
                    "coordinates must be finite",
                ));
            }
        }
        out[i] = Vector3::new(p[0], p[1], p[2]);
    }
    Ok(out)
}

/// Joints of the usual 6-6 layout: three pairs at 120°, the upper pairs turned by 60°.
///
/// Leg `i` (0-based) has its lower joint at angle `120° * ((i+1)/2) ± α_b` (+ for even `i`) and
/// its upper joint at `60° + 120° * (i/2) ∓ α_t`, so each leg joins a lower pair to the nearest
/// joint of the neighbouring upper pair. Angles are measured from +x towards +y; both frames are
/// symmetric about the x–z plane.
fn generated_joints(
    rb: f64,
    ab: f64,
    rt: f64,
    at: f64,
) -> ([Vector3<f64>; LEGS], [Vector3<f64>; LEGS]) {
    let mut base = [Vector3::zeros(); LEGS];
    let mut top = [Vector3::zeros(); LEGS];
    for i in 0..LEGS {
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let tb = (120.0 * i.div_ceil(2) as f64 + sign * ab).to_radians();
        let tt = (60.0 + 120.0 * (i / 2) as f64 - sign * at).to_radians();
        base[i] = Vector3::new(rb * tb.cos(), rb * tb.sin(), 0.0);
        top[i] = Vector3::new(rt * tt.cos(), rt * tt.sin(), 0.0);
    }
    (base, top)
}

fn check_layout(which: &str, pts: &[Vector3<f64>; LEGS]) -> Result<(), PlatformError> {
    for i in 0..LEGS {
        for j in i + 1..LEGS {
            let d = (pts[i] - pts[j]).norm();
            if d < 1e-3 {
                return Err(PlatformError::Geometry(format!(
                    "{which} joints {} and {} coincide (distance {d:.2e} m, at least 1 mm needed)",
                    i + 1,
                    j + 1
                )));
            }
        }
    }
    // All six joints on one line: every triple has zero area.
    let mut max_area: f64 = 0.0;
    for i in 0..LEGS {
        for j in i + 1..LEGS {
            for k in j + 1..LEGS {
                max_area = max_area.max((pts[j] - pts[i]).cross(&(pts[k] - pts[i])).norm());
            }
        }
    }
    let scale = pts
        .iter()
        .map(|p| p.norm_squared())
        .fold(0.0, f64::max)
        .max(1e-12);
    if max_area < 1e-6 * scale {
        return Err(PlatformError::Geometry(format!(
            "{which} joints are collinear: the platform has no rotational stiffness"
        )));
    }
    Ok(())
}

/// Lower joints `b_i` in O1 and upper joints `a_i` in O2, m.
type LowerUpperJoints = ([Vector3<f64>; LEGS], [Vector3<f64>; LEGS]);

/// The lower and upper joints of `[geometry]`: the explicit lists, or the usual layout from
/// radii and half angles; one of the two ways, not both nor half of each.
fn joints_of(g: &GeometryFile, origin: &str) -> Result<LowerUpperJoints, PlatformError> {
    match (&g.base_joints, &g.top_joints) {
        (Some(b), Some(t)) => explicit_joints(g, b, t),
        (None, None) => joints_from_radii(g, origin),
        _ => Err(field_err(
            "geometry.base_joints / geometry.top_joints",
            "only one given",
            "give both joint lists, or neither (then radii and angles)",
        )),
    }
}

/// The explicit joint lists `base` and `top`; radii or angles given as well are an error.
fn explicit_joints(
    g: &GeometryFile,
    base: &[[f64; 3]],
    top: &[[f64; 3]],
) -> Result<LowerUpperJoints, PlatformError> {
    for (name, v) in [
        ("geometry.base_radius", g.base_radius),
        ("geometry.top_radius", g.top_radius),
        ("geometry.base_half_angle_deg", g.base_half_angle_deg),
        ("geometry.top_half_angle_deg", g.top_half_angle_deg),
    ] {
        if let Some(v) = v {
            return Err(field_err(
                name,
                Compact(v),
                "give either explicit joints or radii and angles, not both",
            ));
        }
    }
    Ok((
        joints("geometry.base_joints", base)?,
        joints("geometry.top_joints", top)?,
    ))
}

/// The usual layout ([`generated_joints`]) from positive radii and half angles in [0, 60) deg;
/// a missing one is a parse error of `origin`.
fn joints_from_radii(g: &GeometryFile, origin: &str) -> Result<LowerUpperJoints, PlatformError> {
    let get = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| PlatformError::Parse {
            origin: origin.to_string(),
            message: format!(
                "missing field `geometry.{name}` (give base_joints and top_joints, or base_radius, base_half_angle_deg, top_radius and top_half_angle_deg)"
            ),
        })
    };
    let rb = positive("geometry.base_radius", get("base_radius", g.base_radius)?)?;
    let rt = positive("geometry.top_radius", get("top_radius", g.top_radius)?)?;
    let ab = finite(
        "geometry.base_half_angle_deg",
        get("base_half_angle_deg", g.base_half_angle_deg)?,
    )?;
    let at = finite(
        "geometry.top_half_angle_deg",
        get("top_half_angle_deg", g.top_half_angle_deg)?,
    )?;
    for (name, v) in [
        ("geometry.base_half_angle_deg", ab),
        ("geometry.top_half_angle_deg", at),
    ] {
        if !(0.0..60.0).contains(&v) {
            return Err(field_err(name, Compact(v), "must lie in [0, 60) degrees"));
        }
    }
    Ok(generated_joints(rb, ab, rt, at))
}

/// `(stroke_min, stroke_max)`, m: finite, ordered, around the neutral displacement 0 and
/// reaching at least [`MIN_STROKE`] on either side.
fn stroke_range(a: &ActuatorFile) -> Result<(f64, f64), PlatformError> {
    let stroke_min = finite("actuators.stroke_min", a.stroke_min)?;
    let stroke_max = finite("actuators.stroke_max", a.stroke_max)?;
    if stroke_min >= stroke_max {
        return Err(field_err(
            "actuators.stroke_min",
            Compact(stroke_min),
            format!(
                "must be below actuators.stroke_max = {}",
                Compact(stroke_max)
            ),
        ));
    }
    if !(stroke_min < 0.0 && stroke_max > 0.0) {
        return Err(field_err(
            "actuators.stroke_min / stroke_max",
            format!("[{}, {}]", Compact(stroke_min), Compact(stroke_max)),
            "the neutral pose (displacement 0) lies outside the stroke range",
        ));
    }
    for (name, reach, value) in [
        ("actuators.stroke_min", -stroke_min, stroke_min),
        ("actuators.stroke_max", stroke_max, stroke_max),
    ] {
        if reach < MIN_STROKE {
            return Err(field_err(
                name,
                Compact(value),
                format!("the stroke must reach at least {MIN_STROKE} m from neutral"),
            ));
        }
    }
    Ok((stroke_min, stroke_max))
}

/// Leg lengths at the neutral pose (height `z0`), m; a leg shorter than 1 mm is an error.
fn neutral_lengths(
    base: &[Vector3<f64>; LEGS],
    top: &[Vector3<f64>; LEGS],
    z0: f64,
) -> Result<Vector6<f64>, PlatformError> {
    let mut v0 = Vector6::zeros();
    for i in 0..LEGS {
        let l = (top[i] + Vector3::new(0.0, 0.0, z0) - base[i]).norm();
        if l < 1e-3 {
            return Err(PlatformError::Geometry(format!(
                "leg {} has zero length at neutral (upper joint on the lower joint)",
                i + 1
            )));
        }
        v0[i] = l;
    }
    Ok(v0)
}

/// The file's `actuators.v0` (one value or six), each within 1 mm of the geometry's neutral
/// length `geometric` (eq. 6 gives v = 0 at neutral).
fn given_neutral_lengths(
    given: &OneOrSix,
    geometric: &Vector6<f64>,
    z0: f64,
) -> Result<Vector6<f64>, PlatformError> {
    let given: Vec<f64> = match given {
        OneOrSix::One(v) => vec![*v; LEGS],
        OneOrSix::Six(v) if v.len() == LEGS => v.clone(),
        OneOrSix::Six(v) => {
            return Err(field_err(
                "actuators.v0",
                format!("{} values", v.len()),
                "give one value or six",
            ))
        }
    };
    let mut v0 = *geometric;
    for i in 0..LEGS {
        let gv = positive(&format!("actuators.v0 (leg {})", i + 1), given[i])?;
        if (gv - v0[i]).abs() > 1e-3 {
            return Err(field_err(
                &format!("actuators.v0 (leg {})", i + 1),
                Compact(gv),
                format!(
                    "the geometry gives a neutral cylinder length of {:.4} m at z0 = {z0} m (tolerance 1 mm)",
                    v0[i]
                ),
            ));
        }
        v0[i] = gv;
    }
    Ok(v0)
}

/// Fully retracted (`v0 + stroke_min`), every cylinder keeps a positive length.
fn check_retracted_lengths(v0: &Vector6<f64>, stroke_min: f64) -> Result<(), PlatformError> {
    for i in 0..LEGS {
        if v0[i] + stroke_min <= 0.0 {
            return Err(field_err(
                "actuators.stroke_min",
                Compact(stroke_min),
                format!(
                    "fully retracted, leg {} would be {} m long (neutral length v0 = {:.4} m): the cylinder length must stay positive",
                    i + 1,
                    Fixed4(v0[i] + stroke_min),
                    v0[i]
                ),
            ));
        }
    }
    Ok(())
}

/// `[pose_limits]` in m and rad: ranges around neutral, roll and pitch within (-90, 90) deg,
/// the lowest pose above the lower frame (height `z0`).
fn pose_limits(p: &PoseLimitsFile, z0: f64) -> Result<PoseLimits, PlatformError> {
    let d2r = std::f64::consts::PI / 180.0;
    let (xn, xx) = range("pose_limits.x", p.x, 1.0, true)?;
    let (yn, yx) = range("pose_limits.y", p.y, 1.0, true)?;
    let (zn, zx) = range("pose_limits.z", p.z, 1.0, true)?;
    let (rn, rx) = range("pose_limits.roll_deg", p.roll_deg, d2r, true)?;
    let (pn, px) = range("pose_limits.pitch_deg", p.pitch_deg, d2r, true)?;
    let (wn, wx) = range("pose_limits.yaw_deg", p.yaw_deg, d2r, true)?;
    for (name, lo, hi) in [
        ("pose_limits.roll_deg", rn, rx),
        ("pose_limits.pitch_deg", pn, px),
    ] {
        if lo <= -std::f64::consts::FRAC_PI_2 || hi >= std::f64::consts::FRAC_PI_2 {
            return Err(field_err(
                name,
                format!("[{}, {}]", lo / d2r, hi / d2r),
                "must lie within (-90, 90) degrees",
            ));
        }
    }
    if zn <= -z0 {
        return Err(field_err(
            "pose_limits.z",
            Compact(zn),
            format!("would put the upper frame below the lower one (z0 = {z0} m)"),
        ));
    }
    Ok(PoseLimits {
        min: Pose {
            x: xn,
            y: yn,
            z: zn,
            roll: rn,
            pitch: pn,
            yaw: wn,
        },
        max: Pose {
            x: xx,
            y: yx,
            z: zx,
            roll: rx,
            pitch: px,
            yaw: wx,
        },
    })
}

/// The cab's head point `cab.head` in O2, m (finite coordinates).
fn head_point(cab: &CabFile) -> Result<Vector3<f64>, PlatformError> {
    Ok(Vector3::new(
        finite("cab.head[0]", cab.head[0])?,
        finite("cab.head[1]", cab.head[1])?,
        finite("cab.head[2]", cab.head[2])?,
    ))
}

/// The platform's name is not blank.
fn check_name(name: &str) -> Result<(), PlatformError> {
    if name.trim().is_empty() {
        return Err(field_err("name", format!("{name:?}"), "must not be empty"));
    }
    Ok(())
}

/// The leg Jacobian at neutral is not singular (ratio of the extreme singular values at least
/// [`SINGULAR_RATIO`]): otherwise the platform cannot hold or move its neutral pose.
fn check_not_singular(platform: &Platform) -> Result<(), PlatformError> {
    let j = platform.jacobian_pose(&Pose::NEUTRAL);
    let sv = j.singular_values();
    let (smin, smax) = (sv.min(), sv.max());
    let ratio = smin / smax;
    if !smax.is_finite() || smax <= 0.0 || ratio.is_nan() || ratio < SINGULAR_RATIO {
        return Err(PlatformError::Geometry(format!(
            "the leg Jacobian is singular at the neutral pose (singular values {smin:.3e} .. {smax:.3e}, ratio {ratio:.1e} below the limit {SINGULAR_RATIO:.0e}): the platform cannot hold its pose"
        )));
    }
    Ok(())
}

/// The values of the plausibility-checked keys as written: `(field, values)`.
fn plausibility_values(f: &PlatformFile) -> [(&'static str, Vec<f64>); 10] {
    let a = &f.actuators;
    let p = &f.pose_limits;
    [
        ("actuators.max_speed", vec![a.max_speed]),
        ("actuators.max_accel", vec![a.max_accel]),
        ("actuators.stroke_min", vec![a.stroke_min]),
        ("actuators.stroke_max", vec![a.stroke_max]),
        ("pose_limits.x", p.x.to_vec()),
        ("pose_limits.y", p.y.to_vec()),
        ("pose_limits.z", p.z.to_vec()),
        ("pose_limits.roll_deg", p.roll_deg.to_vec()),
        ("pose_limits.pitch_deg", p.pitch_deg.to_vec()),
        ("pose_limits.yaw_deg", p.yaw_deg.to_vec()),
    ]
}

/// The plausibility limits ([`PLAUSIBLE`]) of a file that is otherwise valid: a value beyond
/// one is an [`Implausible`](PlatformError::Implausible) error unless `allow_implausible` lists
/// its key; then it is accepted with a warning. A name in `allow_implausible` that is not a key
/// of [`PLAUSIBLE`] is an error (a misspelt override must not pass unnoticed).
fn check_plausible(f: &PlatformFile, origin: &str) -> Result<(), PlatformError> {
    let allowed = f.allow_implausible.as_deref().unwrap_or(&[]);
    for name in allowed {
        if !PLAUSIBLE.iter().any(|l| l.field == name) {
            let keys: Vec<&str> = PLAUSIBLE.iter().map(|l| l.field).collect();
            return Err(field_err(
                "allow_implausible",
                format!("{name:?}"),
                format!(
                    "not a key with a plausibility limit (one of {})",
                    keys.join(", ")
                ),
            ));
        }
    }
    for (limit, (field, values)) in PLAUSIBLE.iter().zip(plausibility_values(f)) {
        debug_assert_eq!(limit.field, field);
        if values.iter().all(|v| v.abs() <= limit.max) {
            continue;
        }
        let value = match values.as_slice() {
            [v] => format!("{} {}", Compact(*v), limit.unit),
            vs => format!(
                "[{}] {}",
                vs.iter()
                    .map(|v| Compact(*v).to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                limit.unit
            ),
        };
        let range = match field {
            "actuators.max_speed" | "actuators.max_accel" => {
                format!("(0, {}] {}", limit.max, limit.unit)
            }
            "actuators.stroke_min" => format!("[-{}, 0) {}", limit.max, limit.unit),
            "actuators.stroke_max" => format!("(0, {}] {}", limit.max, limit.unit),
            _ => format!("[-{0}, {0}] {1}", limit.max, limit.unit),
        };
        if allowed.iter().any(|a| a == field) {
            tracing::warn!(
                file = origin,
                field,
                value = %value,
                plausible = %range,
                "IMPLAUSIBLE platform value accepted deliberately (allow_implausible): a safety limit of the platform file is beyond what a real motion base reaches"
            );
            continue;
        }
        return Err(PlatformError::Implausible {
            field: field.to_string(),
            value,
            range,
            why: limit.why.to_string(),
        });
    }
    Ok(())
}

impl Platform {
    /// The default platform: `problems/platforms/ifv-hydraulic.toml`, embedded.
    pub fn default_ifv() -> Platform {
        Platform::from_toml_str(DEFAULT_PLATFORM_TOML, "<embedded ifv-hydraulic.toml>")
            .expect("the embedded default platform is valid (checked by the test suite)")
    }

    /// Read and validate a platform file.
    pub fn from_file(path: &Path) -> Result<Platform, PlatformError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlatformError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Platform::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse and validate platform TOML; `origin` names the source in error messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Platform, PlatformError> {
        let file: PlatformFile = toml::from_str(text).map_err(|e| PlatformError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        Platform::from_file_struct(file, origin).map_err(|e| match e {
            PlatformError::Field { .. }
            | PlatformError::Geometry(_)
            | PlatformError::Implausible { .. } => PlatformError::InFile {
                origin: origin.to_string(),
                source: Box::new(e),
            },
            other => other,
        })
    }

    /// Validates a parsed file step by step (the first problem found is returned; the
    /// plausibility limits last, once everything is valid) and builds the platform.
    fn from_file_struct(f: PlatformFile, origin: &str) -> Result<Platform, PlatformError> {
        let z0 = positive("geometry.z0", f.geometry.z0)?;
        let (base, top) = joints_of(&f.geometry, origin)?;
        check_layout("lower", &base)?;
        check_layout("upper", &top)?;
        let a = &f.actuators;
        let (stroke_min, stroke_max) = stroke_range(a)?;
        let max_speed = positive("actuators.max_speed", a.max_speed)?;
        let max_accel = positive("actuators.max_accel", a.max_accel)?;
        let v0 = neutral_lengths(&base, &top, z0)?;
        let v0 = match &a.v0 {
            Some(given) => given_neutral_lengths(given, &v0, z0)?,
            None => v0,
        };
        check_retracted_lengths(&v0, stroke_min)?;
        let pose_limits = pose_limits(&f.pose_limits, z0)?;
        let head = head_point(&f.cab)?;
        check_name(&f.name)?;
        let platform = Platform {
            name: f.name.clone(),
            base,
            top,
            z0,
            v0,
            stroke_min,
            stroke_max,
            max_speed,
            max_accel,
            pose_limits,
            head,
            hydraulics: f.hydraulics.clone(),
        };
        check_not_singular(&platform)?;
        check_plausible(&f, origin)?;
        Ok(platform)
    }

    /// Leg vectors `l_i = R a_i + p - b_i` in O1 for a pose, m.
    pub fn leg_vectors(&self, pose: &Pose) -> [Vector3<f64>; LEGS] {
        let r = pose.rotation();
        let p = pose.origin(self.z0);
        std::array::from_fn(|i| r * self.top[i] + p - self.base[i])
    }

    /// Cylinder lengths `|l_i|`, m.
    pub fn leg_lengths(&self, pose: &Pose) -> Vector6<f64> {
        let l = self.leg_vectors(pose);
        Vector6::from_fn(|i, _| l[i].norm())
    }

    /// Inverse kinematics, eq. 6: piston displacements `v_i = |R a_i + p - b_i| - v0_i`, m.
    pub fn displacements(&self, pose: &Pose) -> Vector6<f64> {
        self.leg_lengths(pose) - self.v0
    }

    /// Unit vectors along the legs (lower joint to upper joint) in O1.
    pub fn leg_units(&self, pose: &Pose) -> [Vector3<f64>; LEGS] {
        self.leg_vectors(pose).map(|l| l / l.norm())
    }

    /// Fraction of the stroke used by displacement `v`: 0 at neutral, 1 at the nearer limit on
    /// its side (`v / stroke_max` for `v > 0`, `v / stroke_min` for `v < 0`).
    pub fn stroke_fraction(&self, v: f64) -> f64 {
        if v >= 0.0 {
            v / self.stroke_max
        } else {
            v / self.stroke_min
        }
    }
}
