//! Every way a platform file can be wrong is rejected with a message naming the field, the
//! value and the reason. Each case edits one line of a valid file, so the edit is the cause.

use std::path::Path;

use washout_kinematics::{Platform, PlatformError, DEFAULT_PLATFORM_TOML};

const VALID: &str = r#"
name = "test platform"

[geometry]
base_radius = 1.3
base_half_angle_deg = 10.0
top_radius = 0.95
top_half_angle_deg = 12.0
z0 = 1.1

[actuators]
v0 = 1.36239254203
stroke_min = -0.33
stroke_max = 0.33
max_speed = 0.6
max_accel = 10.0

[pose_limits]
x = [-0.3, 0.3]
y = [-0.3, 0.3]
z = [-0.25, 0.25]
roll_deg = [-22.0, 22.0]
pitch_deg = [-22.0, 22.0]
yaw_deg = [-25.0, 25.0]

[cab]
head = [0.0, 0.0, 1.0]
"#;

const GENERATED: &str = "base_radius = 1.3
base_half_angle_deg = 10.0
top_radius = 0.95
top_half_angle_deg = 12.0
";

/// `text` with `old` (which must occur exactly once) replaced by `new`.
fn edit(text: &str, old: &str, new: &str) -> String {
    assert_eq!(
        text.matches(old).count(),
        1,
        "`{old}` must occur once in the template"
    );
    text.replacen(old, new, 1)
}

/// The valid file with one edit.
fn with(old: &str, new: &str) -> String {
    edit(VALID, old, new)
}

/// Explicit joints (each a TOML array of 6 points) instead of the generated layout, no v0.
fn explicit(base: &str, top: &str) -> String {
    let t = with(
        GENERATED,
        &format!("base_joints = {base}\ntop_joints = {top}\n"),
    );
    edit(&t, "v0 = 1.36239254203\n", "")
}

/// A point as TOML, at `(x, y, z)`.
fn xyz(x: f64, y: f64, z: f64) -> String {
    format!("[{x:.12}, {y:.12}, {z:.12}]")
}

/// The point at radius `r`, angle `deg` (degrees from +x towards +y), height `z`, as TOML.
fn pt(r: f64, deg: f64, z: f64) -> String {
    let t = deg.to_radians();
    xyz(r * t.cos(), r * t.sin(), z)
}

/// Six points on a circle of radius `r` at the given angles (degrees), heights `z`, as TOML.
fn ring(r: f64, deg: [f64; 6], z: f64) -> String {
    let pts: Vec<String> = deg.iter().map(|&d| pt(r, d, z)).collect();
    format!("[{}]", pts.join(", "))
}

const BASE_DEG: [f64; 6] = [10.0, 110.0, 130.0, 230.0, 250.0, 350.0];
const TOP_DEG: [f64; 6] = [48.0, 72.0, 168.0, 192.0, 288.0, 312.0];

/// Parse `text`; it must fail with a message containing every one of `needles`.
#[track_caller]
fn rejected(text: &str, needles: &[&str]) -> PlatformError {
    match Platform::from_toml_str(text, "test.toml") {
        Ok(p) => panic!("accepted an invalid platform: {p:?}\n{text}"),
        Err(e) => {
            let msg = e.to_string();
            eprintln!("rejected: {msg}");
            for n in needles {
                assert!(msg.contains(n), "message lacks `{n}`:\n{msg}");
            }
            e
        }
    }
}

#[test]
fn the_templates_are_valid() {
    let p = Platform::from_toml_str(VALID, "test.toml").expect("template");
    let default = Platform::default_ifv();
    assert_eq!(
        p,
        Platform {
            name: p.name.clone(),
            hydraulics: None,
            ..default
        }
    );
    let e = Platform::from_toml_str(
        &explicit(&ring(1.3, BASE_DEG, 0.0), &ring(0.95, TOP_DEG, 0.0)),
        "x",
    )
    .expect("explicit template");
    for i in 0..6 {
        assert!((e.base[i] - p.base[i]).norm() < 1e-9 && (e.top[i] - p.top[i]).norm() < 1e-9);
        assert!((e.v0[i] - p.v0[i]).abs() < 1e-9);
    }
}

