//! The real drives converted from the KITTI raw OXTS data: the converted output against the
//! INS's own speed (turns, braking, standstill), and the committed CSVs and scenario files
//! against the converter and the evaluation protocol.
//!
//! The raw data lives outside the repository at `<repo>/../shared/data/kitti-oxts`. When it is
//! missing the tests fail if the environment variable `CI` is set, and otherwise print a skip
//! line. The 13 drives are read and converted once per test binary.

mod common;

use std::path::PathBuf;
use std::sync::OnceLock;

use common::{convert_once, drives_dir, scenarios_dir};
use washout_scenario::kitti::{self, Conversion, Drive, Frame, Options, DRIVES, GAP_STEP_S};
use washout_scenario::{read_csv, Motion, Scenario, ScenarioSet};

/// The evaluation protocol, fixed before any tuning: these KITTI drives are validation, the
/// others training.
const VALIDATION: [&str; 5] = [
    "2011_09_26_drive_0117",
    "2011_09_29_drive_0071",
    "2011_09_30_drive_0027",
    "2011_09_30_drive_0034",
    "2011_10_03_drive_0042",
];

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/kitti-oxts"
    ))
}

struct Converted {
    name: &'static str,
    /// Times of the measured frames, s since the first (the conversion's time base).
    t: Vec<f64>,
    /// The measured frames, raw.
    f: Vec<Frame>,
    conv: Conversion,
}

impl Converted {
    fn new(name: &'static str, drive: &Drive, conv: Conversion) -> Self {
        let (t, f) = drive.measured().into_iter().map(|(_, t, f)| (t, f)).unzip();
        Converted { name, t, f, conv }
    }

    /// The INS's raw forward speed at the converted samples (linear between measured
    /// frames), m/s.
    fn raw_speed(&self) -> Vec<f64> {
        let (t, f) = (&self.t, &self.f);
        let mut i = 0;
        self.conv
            .trace
            .t
            .iter()
            .map(|&tk| {
                while i + 2 < t.len() && t[i + 1] < tk {
                    i += 1;
                }
                let s = ((tk - t[i]) / (t[i + 1] - t[i])).clamp(0.0, 1.0);
                f[i].vf + s * (f[i + 1].vf - f[i].vf)
            })
            .collect()
    }

    /// Mean of the converted channel `c` over `from_s <= t <= to_s`.
    fn mean(&self, c: usize, from_s: f64, to_s: f64) -> f64 {
        let tr = &self.conv.trace;
        let ks: Vec<usize> = (0..tr.len())
            .filter(|&k| tr.t[k] >= from_s && tr.t[k] <= to_s)
            .collect();
        ks.iter().map(|&k| tr.channels(k)[c]).sum::<f64>() / ks.len() as f64
    }
}

fn drives() -> Option<&'static [Converted]> {
    static ONCE: OnceLock<Option<Vec<Converted>>> = OnceLock::new();
    convert_once(&ONCE, &data_dir(), |dir| {
        DRIVES
            .iter()
            .map(|&name| {
                let (drive, conv) = kitti::convert_dir(&dir.join(name), &Options::default())
                    .unwrap_or_else(|e| panic!("{e}"));
                Converted::new(name, &drive, conv)
            })
            .collect()
    })
}

macro_rules! drives_or_skip {
    () => {
        match drives() {
            Some(d) => d,
            None => {
                println!(
                    "skipped: no KITTI OXTS drives at {} (the raw data is not in the repository)",
                    data_dir().display()
                );
                return;
            }
        }
    };
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

#[test]
fn committed_drives_match_the_converter() {
    let drives = drives_or_skip!();
    for c in drives {
        let file = drives_dir().join(format!("kitti-{}.csv", c.name));
        let regenerate = format!(
            "{}: regenerate with `cargo run --release -p washout-scenario --example convert_kitti` (see problems/drives/kitti.SOURCE.md)",
            file.display()
        );
        let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{regenerate}: {e}"));
        let comments: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("# ")).collect();
        let want_comments = kitti::provenance(c.name, &Options::default(), &c.conv.diagnostics);
        assert_eq!(comments, want_comments, "{regenerate}");
        let got = read_csv(&file, 50.0).unwrap_or_else(|e| panic!("{e}"));
        let want = &c.conv.trace;
        assert_eq!(got.len(), want.len(), "{regenerate}");
        for k in 0..got.len() {
            for (a, b) in got.channels(k).iter().zip(want.channels(k)) {
                assert!(
                    (a - b).abs() <= 0.5e-4 + 1e-9,
                    "{regenerate}: sample {k}: csv {a} vs converter {b}"
                );
            }
        }
        // The scenario plays it at 100 Hz from the first measured frame.
        let sc_file = scenarios_dir().join(format!("kitti-{}.toml", c.name));
        let sc = Scenario::from_file(&sc_file).unwrap_or_else(|e| panic!("{e}"));
        let tr = sc.sample().unwrap();
        assert_eq!(tr.len(), 2 * got.len() - 1);
        assert!((tr.duration() - got.duration()).abs() < 1e-9);
    }
}

