//! Criterion benchmarks of one control tick along recorded vehicle motion:
//!
//! * `mpc_tick/h{1,2,4}s_{qdldl,faer}` — the full MPC tick ([`MpcWashout::step`]: data update,
//!   Clarabel solve, fallback check) for horizons of 1, 2 (the default) and 4 s with the number of
//!   prediction steps fixed at the default `mpc.steps` (the geometric grid stretches, the QP keeps
//!   its size), with each of Clarabel's two sparse LDL backends;
//! * `classical_tick` — the classical washout's tick;
//! * `live_tick/{mpc,classical}` — the whole live-loop tick with the simulated rig: cueing step,
//!   supervisor (true inverse kinematics, limits), `SimRig::send` and `SimRig::poll` (hydraulics
//!   and forward kinematics of the measured pose).
//!
//! The vehicle motion of a few library scenarios is sampled first. Each benchmark iteration is a
//! real tick continuing along that recorded input: the controller is built, warmed up for
//! [`WARM_TICKS`] ticks (untimed), and then every timed iteration steps the next recorded tick;
//! at the end of a scenario the next one starts the same way (untimed). Criterion reports the
//! mean; the tail is measured by a separate deterministic pass per benchmark that times every
//! recorded tick after the warm-up once and writes p50/p99/max (and ticks over the 10 ms tick
//! and the 4 ms MPC budget) to `target/bench-ticks/ticks.json` and `ticks.md`, and prints it.
//!
//! Run: `cargo bench --bench mpc` (pinned like a 2-core rig computer: `taskset -c 1 cargo bench
//! --bench mpc`; see docs/benchmarks.md).
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use washout_cueing::BASELINE_CONFIG_TOML as DEFAULT_CONFIG_TOML;
use washout_cueing::{
    build, CueInput, CueStatus, CueingAlgorithm, CueingConfig, Mode, PlatformMotion, VehicleMotion,
};
use washout_kinematics::Platform;
use washout_rig::{Actuator, SimRig, Supervisor, SupervisorConfig};
use washout_scenario::Scenario;
use washout_sim::metrics::TickTimes;

/// Untimed ticks at the start of every scenario before timing starts (1 s at 100 Hz).
const WARM_TICKS: usize = 100;
/// The scenarios replayed, from `problems/scenarios`.
const SCENARIOS: [&str; 4] = [
    "double-lane-change-80.toml",
    "braking-60.toml",
    "slalom.toml",
    "offroad-heave.toml",
];

/// The recorded vehicle motion of one scenario.
struct Recorded {
    name: String,
    motions: Vec<VehicleMotion>,
}

fn tape() -> (Vec<Recorded>, f64) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/scenarios");
    let mut dt = 0.0;
    let recs = SCENARIOS
        .iter()
        .map(|f| {
            let sc = Scenario::from_file(&dir.join(f)).expect("library scenario parses");
            let tr = sc.sample().expect("library scenario samples");
            dt = tr.dt;
            let motions = (0..tr.t.len())
                .map(|k| {
                    VehicleMotion::from_acceleration(
                        Vector3::from(tr.accel[k]),
                        Vector3::from(tr.omega[k]),
                    )
                })
                .collect();
            Recorded {
                name: sc.name.clone(),
                motions,
            }
        })
        .collect();
    (recs, dt)
}

/// One loop under test: rebuilt at every scenario start, then stepped tick by tick.
trait TickLoop {
    /// One tick with the vehicle motion `now`; true when the controller fell back.
    fn tick(&mut self, now: &VehicleMotion) -> bool;
}

/// The cueing algorithm alone.
struct CueLoop {
    alg: Box<dyn CueingAlgorithm>,
    dt: f64,
}

impl TickLoop for CueLoop {
    fn tick(&mut self, now: &VehicleMotion) -> bool {
        let out = self
            .alg
            .step(&CueInput {
                now: *now,
                dt: self.dt,
                preview: &[],
            })
            .expect("cueing step");
        black_box(&out.command);
        matches!(out.status, CueStatus::Fallback(_))
    }
}

/// Cueing, supervisor (IK + limits) and the simulated rig, as the live loop runs them.
struct LiveLoop {
    cue: CueLoop,
    sup: Supervisor,
    rig: SimRig,
}