#[test]
fn integers_are_accepted_as_numbers() {
    let t = edit(&with("z0 = 1.1", "z0 = 1"), "v0 = 1.36239254203\n", "");
    let p = Platform::from_toml_str(&t, "t").expect("integer z0");
    assert_eq!(p.z0, 1.0);
    // v0 then follows from the geometry: sqrt(r_h² + 1²) with r_h² = 0.646113 m².
    assert!(
        (p.v0[0] - (0.646_113_438_6f64 + 1.0).sqrt()).abs() < 1e-9,
        "{}",
        p.v0[0]
    );
}

#[test]
fn the_default_file_loads_and_equals_the_embedded_copy() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/platforms/ifv-hydraulic.toml");
    let from_disk = Platform::from_file(&path).expect("default platform file");
    assert_eq!(from_disk, Platform::default_ifv());
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        DEFAULT_PLATFORM_TOML
    );
}

#[test]
fn unreadable_file_names_the_path() {
    let e = Platform::from_file(Path::new("/nonexistent/dir/platform.toml")).unwrap_err();
    assert!(matches!(e, PlatformError::Io { .. }));
    assert!(
        e.to_string().contains("/nonexistent/dir/platform.toml"),
        "{e}"
    );
}

#[test]
fn syntax_errors_and_wrong_types_name_the_origin_and_line() {
    let e = rejected(&with("z0 = 1.1", "z0 = = 1.1"), &["test.toml", "line 9"]);
    assert!(matches!(e, PlatformError::Parse { .. }));
    rejected(
        &with("z0 = 1.1", "z0 = \"tall\""),
        &["test.toml", "invalid type", "z0"],
    );
    rejected(
        &with("head = [0.0, 0.0, 1.0]", "head = [0.0, 1.0]"),
        &["head", "3"],
    );
}

#[test]
fn missing_fields_are_named() {
    let no_actuators = with(
        "[actuators]\nv0 = 1.36239254203\nstroke_min = -0.33\nstroke_max = 0.33\nmax_speed = 0.6\nmax_accel = 10.0\n",
        "",
    );
    let e = rejected(&no_actuators, &["test.toml", "missing field `actuators`"]);
    assert!(matches!(e, PlatformError::Parse { .. }));
    rejected(&with("z0 = 1.1\n", ""), &["missing field `z0`"]);
    rejected(
        &with("stroke_max = 0.33\n", ""),
        &["missing field `stroke_max`"],
    );
    rejected(
        &with("[cab]\nhead = [0.0, 0.0, 1.0]\n", ""),
        &["missing field `cab`"],
    );
    rejected(
        &with("name = \"test platform\"\n", ""),
        &["missing field `name`"],
    );
    rejected(
        &with("yaw_deg = [-25.0, 25.0]\n", ""),
        &["missing field `yaw_deg`"],
    );
    // The generated layout needs all four numbers.
    rejected(
        &with("top_radius = 0.95\n", ""),
        &[
            "test.toml",
            "missing field `geometry.top_radius`",
            "base_joints and top_joints",
        ],
    );
}

#[test]
fn unknown_keys_are_rejected() {
    rejected(
        &with("z0 = 1.1", "z0 = 1.1\nz_zero = 1.1"),
        &["unknown field `z_zero`", "expected one of"],
    );
    rejected(
        &with("[cab]", "[seat]\nheight = 1.0\n\n[cab]"),
        &["unknown field `seat`"],
    );
    rejected(
        &with("max_accel = 10.0", "max_accel = 10.0\nmax_jerk = 50.0"),
        &["unknown field `max_jerk`"],
    );
}