#[test]
fn each_drive_has_a_scenario_in_its_protocol_set() {
    // Needs no raw data: the committed files against the protocol above.
    for name in DRIVES {
        let file = drives_dir().join(format!("kitti-{name}.csv"));
        let sc_file = scenarios_dir().join(format!("kitti-{name}.toml"));
        let sc = Scenario::from_file(&sc_file).unwrap_or_else(|e| panic!("{e}"));
        let Motion::Csv(csv) = &sc.motion else {
            panic!("{}: not a recording", sc_file.display());
        };
        assert_eq!(
            csv.canonicalize().unwrap(),
            file.canonicalize().unwrap(),
            "{}",
            sc_file.display()
        );
        let set = if VALIDATION.contains(&name) {
            ScenarioSet::Validation
        } else {
            ScenarioSet::Training
        };
        assert_eq!(sc.set, set, "{}", sc_file.display());
        let text = std::fs::read_to_string(&sc_file).unwrap();
        assert!(text.contains("CC BY-NC-SA 3.0"), "{}", sc_file.display());
        assert!(
            text.contains(&format!("set = \"{set}\"")),
            "{}",
            sc_file.display()
        );
    }
    assert_eq!(DRIVES.len(), 13);
    assert!(VALIDATION.iter().all(|v| DRIVES.contains(v)));
    let licence = std::fs::read_to_string(drives_dir().join("kitti.SOURCE.md")).unwrap();
    assert!(licence.contains("CC BY-NC-SA 3.0") && licence.contains("Geiger"));
}

#[test]
fn in_turns_lateral_acceleration_is_speed_times_yaw_rate() {
    // The centripetal acceleration of the INS's own raw speed and the converted yaw rate:
    // a_y = v w_z in steady cornering (sideslip and the slope's share are small).
    let drives = drives_or_skip!();
    let (mut all_ay, mut all_vw) = (Vec::new(), Vec::new());
    for c in drives {
        let tr = &c.conv.trace;
        let v = c.raw_speed();
        let ks: Vec<usize> = (0..tr.len())
            .filter(|&k| tr.omega[k][2].abs() > 0.05 && v[k] > 2.0)
            .collect();
        let ay: Vec<f64> = ks.iter().map(|&k| tr.accel[k][1]).collect();
        let vw: Vec<f64> = ks.iter().map(|&k| v[k] * tr.omega[k][2]).collect();
        let r = pearson(&ay, &vw);
        let ratio = ay.iter().zip(&vw).map(|(a, b)| a * b).sum::<f64>()
            / vw.iter().map(|b| b * b).sum::<f64>();
        let peak = vw.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        println!(
            "{}: {:6.1} s turning (peak |v wz| {peak:.2} m/s^2): corr {r:.3}, ratio a_y / (v wz) {ratio:.3}",
            c.name,
            ks.len() as f64 * tr.dt
        );
        assert!(ks.len() as f64 * tr.dt > 2.0, "{}: no turn", c.name);
        assert!(r > 0.8, "{}: correlation {r}", c.name);
        assert!((ratio - 1.0).abs() < 0.1, "{}: ratio {ratio}", c.name);
        all_ay.extend(ay);
        all_vw.extend(vw);
    }
    let r = pearson(&all_ay, &all_vw);
    println!("all drives: corr {r:.3}");
    assert!(r > 0.95, "pooled correlation {r}");
}

