//! A fuzz harness on stable Rust: mutation-based, deterministic (seeded), no cargo-fuzz.
//!
//! Every input a user or a network peer can give the program goes through it:
//! * files: platform TOML ([`Platform::from_toml_str`], then IK, Jacobian, FK, workspace check
//!   and a simulated rig from its `[hydraulics]`), controller config TOML
//!   ([`CueingConfig::load_str`], then the classical washout built and stepped), scenario TOML
//!   ([`Scenario::from_toml_str`] and, for motions of at most 2·10^5 ticks, its sampling) and
//!   CSV recordings ([`parse_csv`]);
//! * datagrams: vehicle input packets (`WVM1` without a key and `WVM2` with one), Moog command
//!   and response frames (a decoded response is converted to displacements and solved by FK, as
//!   the link does), and control-port lines;
//! * the simulators' packets (BeamNG `BNG1`, OutSim, mapped onto our frame as the drive does)
//!   and the preview datagram (`WVP1`, and `WVP2` with a key).
//!
//! Inputs are the shipped files and valid frames, mutated: bytes flipped, replaced, deleted,
//! duplicated or inserted, numbers replaced by extremes (`nan`, `1e300`, `-0`, `1e-308`, ...),
//! tokens of the formats inserted, truncation. A panic is caught, counted and reported with the
//! input that caused it; the tests assert there is none.
//!
//! Short runs (part of `cargo test`): `short_fuzz_run_finds_no_panic` and
//! `short_fuzz_of_the_simulator_formats_and_previews_finds_no_panic`. Full run (10^5 files,
//! 10^6 datagrams and 10^6 simulator packets and previews, a few minutes in release):
//! ```sh
//! cargo test --release -p washout-live --test fuzz full -- --ignored --nocapture
//! WASHOUT_FUZZ_FILES=1000000 WASHOUT_FUZZ_DATAGRAMS=10000000 WASHOUT_FUZZ_SEED=7 cargo test ...
//! ```
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use nalgebra::{Vector3, Vector6};
use washout_cueing::classical::ClassicalWashout;
use washout_cueing::{CueInput, CueingAlgorithm, CueingConfig, VehicleMotion};
use washout_kinematics::{FkOptions, Platform, Pose, DEFAULT_PLATFORM_TOML};
use washout_rig::protocol::{
    displacements_from_lengths, lengths_from_displacements, CommandFrame, CommandWord,
    MachineState, ResponseFrame,
};
use washout_rig::{Actuator, Faults, HydraulicParams, SimRig};
use washout_scenario::{parse_csv, Scenario};

use washout_live::control;
use washout_live::formats::beamng::{decode_beamng, encode_beamng};
use washout_live::formats::key::InputKey;
use washout_live::formats::outsim::{decode_outsim, encode_outsim};
use washout_live::formats::preview_wire::{decode_preview, encode_preview};
use washout_live::formats::url::InputFormat;
use washout_live::formats::wvm::MotionPacket;
use washout_live::preview::{PreviewFrame, MAX_SAMPLES};

/// Longest motion sampled per fuzzed scenario, ticks (longer ones are checked, not sampled).
const SAMPLE_TICKS_MAX: f64 = 2e5;

/// A small, fast, seeded generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, one_in: u64) -> bool {
        self.next() % one_in == 0
    }
}

/// What a fuzz run did.
#[derive(Debug, Default)]
struct FuzzReport {
    /// Files tried.
    files: u64,
    /// Files accepted by their parser (then exercised further).
    files_accepted: u64,
    /// Datagrams and lines tried.
    datagrams: u64,
    /// Datagrams and lines accepted by their decoder.
    datagrams_accepted: u64,
    /// Panics caught.
    panics: u64,
    /// The first few panicking inputs (kind and text or bytes).
    examples: Vec<String>,
}

const TEXT_TOKENS: [&str; 30] = [
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e-308",
    "-0.0",
    "0",
    "1e19",
    "-1",
    "2",
    "1e9",
    "18446744073709551616",
    "[",
    "]",
    "=",
    "\n",
    ",",
    "\"",
    "[[profile]]",
    "kind = \"step\"",
    "axis = \"ax\"",
    "amplitude = 1.0",
    "[hydraulics]",
    "[mpc.weights]",
    "[classical]",
    "#",
    "0.5",
    "1e-4",
    "[]",
];

const F64_EXTREMES: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e-308,
    -0.0,
    50.0,
    50.000001,
    f64::MAX,
];