#[test]
fn nan_and_infinite_numbers_are_rejected() {
    rejected(
        &with("z0 = 1.1", "z0 = nan"),
        &["`geometry.z0` = NaN", "finite"],
    );
    rejected(
        &with("base_radius = 1.3", "base_radius = inf"),
        &["`geometry.base_radius` = inf", "finite"],
    );
    rejected(
        &with("top_half_angle_deg = 12.0", "top_half_angle_deg = -inf"),
        &["`geometry.top_half_angle_deg` = -inf", "finite"],
    );
    rejected(
        &with("stroke_min = -0.33", "stroke_min = -inf"),
        &["`actuators.stroke_min` = -inf", "finite"],
    );
    rejected(
        &with("stroke_max = 0.33", "stroke_max = nan"),
        &["`actuators.stroke_max` = NaN", "finite"],
    );
    rejected(
        &with("max_speed = 0.6", "max_speed = inf"),
        &["`actuators.max_speed` = inf", "finite"],
    );
    rejected(
        &with("max_accel = 10.0", "max_accel = nan"),
        &["`actuators.max_accel` = NaN", "finite"],
    );
    rejected(
        &with("v0 = 1.36239254203", "v0 = nan"),
        &["`actuators.v0 (leg 1)` = NaN", "finite"],
    );
    rejected(
        &with("x = [-0.3, 0.3]", "x = [nan, 0.3]"),
        &["`pose_limits.x` = [NaN, 0.3]", "finite"],
    );
    rejected(
        &with("roll_deg = [-22.0, 22.0]", "roll_deg = [-22.0, inf]"),
        &["`pose_limits.roll_deg` = [-22, inf]", "finite"],
    );
    rejected(
        &with("head = [0.0, 0.0, 1.0]", "head = [0.0, nan, 1.0]"),
        &["`cab.head[1]` = NaN", "finite"],
    );
    let t = explicit(&ring(1.3, BASE_DEG, 0.0), &ring(0.95, TOP_DEG, 0.0));
    let t = edit(&t, &pt(1.3, 110.0, 0.0), "[-0.44, nan, 0.0]");
    rejected(&t, &["`geometry.base_joints[1]`", "NaN", "finite"]);
}

#[test]
fn stroke_range_must_be_ordered_and_contain_neutral() {
    rejected(
        &with("stroke_min = -0.33", "stroke_min = 0.33"),
        &[
            "`actuators.stroke_min` = 0.33",
            "must be below actuators.stroke_max = 0.33",
        ],
    );
    rejected(
        &with("stroke_min = -0.33", "stroke_min = 0.5"),
        &[
            "`actuators.stroke_min` = 0.5",
            "must be below actuators.stroke_max = 0.33",
        ],
    );
    // Neutral (v = 0) outside the stroke.
    rejected(
        &with("stroke_min = -0.33", "stroke_min = 0.05"),
        &["[0.05, 0.33]", "neutral", "outside the stroke range"],
    );
    rejected(
        &with("stroke_max = 0.33", "stroke_max = -0.01"),
        &["[-0.33, -0.01]", "outside the stroke range"],
    );
    // A stroke too short to be real, printed compactly, with the file's name.
    let e = rejected(
        &with("stroke_max = 0.33", "stroke_max = 1e-308"),
        &[
            "platform file test.toml: ",
            "`actuators.stroke_max` = 1e-308",
            "at least 0.001 m from neutral",
        ],
    );
    assert!(e.to_string().len() < 160, "{e}");
    rejected(
        &with("stroke_min = -0.33", "stroke_min = -0.0005"),
        &["`actuators.stroke_min` = -0.0005", "at least 0.001 m"],
    );
    rejected(
        &with("stroke_min = -0.33", "stroke_min = -1e300"),
        &["`actuators.stroke_min` = -1e300"],
    );
    // Retracting beyond the cylinder's own length.
    rejected(
        &with("stroke_min = -0.33", "stroke_min = -1.5"),
        &[
            "`actuators.stroke_min` = -1.5",
            "leg 1",
            "-0.1376 m long",
            "v0 = 1.3624 m",
        ],
    );
}

#[test]
fn non_positive_lengths_are_rejected() {
    for (old, new, field) in [
        ("z0 = 1.1", "z0 = 0.0", "`geometry.z0` = 0"),
        ("z0 = 1.1", "z0 = -1.1", "`geometry.z0` = -1.1"),
        (
            "base_radius = 1.3",
            "base_radius = 0.0",
            "`geometry.base_radius` = 0",
        ),
        (
            "top_radius = 0.95",
            "top_radius = -0.95",
            "`geometry.top_radius` = -0.95",
        ),
        (
            "max_speed = 0.6",
            "max_speed = 0.0",
            "`actuators.max_speed` = 0",
        ),
        (
            "max_accel = 10.0",
            "max_accel = -10.0",
            "`actuators.max_accel` = -10",
        ),
        (
            "v0 = 1.36239254203",
            "v0 = -1.36239254203",
            "`actuators.v0 (leg 1)` = -1.36239254203",
        ),
    ] {
        rejected(&with(old, new), &[field, "must be positive"]);
    }
    rejected(
        &with("top_half_angle_deg = 12.0", "top_half_angle_deg = 60.0"),
        &["`geometry.top_half_angle_deg` = 60", "[0, 60)"],
    );
    rejected(
        &with("base_half_angle_deg = 10.0", "base_half_angle_deg = -1.0"),
        &["`geometry.base_half_angle_deg` = -1", "[0, 60)"],
    );
}