#[test]
fn braking_decelerates_along_x_as_the_speed_falls() {
    // Braking segments from the raw measured frames alone: the speed falls at every frame,
    // with no gap, for at least 2 s and by more than 1.5 m/s in all. Over each the converted
    // a_x is negative, and its mean is the mean rate of change of the speed: within 20 % on
    // 19 segments in 20 (a GNSS correction of the speed, such as 2011_09_30_drive_0028 near
    // 90 s, puts a segment off), the median ratio within 5 %.
    let drives = drives_or_skip!();
    let mut ratios = Vec::new();
    for c in drives {
        let (t, f) = (&c.t, &c.f);
        let mut i = 0;
        while i + 1 < t.len() {
            let mut j = i;
            while j + 1 < t.len() && f[j + 1].vf < f[j].vf && t[j + 1] - t[j] <= GAP_STEP_S {
                j += 1;
            }
            let (dt, dv) = (t[j] - t[i], f[j].vf - f[i].vf);
            if dt >= 2.0 && dv < -1.5 {
                let ax = c.mean(0, t[i], t[j]);
                let rate = dv / dt;
                println!(
                    "{} {:6.1}-{:6.1} s: vf {:5.2} -> {:5.2} m/s, dv/dt {rate:6.3}, mean a_x {ax:6.3} m/s^2",
                    c.name, t[i], t[j], f[i].vf, f[j].vf
                );
                assert!(ax < 0.0, "{} at {} s: a_x {ax}", c.name, t[i]);
                ratios.push(ax / rate);
            }
            i = j + 1;
        }
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    let off = ratios.iter().filter(|r| (*r - 1.0).abs() > 0.2).count();
    println!(
        "{} braking segments: median a_x / (dv/dt) {median:.3}, {off} off by more than 20 %",
        ratios.len()
    );
    assert!(ratios.len() >= 20, "{} braking segments", ratios.len());
    assert!((median - 1.0).abs() < 0.05, "median ratio {median}");
    assert!(
        off * 20 <= ratios.len(),
        "{off} of {} segments off",
        ratios.len()
    );
}

#[test]
fn standing_still_the_converted_acceleration_vanishes_also_on_a_slope() {
    // Standstill: the raw speed below 0.03 m/s for 1 s on either side. The INS's specific
    // force then is gravity alone, tilted by the road (up to 0.8 m/s^2 in x or y), and the
    // converted acceleration is zero.
    let drives = drives_or_skip!();
    let (mut seen, mut slopes) = (0, 0);
    for c in drives {
        let (t, f) = (&c.t, &c.f);
        let still = |i: usize| {
            (0..t.len())
                .filter(|&j| (t[j] - t[i]).abs() <= 1.0)
                .all(|j| f[j].vf.abs() < 0.03)
        };
        let frames: Vec<usize> = (0..t.len()).filter(|&i| still(i)).collect();
        if frames.is_empty() {
            continue;
        }
        let tr = &c.conv.trace;
        let ks: Vec<usize> = (0..tr.len())
            .filter(|&k| frames.iter().any(|&i| (t[i] - tr.t[k]).abs() <= 0.05))
            .collect();
        let mut mean = [0.0; 3];
        let mut worst = 0.0f64;
        for &k in &ks {
            for (m, a) in mean.iter_mut().zip(tr.accel[k]) {
                *m += a / ks.len() as f64;
                worst = worst.max(a.abs());
            }
        }
        let raw = frames.iter().fold([0.0f64; 2], |m, &i| {
            [
                m[0] + f[i].f[0] / frames.len() as f64,
                m[1] + f[i].f[1] / frames.len() as f64,
            ]
        });
        println!(
            "{}: {:5.1} s still, raw f_x {:6.3} f_y {:6.3}; converted mean {:6.3} {:6.3} {:6.3}, largest {worst:.3} m/s^2",
            c.name,
            ks.len() as f64 * tr.dt,
            raw[0],
            raw[1],
            mean[0],
            mean[1],
            mean[2]
        );
        assert!(mean.iter().all(|m| m.abs() < 0.02), "{}: {mean:?}", c.name);
        assert!(worst < 0.1, "{}: largest {worst}", c.name);
        seen += 1;
        if raw[0].abs().max(raw[1].abs()) > 0.3 {
            slopes += 1;
        }
    }
    assert!(seen >= 3, "{seen} drives stand still");
    assert!(slopes >= 2, "{slopes} stand on a slope");
}