/// Mutate text: a few random edits.
fn mutate_text(rng: &mut Rng, seed: &str) -> String {
    let mut b: Vec<u8> = seed.as_bytes().to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = b.len();
        let at = rng.below(n + 1);
        match rng.below(8) {
            // Replace the number at (or after) `at` with an extreme.
            0 | 1 => {
                if let Some(start) = (at..n).find(|&i| b[i].is_ascii_digit()) {
                    let end = (start..n)
                        .find(|&i| !(b[i].is_ascii_alphanumeric() || b[i] == b'.' || b[i] == b'-'))
                        .unwrap_or(n);
                    let tok = TEXT_TOKENS[rng.below(13)].as_bytes();
                    b.splice(start..end, tok.iter().copied());
                }
            }
            2 => {
                let tok = TEXT_TOKENS[rng.below(TEXT_TOKENS.len())].as_bytes();
                b.splice(at..at, tok.iter().copied());
            }
            3 => {
                let end = (at + 1 + rng.below(40)).min(n);
                b.drain(at.min(end)..end);
            }
            4 => {
                let end = (at + 1 + rng.below(80)).min(n);
                let piece: Vec<u8> = b[at.min(end)..end].to_vec();
                let to = rng.below(b.len() + 1);
                b.splice(to..to, piece);
            }
            5 => {
                if at < n {
                    b[at] = rng.next() as u8;
                }
            }
            6 => {
                if at < n {
                    b[at] ^= 1 << rng.below(8);
                }
            }
            _ => b.truncate(at),
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Mutate a datagram: flips, random bytes, extremes written over 8-byte fields, resizes.
fn mutate_bytes(rng: &mut Rng, seed: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(seed);
    for _ in 0..1 + rng.below(3) {
        let n = out.len();
        match rng.below(7) {
            0 if n > 0 => {
                let i = rng.below(n);
                out[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                out[i] = rng.next() as u8;
            }
            2 if n >= 8 => {
                let i = rng.below(n - 7);
                let v = F64_EXTREMES[rng.below(F64_EXTREMES.len())];
                if rng.chance(2) {
                    out[i..i + 8].copy_from_slice(&v.to_le_bytes());
                } else if i + 4 <= n {
                    out[i..i + 4].copy_from_slice(&(v as f32).to_be_bytes());
                }
            }
            3 => out.truncate(rng.below(n + 1)),
            4 => {
                for _ in 0..rng.below(9) {
                    out.push(rng.next() as u8);
                }
            }
            5 => {
                for b in out.iter_mut() {
                    *b = rng.next() as u8;
                }
            }
            _ => {}
        }
    }
}

/// Exercise an accepted platform: kinematics, workspace, a simulated rig.
fn use_platform(p: &Platform, rng: &mut Rng) {
    let r = |rng: &mut Rng, s: f64| (rng.next() as f64 / u64::MAX as f64 - 0.5) * s;
    let pose = Pose {
        x: r(rng, 0.5),
        y: r(rng, 0.5),
        z: r(rng, 0.5),
        roll: r(rng, 0.5),
        pitch: r(rng, 0.5),
        yaw: r(rng, 0.5),
    };
    let v = p.displacements(&pose);
    let _ = p.jacobian_pose(&pose);
    let _ = p.check_workspace(&pose);
    let _ = p.forward_kinematics(&v, &Pose::NEUTRAL, &FkOptions::default());
    if HydraulicParams::from_platform(p).is_ok() {
        if let Ok(mut rig) = SimRig::new(p) {
            rig.force_engaged();
            let sp = washout_rig::Setpoint::hold(Vector6::repeat(0.01));
            for _ in 0..3 {
                let _ = rig.send(&sp);
                let _ = rig.poll(0.01);
            }
        }
    }
}

/// Exercise an accepted config: the classical washout, built and stepped.
fn use_config(c: &CueingConfig, platform: &Platform) {
    if let Ok(mut w) = ClassicalWashout::new(&c.classical, platform, 0.01) {
        let v = VehicleMotion::from_acceleration(Vector3::new(3.0, -2.0, 0.5), Vector3::zeros());
        for _ in 0..20 {
            let _ = w.step(&CueInput {
                now: v,
                dt: 0.01,
                preview: &[],
            });
        }
    }
}

fn caught(report: &mut FuzzReport, kind: &str, input: impl FnOnce() -> String, ok: bool) {
    if !ok {
        report.panics += 1;
        if report.examples.len() < 5 {
            report.examples.push(format!("{kind}: {}", input()));
        }
    }
}

/// Fuzz `files` text files and `datagrams` datagrams/lines from `seed`.
fn run(files: u64, datagrams: u64, seed: u64) -> FuzzReport {
    let mut rng = Rng(seed | 1);
    let mut report = FuzzReport::default();
    let platform = Platform::default_ifv();
    fuzz_files(files, &mut rng, &platform, &mut report);
    fuzz_datagrams(datagrams, &mut rng, &platform, &mut report);
    report
}

/// The file part of [`run`]: mutated platform, config, scenario and CSV texts.
fn fuzz_files(files: u64, rng: &mut Rng, platform: &Platform, report: &mut FuzzReport) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let configs = [
        washout_cueing::BASELINE_CONFIG_TOML,
        include_str!("../../../problems/configs/mpc-predict.toml"),
    ];
    let scenarios = [
        include_str!("../../../problems/scenarios/double-lane-change-80.toml"),
        include_str!("../../../problems/scenarios/accel-step.toml"),
        include_str!("../../../problems/scenarios/slalom.toml"),
        include_str!("../../../problems/scenarios/offroad-heave.toml"),
    ];
    let csv: String = include_str!("../../../problems/drives/mixed-drive.csv")
        .lines()
        .take(120)
        .flat_map(|l| [l, "\n"])
        .collect();
    let scenario_dir = root.join("problems/scenarios");

    for k in 0..files {
        report.files += 1;
        let kind = k % 4;
        let text = match kind {
            0 => mutate_text(rng, DEFAULT_PLATFORM_TOML),
            1 => {
                let seed = configs[rng.below(configs.len())];
                mutate_text(rng, seed)
            }
            2 => {
                let seed = scenarios[rng.below(scenarios.len())];
                mutate_text(rng, seed)
            }
            _ => mutate_text(rng, &csv),
        };
        let mut sub = Rng(rng.next() | 1);
        let result = catch_unwind(AssertUnwindSafe(|| match kind {
            0 => Platform::from_toml_str(&text, "fuzz.toml")
                .map(|p| use_platform(&p, &mut sub))
                .is_ok(),
            1 => CueingConfig::load_str(&text, "fuzz.toml")
                .map(|c| use_config(&c, platform))
                .is_ok(),
            2 => match Scenario::from_toml_str(&text, &scenario_dir) {
                Ok(sc) => {
                    let ticks = sc.duration_s.unwrap_or(300.0) * sc.rate_hz;
                    if ticks <= SAMPLE_TICKS_MAX {
                        let _ = sc.sample();
                    }
                    true
                }
                Err(_) => false,
            },
            _ => parse_csv(&text, Path::new("fuzz.csv"), 100.0).is_ok(),
        }));
        if let Ok(true) = result {
            report.files_accepted += 1;
        }
        caught(report, "file", || text.clone(), result.is_ok());
    }
}

/// The datagram part of [`run`]: mutated input packets, link frames and control lines.
fn fuzz_datagrams(datagrams: u64, rng: &mut Rng, platform: &Platform, report: &mut FuzzReport) {
    let key = InputKey::new(b"fuzzing key, 32 bytes long......").expect("a valid key");
    let packet = MotionPacket {
        seq: 7,
        t: 1.25,
        accel: [1.0, -2.0, 0.5],
        omega: [0.1, 0.0, -0.3],
    };
    let plain = packet.encode().to_vec();
    let authed = packet.encode_authenticated(&key).to_vec();
    let lengths = lengths_from_displacements(platform, &Vector6::repeat(0.02));
    let command = CommandFrame {
        command: CommandWord::NewPosition,
        values: lengths,
    }
    .encode()
    .to_vec();
    let response = ResponseFrame {
        faults: Faults::NONE,
        discrete_io: 0,
        state: MachineState::from_rig_state(washout_rig::RigState::Engaged),
        values: lengths,
    }
    .encode()
    .to_vec();
    let lines: [&[u8]; 6] = [
        b"mode mpc",
        b"mode classical",
        b"status",
        b"park",
        b"engage",
        b"quit",
    ];
    let fk = FkOptions {
        max_iterations: 30,
        tolerance: 1e-9,
    };
    let mut buf = Vec::with_capacity(128);
    for k in 0..datagrams {
        report.datagrams += 1;
        let kind = k % 5;
        let seed_bytes: &[u8] = match kind {
            0 => &plain,
            1 => &authed,
            2 => &command,
            3 => &response,
            _ => lines[rng.below(lines.len())],
        };
        mutate_bytes(rng, seed_bytes, &mut buf);
        let bytes = &buf;
        let result = catch_unwind(AssertUnwindSafe(|| match kind {
            0 => MotionPacket::decode_with(bytes, None)
                .map(|p| p.motion())
                .is_ok(),
            1 => MotionPacket::decode_with(bytes, Some(&key)).is_ok(),
            2 => CommandFrame::decode(bytes).is_ok(),
            3 => match ResponseFrame::decode(bytes) {
                Ok(r) => {
                    let v = displacements_from_lengths(platform, &r.values);
                    let _ = platform.forward_kinematics(&v, &Pose::NEUTRAL, &fk);
                    true
                }
                Err(_) => false,
            },
            _ => match std::str::from_utf8(bytes) {
                Ok(t) => control::parse(t.trim()).is_ok(),
                Err(_) => false,
            },
        }));
        if let Ok(true) = result {
            report.datagrams_accepted += 1;
        }
        caught(
            report,
            "datagram",
            || format!("kind {kind}: {bytes:02x?}"),
            result.is_ok(),
        );
    }
}

/// Fuzz `datagrams` simulator packets and previews from `seed`: mutated valid `BNG1`, OutSim,
/// `WVP1` and `WVP2` datagrams through their decoders.
fn run_formats(datagrams: u64, seed: u64) -> FuzzReport {
    let mut rng = Rng(seed | 1);
    let mut report = FuzzReport::default();
    let key = InputKey::new(b"fuzzing key, 32 bytes long......").expect("a valid key");
    let (a, w) = (Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.1, 0.0, -0.3));
    let samples = [[0.5, -0.2, 0.1, 0.01, 0.0, -0.02]; 20];
    let frame = PreviewFrame {
        t0: 3.0,
        interval: 0.05,
        samples: &samples,
    };
    let seeds = [
        encode_beamng(&a, &w).to_vec(),
        encode_outsim(12.5, 0.7, &a, &w).to_vec(),
        encode_preview(3, &frame, None),
        encode_preview(4, &frame, Some(&key)),
    ];
    let mut decoded = vec![[0.0; 6]; MAX_SAMPLES];
    let mut buf = Vec::with_capacity(4096);
    for k in 0..datagrams {
        report.datagrams += 1;
        let kind = (k % 4) as usize;
        mutate_bytes(&mut rng, &seeds[kind], &mut buf);
        let bytes = &buf;
        let result = catch_unwind(AssertUnwindSafe(|| match kind {
            0 => decode_beamng(bytes)
                .map(|r| InputFormat::BeamNg.default_map().apply(&r.channels))
                .is_ok(),
            1 => decode_outsim(bytes)
                .map(|r| InputFormat::OutSim.default_map().apply(&r.channels))
                .is_ok(),
            2 => decode_preview(bytes, None, &mut decoded).is_ok(),
            _ => decode_preview(bytes, Some(&key), &mut decoded).is_ok(),
        }));
        if let Ok(true) = result {
            report.datagrams_accepted += 1;
        }
        caught(
            &mut report,
            "datagram",
            || format!("format {kind}: {bytes:02x?}"),
            result.is_ok(),
        );
    }
    report
}

fn check(report: &FuzzReport) {
    println!("{report:?}");
    assert_eq!(report.panics, 0, "panics: {:#?}", report.examples);
    // The mutations are mild enough that parsers accept a share (the deeper code runs)
    // and strong enough that they reject a share (the checks run).
    assert!(report.files_accepted > report.files / 50, "{report:?}");
    assert!(report.files_accepted < report.files, "{report:?}");
    assert!(
        report.datagrams_accepted > report.datagrams / 50,
        "{report:?}"
    );
    assert!(report.datagrams_accepted < report.datagrams, "{report:?}");
}

#[test]
fn short_fuzz_run_finds_no_panic() {
    check(&run(800, 40_000, 0x5eed));
}

#[test]
fn short_fuzz_of_the_simulator_formats_and_previews_finds_no_panic() {
    let report = run_formats(40_000, 0x5eed);
    println!("{report:?}");
    assert_eq!(report.panics, 0, "panics: {:#?}", report.examples);
    assert!(
        report.datagrams_accepted > report.datagrams / 50,
        "{report:?}"
    );
    assert!(report.datagrams_accepted < report.datagrams, "{report:?}");
}

/// The full run of the acceptance figures; see the module documentation.
#[test]
#[ignore = "minutes: run with --ignored (release)"]
fn full() {
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let report = run(
        env("WASHOUT_FUZZ_FILES", 100_000),
        env("WASHOUT_FUZZ_DATAGRAMS", 1_000_000),
        env("WASHOUT_FUZZ_SEED", 1),
    );
    check(&report);
    let formats = run_formats(
        env("WASHOUT_FUZZ_DATAGRAMS", 1_000_000),
        env("WASHOUT_FUZZ_SEED", 1),
    );
    println!("{formats:?}");
    assert_eq!(formats.panics, 0, "panics: {:#?}", formats.examples);
}