#[test]
fn pose_limits_must_bracket_neutral_and_stay_physical() {
    rejected(
        &with("x = [-0.3, 0.3]", "x = [0.3, -0.3]"),
        &[
            "`pose_limits.x` = [0.3, -0.3]",
            "minimum must be below maximum",
        ],
    );
    rejected(
        &with("y = [-0.3, 0.3]", "y = [0.1, 0.3]"),
        &["`pose_limits.y` = [0.1, 0.3]", "neutral value 0"],
    );
    rejected(
        &with("pitch_deg = [-22.0, 22.0]", "pitch_deg = [-95.0, 22.0]"),
        &["`pose_limits.pitch_deg` = [-95, 22]", "(-90, 90)"],
    );
    rejected(
        &with("z = [-0.25, 0.25]", "z = [-1.2, 0.25]"),
        &["`pose_limits.z` = -1.2", "below the lower one", "z0 = 1.1"],
    );
    rejected(
        &with("name = \"test platform\"", "name = \"  \""),
        &["`name` = \"  \"", "must not be empty"],
    );
}

#[test]
fn v0_must_agree_with_the_geometry() {
    rejected(
        &with("v0 = 1.36239254203", "v0 = 1.40"),
        &[
            "`actuators.v0 (leg 1)` = 1.4",
            "neutral cylinder length of 1.3624 m",
            "z0 = 1.1",
            "1 mm",
        ],
    );
    // Six values, the fourth wrong.
    rejected(
        &with(
            "v0 = 1.36239254203",
            "v0 = [1.3624, 1.3624, 1.3624, 1.3, 1.3624, 1.3624]",
        ),
        &["`actuators.v0 (leg 4)` = 1.3", "1.3624 m"],
    );
    rejected(
        &with("v0 = 1.36239254203", "v0 = \"long\""),
        &["test.toml", "v0", "a length in m, or an array of 6 lengths"],
    );
    // An integer is a number too.
    let t = with("v0 = 1.36239254203", "v0 = 1");
    rejected(&t, &["`actuators.v0 (leg 1)` = 1", "1.3624 m"]);
    rejected(
        &with(
            "v0 = 1.36239254203",
            "v0 = [1.3624, 1.3624, 1.3624, 1.3624, 1.3624]",
        ),
        &["`actuators.v0` = 5 values", "one value or six"],
    );
    // Within the 1 mm tolerance: accepted, and used as given.
    let p = Platform::from_toml_str(&with("v0 = 1.36239254203", "v0 = 1.3630"), "t")
        .expect("within 1 mm");
    assert_eq!(p.v0[0], 1.3630);
}

#[test]
fn joint_lists_must_hold_six_points_and_come_together() {
    let five =
        "[[1.3, 0.0, 0.0], [0.0, 1.3, 0.0], [-1.3, 0.0, 0.0], [0.0, -1.3, 0.0], [0.9, 0.9, 0.0]]";
    rejected(
        &explicit(five, &ring(0.95, TOP_DEG, 0.0)),
        &["`geometry.base_joints` = 5 points", "exactly 6 joints"],
    );
    let seven = format!(
        "{}, [0.1, 0.1, 0.0]]",
        ring(0.95, TOP_DEG, 0.0).strip_suffix(']').unwrap()
    );
    rejected(
        &explicit(&ring(1.3, BASE_DEG, 0.0), &seven),
        &["`geometry.top_joints` = 7 points", "exactly 6 joints"],
    );
    // Only one list.
    let t = with(
        GENERATED,
        &format!("base_joints = {}\n", ring(1.3, BASE_DEG, 0.0)),
    );
    rejected(
        &t,
        &[
            "geometry.base_joints / geometry.top_joints",
            "only one given",
            "give both",
        ],
    );
    // Both a list and radii.
    let t = with(
        "z0 = 1.1",
        &format!(
            "z0 = 1.1\nbase_joints = {}\ntop_joints = {}",
            ring(1.3, BASE_DEG, 0.0),
            ring(0.95, TOP_DEG, 0.0)
        ),
    );
    rejected(&t, &["`geometry.base_radius` = 1.3", "not both"]);
}