impl TickLoop for LiveLoop {
    fn tick(&mut self, now: &VehicleMotion) -> bool {
        let out = self
            .cue
            .alg
            .step(&CueInput {
                now: *now,
                dt: self.cue.dt,
                preview: &[],
            })
            .expect("cueing step");
        let sp = self.sup.update_pose(&out.command.pose).setpoint;
        self.rig.send(&sp).expect("rig accepts the setpoint");
        let fb = self.rig.poll(self.cue.dt).expect("rig feedback");
        black_box(&fb);
        matches!(out.status, CueStatus::Fallback(_))
    }
}

/// How to build a loop for a scenario whose first sample is `first`.
type Factory = Box<dyn Fn(&VehicleMotion) -> Box<dyn TickLoop>>;

fn cue_factory(mode: Mode, cfg: CueingConfig, platform: Platform, dt: f64) -> Factory {
    Box::new(move |first| {
        let mut alg = build(mode, &cfg, &platform, dt).expect("controller builds");
        alg.reset(&PlatformMotion::neutral(), first)
            .expect("controller resets");
        Box::new(CueLoop { alg, dt })
    })
}

fn live_factory(mode: Mode, cfg: CueingConfig, platform: Platform, dt: f64) -> Factory {
    Box::new(move |first| {
        let mut alg = build(mode, &cfg, &platform, dt).expect("controller builds");
        alg.reset(&PlatformMotion::neutral(), first)
            .expect("controller resets");
        let sup = Supervisor::new(&platform, dt, SupervisorConfig::default()).expect("supervisor");
        let mut rig = SimRig::new(&platform).expect("simulated rig");
        rig.force_engaged();
        Box::new(LiveLoop {
            cue: CueLoop { alg, dt },
            sup,
            rig,
        })
    })
}

/// Replays the recorded scenarios one tick at a time, cycling through them.
struct Replay<'a> {
    tape: &'a [Recorded],
    make: &'a Factory,
    scenario: usize,
    k: usize,
    lp: Box<dyn TickLoop>,
}

impl<'a> Replay<'a> {
    fn new(tape: &'a [Recorded], make: &'a Factory) -> Self {
        let mut r = Replay {
            tape,
            make,
            scenario: 0,
            k: 0,
            lp: make(&tape[0].motions[0]),
        };
        r.start(0);
        r
    }

    /// Build the loop for scenario `s` and warm it up (untimed).
    fn start(&mut self, s: usize) {
        let m = &self.tape[s].motions;
        self.scenario = s;
        self.lp = (self.make)(&m[0]);
        for now in &m[..WARM_TICKS] {
            self.lp.tick(now);
        }
        self.k = WARM_TICKS;
    }

    /// Time the next recorded tick; moves on to the next scenario (untimed) at the end of one.
    fn timed_tick(&mut self) -> (Duration, bool) {
        if self.k >= self.tape[self.scenario].motions.len() {
            self.start((self.scenario + 1) % self.tape.len());
        }
        let now = self.tape[self.scenario].motions[self.k];
        let t0 = Instant::now();
        let fb = self.lp.tick(&now);
        let el = t0.elapsed();
        self.k += 1;
        (el, fb)
    }
}

/// Tail figures of one benchmark over every recorded tick after the warm-up.
#[derive(serde::Serialize)]
struct Tail {
    ticks: usize,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    mean_us: f64,
    over_tick: usize,
    over_budget: usize,
    fallbacks: usize,
    scenarios: Vec<String>,
}

/// Every recorded tick after each scenario's warm-up, once (`limit` caps the count per scenario).
fn tail_pass(tape: &[Recorded], make: &Factory, dt: f64, budget_ms: f64, limit: usize) -> Tail {
    let mut samples = Vec::new();
    let mut fallbacks = 0;
    for (s, rec) in tape.iter().enumerate() {
        let mut r = Replay::new(tape, make);
        r.start(s);
        let n = (rec.motions.len() - WARM_TICKS).min(limit);
        for _ in 0..n {
            let (el, fb) = r.timed_tick();
            samples.push(el.as_secs_f64() * 1e6);
            fallbacks += fb as usize;
        }
    }
    let over = |lim_us: f64| samples.iter().filter(|v| **v > lim_us).count();
    let over_tick = over(dt * 1e6);
    let over_budget = over(budget_ms * 1e3);
    let mean_us = samples.iter().sum::<f64>() / samples.len().max(1) as f64;
    let t = TickTimes::from_samples(&mut samples);
    Tail {
        ticks: samples.len(),
        p50_us: t.p50,
        p99_us: t.p99,
        max_us: t.max,
        mean_us,
        over_tick,
        over_budget,
        fallbacks,
        scenarios: tape.iter().map(|r| r.name.clone()).collect(),
    }
}

