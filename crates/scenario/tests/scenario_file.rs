//! Scenario file parsing: defaults, path resolution, CSV scenarios, and typed rejections that
//! name the key, the value and the limit.

mod common;

use std::path::{Path, PathBuf};

use common::temp_path;
use washout_scenario::{write_csv, Motion, Scenario, ScenarioError, VehicleTrace};

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, Path::new("/base/dir"))
}

fn sample_err(text: &str) -> String {
    match parse(text).unwrap().sample() {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const HEAD: &str = "name = \"n\"\ndescription = \"d\"\n";

#[test]
fn defaults_and_path_resolution() {
    let sc = parse(&format!(
        "{HEAD}platform = \"../platforms/p.toml\"\nconfig = \"c.toml\"\ncsv = \"../drives/x.csv\"\n"
    ))
    .unwrap();
    assert_eq!(sc.rate_hz, 100.0);
    assert_eq!(sc.duration_s, None);
    assert_eq!(
        sc.platform,
        Some(PathBuf::from("/base/dir/../platforms/p.toml"))
    );
    assert_eq!(sc.config, Some(PathBuf::from("/base/dir/c.toml")));
    assert_eq!(
        sc.motion,
        Motion::Csv(PathBuf::from("/base/dir/../drives/x.csv"))
    );
    let sc = parse(&format!(
        "{HEAD}duration_s = 1.0\n[[profile]]\nkind = \"step\"\naxis = \"ax\"\namplitude = 1.0\n"
    ))
    .unwrap();
    assert_eq!(sc.platform, None);
    assert_eq!(sc.config, None);
    let tr = sc.sample().unwrap();
    assert_eq!(tr.len(), 101, "0 ..= 1 s at 100 Hz");
}

#[test]
fn malformed_files_are_toml_errors() {
    for (text, needle) in [
        (format!("{HEAD}csv = \"x.csv\"\nspeed = 3\n"), "unknown field `speed`"),
        (format!("{HEAD}duration_s = 1.0\n[[profile]]\nkind = \"warp\"\n"), "warp"),
        (
            format!("{HEAD}duration_s = 1.0\n[[profile]]\nkind = \"step\"\naxis = \"vx\"\namplitude = 1.0\n"),
            "vx",
        ),
        (
            format!("{HEAD}duration_s = 1.0\n[[profile]]\nkind = \"step\"\naxis = \"ax\"\namplitude = 1.0\nheight = 2\n"),
            "height",
        ),
        ("description = \"d\"\ncsv = \"x.csv\"\n".to_string(), "name"),
        (
            format!("{HEAD}duration_s = 1.0\n[[profile]]\nkind = \"path\"\nspeed = 1.0\nsections = [{{ type = \"straight\", length = 1.0, width = 3.0 }}]\n"),
            "width",
        ),
        (
            format!("{HEAD}duration_s = 1.0\n[[profile]]\nkind = \"path\"\nspeed = 1.0\nsections = [{{ type = \"spiral\", length = 1.0 }}]\n"),
            "spiral",
        ),
    ] {
        let e = parse(&text).unwrap_err();
        assert!(matches!(e, ScenarioError::Toml { .. }), "{e:?}");
        assert!(e.to_string().contains(needle), "{e}");
    }
}

#[test]
fn inconsistent_scenarios_are_param_errors() {
    let both = parse(&format!(
        "{HEAD}csv = \"x.csv\"\nduration_s = 1.0\n[[profile]]\nkind = \"step\"\naxis = \"ax\"\namplitude = 1.0\n"
    ))
    .unwrap_err();
    assert!(both.to_string().contains("not both"), "{both}");
    let none = parse(HEAD).unwrap_err();
    assert!(none.to_string().contains("motion is missing"), "{none}");
    let no_duration = parse(&format!(
        "{HEAD}[[profile]]\nkind = \"step\"\naxis = \"ax\"\namplitude = 1.0\n"
    ))
    .unwrap_err();
    assert!(
        no_duration
            .to_string()
            .contains("`duration_s` = (missing): required for a synthetic profile"),
        "{no_duration}"
    );
    let rate = parse(&format!("{HEAD}rate_hz = 0.5\ncsv = \"x.csv\"\n")).unwrap_err();
    assert!(
        rate.to_string()
            .contains("`rate_hz` = 0.5: must be in [1, 10000] Hz"),
        "{rate}"
    );
    let dur = parse(&format!("{HEAD}duration_s = -1.0\ncsv = \"x.csv\"\n")).unwrap_err();
    assert!(matches!(dur, ScenarioError::Param { .. }), "{dur:?}");
    // Longer than 2 h, and too many ticks at a high rate: refused before sampling.
    let day = parse(&format!("{HEAD}duration_s = 86400.0\ncsv = \"x.csv\"\n")).unwrap_err();
    assert!(day.to_string().contains("must be in (0, 7200] s"), "{day}");
    let fast = parse(&format!(
        "{HEAD}rate_hz = 10000\nduration_s = 3600.0\n[[profile]]\nkind = \"step\"\naxis = \"ax\"\namplitude = 1.0\n"
    ))
    .unwrap()
    .sample()
    .unwrap_err();
    assert!(
        matches!(fast, ScenarioError::TooManyTicks { .. }),
        "{fast:?}"
    );
    assert!(
        fast.to_string()
            .contains("3600 s at 10000 Hz is 36000001 ticks, more than the 10000000 accepted"),
        "{fast}"
    );
}

#[test]
fn bad_profile_parameters_name_the_key_value_and_limit() {
    let speed = |body: &str| {
        sample_err(&format!(
            "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"speed_profile\"\n{body}"
        ))
    };
    let m = speed(
        "[[profile.segments]]\nat_s = 1.0\nto_speed_kmh = 30.0\naccel = 2.0\njerk = 4.0\n\
         [[profile.segments]]\nat_s = 2.0\nto_speed = 0.0\naccel = 2.0\njerk = 4.0\n",
    );
    assert!(
        m.contains("`profile[0].segments[1].at_s` = 2: starts before the previous segment ends"),
        "{m}"
    );
    let m = speed("[[profile.segments]]\nat_s = 1.0\nto_speed = 5.0\naccel = 20.0\njerk = 4.0\n");
    assert!(
        m.contains("`profile[0].segments[0].accel` = 20: must be in (0, 15]"),
        "{m}"
    );
    let m = speed("[[profile.segments]]\nat_s = 1.0\naccel = 2.0\njerk = 4.0\n");
    assert!(
        m.contains("`profile[0].segments[0].to_speed` = (missing)"),
        "{m}"
    );
    let m = speed("initial_speed = 3.0\ninitial_speed_kmh = 10.8\nsegments = []\n");
    assert!(m.contains("not both"), "{m}");

    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"step\"\naxis = \"wz\"\namplitude = 11.0\n"
    ));
    assert!(
        m.contains("`profile[0].amplitude` = 11: magnitude must be at most 10"),
        "{m}"
    );

    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"path\"\nspeed = 10.0\nsections = [{{ type = \"turn\", angle_deg = 10.0, radius = 10.0, transition = 5.0 }}]\n"
    ));
    assert!(
        m.contains("`profile[0].sections[0].transition` = 5: longer than the turn's arc"),
        "{m}"
    );

    let corner = |path: &str, radius: f64| {
        sample_err(&format!(
            "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"path\"\n{path}\nsections = [{{ type = \"corner\", radius = {radius:?}, hold_s = 2.0 }}]\n"
        ))
    };
    let m = corner("speed = 10.0", -0.5);
    assert!(
        m.contains("`profile[0].sections[0].radius` = -0.5: magnitude must be in [1, 100000] m"),
        "{m}"
    );
    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"speed_profile\"\nsegments = []\n\
         [[profile]]\nkind = \"path\"\nfollow_speed_profile = true\n\
         sections = [{{ type = \"corner\", radius = 20.0, hold_s = 2.0 }}]\n"
    ));
    assert!(
        m.contains("`profile[1].sections[0].hold_s` = 2: a corner held for a time needs the path's constant `speed`"),
        "{m}"
    );

    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"path\"\nfollow_speed_profile = true\nsections = []\n"
    ));
    assert!(
        m.contains("needs exactly one speed_profile component in the scenario, found 0"),
        "{m}"
    );

    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"rough_ground\"\nrms = 1.0\nwheelbase = 3.8\n"
    ));
    assert!(
        m.contains("`profile[0].wheelbase` = 3.8: needs `speed` or `speed_kmh`"),
        "{m}"
    );

    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"sine\"\naxis = \"ay\"\namplitude = 1.0\nfrequency_hz = 1.0\nfade_s = 3.0\n"
    ));
    assert!(
        m.contains("`profile[0].fade_s` = 3: two fades must fit"),
        "{m}"
    );

    let m = sample_err(&format!(
        "{HEAD}duration_s = 5.0\n[[profile]]\nkind = \"multisine\"\nax = {{ frequencies_hz = [1.0, 2.0], amplitudes = [1.0] }}\n"
    ));
    assert!(
        m.contains("`profile[0].ax.amplitudes` = 1: needs one amplitude per frequency (2)"),
        "{m}"
    );
}