#[test]
fn degenerate_geometry_is_rejected() {
    // Lower joints 2 and 3 at the same point.
    let mut b = BASE_DEG;
    b[2] = b[1];
    let e = rejected(
        &explicit(&ring(1.3, b, 0.0), &ring(0.95, TOP_DEG, 0.0)),
        &["lower joints 2 and 3 coincide", "1 mm"],
    );
    assert!(matches!(e.cause(), PlatformError::Geometry(_)));
    // Upper joints 1 and 6 0.1 mm apart.
    let t = explicit(&ring(1.3, BASE_DEG, 0.0), &ring(0.95, TOP_DEG, 0.0));
    let t6 = 312f64.to_radians();
    let near6 = xyz(0.95 * t6.cos() + 1e-4, 0.95 * t6.sin(), 0.0);
    let t = edit(&t, &pt(0.95, 48.0, 0.0), &near6);
    rejected(&t, &["upper joints 1 and 6 coincide", "1.00e-4 m"]);
    // All six upper joints on the x axis.
    let line = "[[-0.9, 0.0, 0.0], [-0.5, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.6, 0.0, 0.0], [0.9, 0.0, 0.0]]";
    rejected(
        &explicit(&ring(1.3, BASE_DEG, 0.0), line),
        &["upper joints are collinear"],
    );
    // Leg 1's upper joint lands on its lower joint at neutral.
    let t = edit(
        &explicit(&ring(1.3, BASE_DEG, 0.0), &ring(0.95, TOP_DEG, 0.0)),
        &pt(0.95, 48.0, 0.0),
        &pt(1.3, 10.0, -1.1),
    );
    rejected(&t, &["leg 1 has zero length at neutral"]);
}

#[test]
fn singular_layouts_are_rejected() {
    // αb + αt = 60°: every leg lies in a vertical plane through the z axis, so a yaw turn moves
    // every upper joint perpendicular to its leg: ∂v/∂yaw = 0 at neutral.
    let t = edit(
        &with("top_half_angle_deg = 12.0", "top_half_angle_deg = 50.0"),
        "v0 = 1.36239254203\n",
        "",
    );
    let e = rejected(
        &t,
        &[
            "degenerate geometry",
            "singular at the neutral pose",
            "below the limit 1e-6",
        ],
    );
    assert!(matches!(e.cause(), PlatformError::Geometry(_)));
    // Identical hexagons: six vertical parallel legs, no resistance to surge or sway.
    rejected(
        &explicit(&ring(1.0, BASE_DEG, 0.0), &ring(1.0, BASE_DEG, 0.0)),
        &["singular at the neutral pose"],
    );
    // Just off the singular layout, the check lets it through.
    let t = edit(
        &with("top_half_angle_deg = 12.0", "top_half_angle_deg = 49.0"),
        "v0 = 1.36239254203\n",
        "",
    );
    Platform::from_toml_str(&t, "t").expect("1° from singular is accepted");
}