fn out_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    target.join("bench-ticks")
}

/// Merge `tail` under `name` into `ticks.json` and rewrite `ticks.md`.
fn record(name: &str, tail: &Tail) {
    println!(
        "{name}: tail over {} recorded ticks: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs, mean {:.1} µs, over 10 ms {}, over budget {}, fallbacks {}",
        tail.ticks, tail.p50_us, tail.p99_us, tail.max_us, tail.mean_us, tail.over_tick, tail.over_budget, tail.fallbacks
    );
    let dir = out_dir();
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("cannot create {}: {e}", dir.display());
        return;
    }
    let json_path = dir.join("ticks.json");
    let mut all: serde_json::Map<String, serde_json::Value> = std::fs::read_to_string(&json_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    all.insert(
        name.to_string(),
        serde_json::to_value(tail).expect("tail serialises"),
    );
    let text = serde_json::to_string_pretty(&all).expect("map serialises");
    if let Err(e) = std::fs::write(&json_path, text + "\n") {
        eprintln!("cannot write {}: {e}", json_path.display());
    }
    let mut md = String::from(
        "| bench | ticks | p50 µs | p99 µs | max µs | mean µs | > 10 ms | > budget | fallbacks |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (k, v) in &all {
        let f = |key: &str| v.get(key).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
        md.push_str(&format!(
            "| {k} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} | {:.0} | {:.0} |\n",
            f("ticks"),
            f("p50_us"),
            f("p99_us"),
            f("max_us"),
            f("mean_us"),
            f("over_tick"),
            f("over_budget"),
            f("fallbacks")
        ));
    }
    let md_path = dir.join("ticks.md");
    if let Err(e) = std::fs::write(&md_path, md) {
        eprintln!("cannot write {}: {e}", md_path.display());
    }
}

/// Criterion's measured benchmark plus, once, the tail pass.
fn bench_loop(c: &mut Criterion, name: &str, tape: &[Recorded], make: Factory, dt: f64, bud: f64) {
    // `cargo bench` passes `--bench`; `cargo test --benches` does not, and `cargo bench --
    // --test` adds `--test` (criterion's test mode, each routine once): keep those short.
    let measuring =
        std::env::args().any(|a| a == "--bench") && !std::env::args().any(|a| a == "--test");
    let mut tail_done = false;
    // One replay for the whole benchmark, so criterion's samples walk along the tape.
    let mut replay = Replay::new(tape, &make);
    c.bench_function(name, |b| {
        if !tail_done {
            tail_done = true;
            let limit = if measuring { usize::MAX } else { 3 };
            let tail = tail_pass(tape, &make, dt, bud, limit);
            if measuring {
                record(name, &tail);
            }
        }
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                total += replay.timed_tick().0;
            }
            total
        })
    });
}

fn benches(c: &mut Criterion) {
    let (tape, dt) = tape();
    let platform = Platform::default_ifv();
    let base = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default.toml").expect("config");
    let budget = base.mpc.budget_ms;
    for h in [1.0, 2.0, 4.0] {
        for solver in ["qdldl", "faer"] {
            let mut cfg = base.clone();
            cfg.mpc.horizon_s = h;
            cfg.mpc.solver.linear_solver = solver.into();
            let name = format!("mpc_tick/h{h:.0}s_{solver}");
            let make = cue_factory(Mode::Mpc, cfg, platform.clone(), dt);
            bench_loop(c, &name, &tape, make, dt, budget);
        }
    }
    let make = cue_factory(Mode::Classical, base.clone(), platform.clone(), dt);
    bench_loop(c, "classical_tick", &tape, make, dt, budget);
    for mode in [Mode::Mpc, Mode::Classical] {
        let make = live_factory(mode, base.clone(), platform.clone(), dt);
        bench_loop(c, &format!("live_tick/{mode}"), &tape, make, dt, budget);
    }
}

criterion_group! {
    name = group;
    config = Criterion::default()
        .sample_size(50)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(5));
    targets = benches
}
criterion_main!(group);