#[test]
fn summed_profiles_beyond_the_limits_are_rejected() {
    let text = format!(
        "{HEAD}duration_s = 2.0\n\
         [[profile]]\nkind = \"step\"\naxis = \"az\"\namplitude = 30.0\nstart_s = 1.0\n\
         [[profile]]\nkind = \"step\"\naxis = \"az\"\namplitude = 30.0\nstart_s = 1.5\n"
    );
    let e = parse(&text).unwrap().sample().unwrap_err();
    assert!(
        matches!(e, ScenarioError::TraceOutOfRange { channel: "az", limit, .. } if limit == 50.0),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("t = 1.5 s: `az` = 60 exceeds the limit 50 m/s^2"),
        "{e}"
    );
}

#[test]
fn csv_scenario_uses_and_truncates_the_recording() {
    let mut tr = VehicleTrace::zeros(0.02, 151);
    for k in 0..tr.len() {
        tr.accel[k][0] = 0.01 * k as f64;
    }
    let dir = temp_path("csvscen");
    std::fs::create_dir_all(&dir).unwrap();
    write_csv(&dir.join("rec.csv"), &tr).unwrap();
    let file = dir.join("s.toml");
    std::fs::write(&file, format!("{HEAD}csv = \"rec.csv\"\n")).unwrap();
    let full = Scenario::from_file(&file).unwrap().sample().unwrap();
    assert_eq!(full.len(), 301);
    assert!(
        (full.accel[3][0] - 0.015).abs() < 1e-12,
        "interpolated at 100 Hz"
    );
    std::fs::write(
        &file,
        format!("{HEAD}csv = \"rec.csv\"\nduration_s = 2.0\n"),
    )
    .unwrap();
    let short = Scenario::from_file(&file).unwrap().sample().unwrap();
    assert_eq!(short.len(), 201);
    std::fs::write(
        &file,
        format!("{HEAD}csv = \"rec.csv\"\nduration_s = 4.0\n"),
    )
    .unwrap();
    let e = Scenario::from_file(&file).unwrap().sample().unwrap_err();
    assert!(
        e.to_string()
            .contains("`duration_s` = 4: longer than the recording"),
        "{e}"
    );
    std::fs::write(&file, format!("{HEAD}csv = \"missing.csv\"\n")).unwrap();
    let e = Scenario::from_file(&file).unwrap().sample().unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }), "{e:?}");
    std::fs::remove_dir_all(&dir).ok();
    let e = Scenario::from_file(&dir.join("s.toml")).unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }), "{e:?}");
}