#[test]
fn implausible_values_are_refused_naming_the_value_the_range_and_the_override() {
    for (old, new, value, range) in [
        (
            "max_speed = 0.6",
            "max_speed = 1e6",
            "`actuators.max_speed` = 1000000 m/s",
            "(0, 1.5] m/s",
        ),
        (
            "max_accel = 10.0",
            "max_accel = 1e9",
            "`actuators.max_accel` = 1e9 m/s^2",
            "(0, 30] m/s^2",
        ),
        (
            "stroke_max = 0.33",
            "stroke_max = 5.0",
            "`actuators.stroke_max` = 5 m",
            "(0, 1] m",
        ),
        (
            "stroke_min = -0.33",
            "stroke_min = -1.01",
            "`actuators.stroke_min` = -1.01 m",
            "[-1, 0) m",
        ),
        (
            "x = [-0.3, 0.3]",
            "x = [-50.0, 50.0]",
            "`pose_limits.x` = [-50, 50] m",
            "[-1.5, 1.5] m",
        ),
        (
            "z = [-0.25, 0.25]",
            "z = [-0.25, 1.6]",
            "`pose_limits.z` = [-0.25, 1.6] m",
            "[-1.5, 1.5] m",
        ),
        (
            "roll_deg = [-22.0, 22.0]",
            "roll_deg = [-89.9, 89.9]",
            "`pose_limits.roll_deg` = [-89.9, 89.9] deg",
            "[-35, 35] deg",
        ),
        (
            "pitch_deg = [-22.0, 22.0]",
            "pitch_deg = [-35.5, 22.0]",
            "`pose_limits.pitch_deg` = [-35.5, 22] deg",
            "[-35, 35] deg",
        ),
        (
            "yaw_deg = [-25.0, 25.0]",
            "yaw_deg = [-25.0, 60.0]",
            "`pose_limits.yaw_deg` = [-25, 60] deg",
            "[-45, 45] deg",
        ),
    ] {
        let field = value
            .split('`')
            .nth(1)
            .expect("the field is between back-quotes");
        let e = rejected(
            &with(old, new),
            &[
                "platform file test.toml: ",
                value,
                &format!("plausible range {range}"),
                &format!("allow_implausible = [\"{field}\"]"),
            ],
        );
        assert!(
            matches!(e.cause(), PlatformError::Implausible { .. }),
            "{e:?}"
        );
        // Listed in `allow_implausible` (a top-level key, before the first table), the same
        // value is accepted as written.
        let allowed = format!("allow_implausible = [\"{field}\"]\n{}", with(old, new));
        let p = Platform::from_toml_str(&allowed, "test.toml")
            .unwrap_or_else(|e| panic!("{field} allowed deliberately: {e}"));
        let default = Platform::default_ifv();
        assert_ne!(
            (
                p.max_speed,
                p.max_accel,
                p.stroke_min,
                p.stroke_max,
                p.pose_limits
            ),
            (
                default.max_speed,
                default.max_accel,
                default.stroke_min,
                default.stroke_max,
                default.pose_limits
            ),
            "the implausible value is used"
        );
    }
}

#[test]
fn plausibility_limits_are_inclusive_and_overrides_are_per_key() {
    // At the limits: accepted.
    let at = edit(
        &edit(
            &with("max_speed = 0.6", "max_speed = 1.5"),
            "max_accel = 10.0",
            "max_accel = 30",
        ),
        "roll_deg = [-22.0, 22.0]",
        "roll_deg = [-35.0, 35.0]",
    );
    let p = Platform::from_toml_str(&at, "t").expect("values at the limits are plausible");
    assert_eq!((p.max_speed, p.max_accel), (1.5, 30.0));
    assert!((p.pose_limits.max.roll - 35f64.to_radians()).abs() < 1e-12);
    // Just beyond: refused.
    rejected(
        &with("max_speed = 0.6", "max_speed = 1.501"),
        &["`actuators.max_speed` = 1.501 m/s", "(0, 1.5] m/s"],
    );
    // Allowing one key does not allow another.
    let two = edit(
        &with("max_speed = 0.6", "max_speed = 1e6"),
        "max_accel = 10.0",
        "max_accel = 1e9",
    );
    let one_allowed = format!("allow_implausible = [\"actuators.max_speed\"]\n{two}");
    rejected(
        &one_allowed,
        &[
            "`actuators.max_accel` = 1e9 m/s^2",
            "allow_implausible = [\"actuators.max_accel\"]",
        ],
    );
    let both =
        format!("allow_implausible = [\"actuators.max_speed\", \"actuators.max_accel\"]\n{two}");
    let p = Platform::from_toml_str(&both, "t").expect("both allowed");
    assert_eq!((p.max_speed, p.max_accel), (1e6, 1e9));
    // A misspelt or unknown override is an error, not silently ignored.
    let e = rejected(
        &format!("allow_implausible = [\"max_speed\"]\n{two}"),
        &[
            "`allow_implausible` = \"max_speed\"",
            "not a key with a plausibility limit",
            "actuators.max_speed",
        ],
    );
    assert!(matches!(e.cause(), PlatformError::Field { .. }));
    // Validity comes first: a negative speed is "must be positive" even if allowed.
    rejected(
        &format!(
            "allow_implausible = [\"actuators.max_speed\"]\n{}",
            with("max_speed = 0.6", "max_speed = -1e6")
        ),
        &["`actuators.max_speed` = -1000000", "must be positive"],
    );
}

#[test]
fn every_platform_file_of_the_repository_is_plausible() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/platforms");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                !text.contains("allow_implausible"),
                "{} overrides a plausibility limit",
                path.display()
            );
            Platform::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 1, "no platform file in {}", dir.display());
}
