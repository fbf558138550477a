//! Timing the controller (`washout bench`): the distribution of its compute time per tick
//! (p50, p99, max) and the deadline misses over scenarios run offline ([`bench_scenario`]),
//! and Clarabel's solve time on QPs exported by the MPC ([`time_qp`]).
//!
//! A deadline miss is a tick longer than the tick period and, for the MPC, longer than its
//! per-tick budget `mpc.budget_ms`. With several runs of a scenario ([`BenchOptions::repeat`])
//! each tick keeps its shortest time: every run follows the same trajectory (the MPC's budget is
//! then counted, not enforced), a stall of the machine hits one run and not the others.
use std::path::{Path, PathBuf};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use serde::{Deserialize, Serialize};
use washout_cueing::Mode;

use crate::closed_loop::{simulate, HostPreview, SimError, SimOptions};
use crate::load::Loaded;
use crate::metrics::TickTimes;

/// Why a benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A run of a scenario.
    #[error("{scenario}: {source}")]
    Run {
        /// The scenario's name.
        scenario: String,
        /// Cause.
        source: Box<SimError>,
    },
    /// Two runs of one scenario timed different numbers of ticks.
    #[error("the runs timed {first} and {again} ticks: not the same trajectory")]
    NotTheSameTrajectory {
        /// Ticks of the first run.
        first: usize,
        /// Ticks of the other.
        again: usize,
    },
    /// Reading a QP file or its folder.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A file that is not one of Clarabel's JSON problem files.
    #[error("{}: not a Clarabel problem file: {source}", path.display())]
    NotAQp {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: serde_json::Error,
    },
    /// Clarabel refused the problem.
    #[error("{}: Clarabel setup: {reason}", path.display())]
    Setup {
        /// The file.
        path: PathBuf,
        /// Clarabel's message.
        reason: String,
    },
}

/// Deadline figures of a set of ticks.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TickReport {
    /// Scenario name, or `all`.
    pub scenario: String,
    /// Ticks timed.
    pub ticks: usize,
    /// Compute time per tick, µs.
    pub tick_us: TickTimes,
    /// Ticks longer than the tick period.
    pub over_period: usize,
    /// Ticks longer than the MPC budget (`mpc.budget_ms`; MPC only, else 0).
    pub over_budget: usize,
    /// Ticks on which the controller fell back.
    pub fallbacks: usize,
    /// Tick period, ms.
    pub period_ms: f64,
    /// MPC budget, ms (`None` for the classical washout).
    pub budget_ms: Option<f64>,
}

impl TickReport {
    /// The figures of the tick times `samples` (µs; sorted in place).
    pub fn new(
        name: &str,
        samples: &mut [f64],
        period_ms: f64,
        budget_ms: Option<f64>,
        fallbacks: usize,
    ) -> TickReport {
        let tick_us = TickTimes::from_samples(samples);
        TickReport {
            scenario: name.to_string(),
            ticks: samples.len(),
            tick_us,
            over_period: count_over(samples, period_ms * 1e3),
            over_budget: budget_ms.map_or(0, |b| count_over(samples, b * 1e3)),
            fallbacks,
            period_ms,
            budget_ms,
        }
    }
}

/// Keep in `best` each tick's shorter time of `best` and `again`, two runs of one trajectory.
pub fn keep_shortest(best: &mut [f64], again: &[f64]) -> Result<(), BenchError> {
    if best.len() != again.len() {
        return Err(BenchError::NotTheSameTrajectory {
            first: best.len(),
            again: again.len(),
        });
    }
    for (b, a) in best.iter_mut().zip(again) {
        *b = b.min(*a);
    }
    Ok(())
}

/// Ticks in the sorted `sorted_us` (µs) strictly above `limit_us`.
pub fn count_over(sorted_us: &[f64], limit_us: f64) -> usize {
    sorted_us.len() - sorted_us.partition_point(|v| *v <= limit_us)
}

/// How the scenarios are timed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchOptions {
    /// The cueing algorithm.
    pub mode: Mode,
    /// Runs of each scenario; each tick keeps its shortest time.
    pub repeat: usize,
    /// An honest preview of this many seconds through the preview channel (its per-tick work
    /// timed with the tick).
    pub preview_s: Option<f64>,
}

/// One scenario timed: its figures and every tick's time (µs, in tick order).
#[derive(Debug, Clone)]
pub struct ScenarioBench {
    /// The figures.
    pub report: TickReport,
    /// Each tick's (shortest) time, µs.
    pub samples_us: Vec<f64>,
}

/// Time the controller on the scenario `l` (no output files).
pub fn bench_scenario(l: &Loaded, opts: &BenchOptions) -> Result<ScenarioBench, BenchError> {
    let sim = SimOptions {
        realtime_budget: opts.repeat <= 1,
        host_preview: opts.preview_s.map(HostPreview::honest),
        ..SimOptions::default()
    };
    let run = || {
        simulate(&l.name, &l.trace, &l.platform, &l.config, opts.mode, &sim).map_err(|source| {
            BenchError::Run {
                scenario: l.name.clone(),
                source: Box::new(source),
            }
        })
    };
    let res = run()?;
    let mut samples_us = res.tick_samples_us;
    for _ in 1..opts.repeat {
        keep_shortest(&mut samples_us, &run()?.tick_samples_us)?;
    }
    let period_ms = l.trace.dt * 1e3;
    let budget = (opts.mode == Mode::Mpc).then_some(l.config.mpc.budget_ms);
    let mut sorted = samples_us.clone();
    let report = TickReport::new(
        &l.name,
        &mut sorted,
        period_ms,
        budget,
        res.summary.fallbacks,
    );
    Ok(ScenarioBench { report, samples_us })
}

/// The figures of all `runs` together, named `all`: the shortest period and budget among them
/// (a library normally has one of each).
pub fn overall(runs: &[ScenarioBench]) -> TickReport {
    let mut all: Vec<f64> = runs.iter().flat_map(|r| r.samples_us.clone()).collect();
    let period = runs
        .iter()
        .map(|r| r.report.period_ms)
        .fold(f64::INFINITY, f64::min);
    let budget = runs
        .iter()
        .filter_map(|r| r.report.budget_ms)
        .reduce(f64::min);
    let fallbacks = runs.iter().map(|r| r.report.fallbacks).sum();
    TickReport::new("all", &mut all, period, budget, fallbacks)
}

/// Clarabel's JSON problem file (what `save_to_file` writes).
#[derive(Deserialize)]
#[allow(non_snake_case)]
struct QpFile {
    P: CscMatrix<f64>,
    q: Vec<f64>,
    A: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    #[serde(default)]
    settings: DefaultSettings<f64>,
}

/// Timing of one exported QP.
#[derive(Debug, Clone, Serialize)]
pub struct QpTiming {
    /// File name.
    pub file: String,
    /// Variables.
    pub n: usize,
    /// Constraint rows.
    pub m: usize,
    /// Median over the repeats of the solver construction (equilibration, symbolic and first
    /// numeric factorisation setup), s.
    pub setup_s: f64,
    /// Median over the repeats of `solve()`, wall clock, s.
    pub solve_s: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Clarabel's status.
    pub status: String,
    /// Objective ½xᵀPx + qᵀx.
    pub objective: f64,
    /// Solution.
    pub x: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `½ xᵀPx + qᵀx` with `P` holding the upper triangle (off-diagonal entries count twice).
fn objective(p: &CscMatrix<f64>, q: &[f64], x: &[f64]) -> f64 {
    let mut quad = 0.0;
    for col in 0..p.n {
        for idx in p.colptr[col]..p.colptr[col + 1] {
            let row = p.rowval[idx];
            let v = p.nzval[idx];
            quad += if row == col { 1.0 } else { 2.0 } * v * x[row] * x[col];
        }
    }
    let lin: f64 = q.iter().zip(x).map(|(a, b)| a * b).sum();
    0.5 * quad + lin
}

/// Solve one exported QP `repeat` times (a fresh solver each time; at least once) and keep the
/// median times; the stored settings unless `linear_solver` (`qdldl`, `faer`) is given.
pub fn time_qp(
    path: &Path,
    linear_solver: Option<&str>,
    repeat: usize,
) -> Result<QpTiming, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|source| BenchError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut qp: QpFile = serde_json::from_str(&text).map_err(|source| BenchError::NotAQp {
        path: path.to_path_buf(),
        source,
    })?;
    // The file stores an infinite time limit as f64::MAX (as Clarabel's own loader undoes).
    if qp.settings.time_limit == f64::MAX {
        qp.settings.time_limit = f64::INFINITY;
    }
    if let Some(ls) = linear_solver {
        qp.settings.direct_solve_method = ls.to_string();
    }
    let (mut setups, mut solves) = (Vec::new(), Vec::new());
    let mut solution = None;
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        let mut solver =
            DefaultSolver::new(&qp.P, &qp.q, &qp.A, &qp.b, &qp.cones, qp.settings.clone())
                .map_err(|e| BenchError::Setup {
                    path: path.to_path_buf(),
                    reason: e.to_string(),
                })?;
        let t1 = Instant::now();
        solver.solve();
        let t2 = Instant::now();
        setups.push((t1 - t0).as_secs_f64());
        solves.push((t2 - t1).as_secs_f64());
        solution = Some(solver.solution);
    }
    let Some(sol) = solution else {
        unreachable!("the loop runs at least once")
    };
    Ok(QpTiming {
        file: path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        n: qp.P.n,
        m: qp.A.m,
        setup_s: median(&mut setups),
        solve_s: median(&mut solves),
        iterations: sol.iterations,
        status: format!("{:?}", sol.status),
        objective: objective(&qp.P, &qp.q, &sol.x),
        x: sol.x,
    })
}

/// The QP files (`*.json`) of `dir`, sorted.
pub fn qp_files(dir: &Path) -> Result<Vec<PathBuf>, BenchError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| BenchError::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::solver::{DefaultSolver, IPSolver, SolverJSONReadWrite};
    use nalgebra::Vector3;
    use washout_cueing::mpc::{MpcConfig, MpcWashout};
    use washout_cueing::{CueInput, CueingAlgorithm, VehicleMotion};
    use washout_kinematics::Platform;

    /// A QP exported by the MPC, read by our loader, gives the objective that Clarabel's own
    /// loader (`load_from_file`) reports, with both LDL backends, and has the MPC's size.
    #[test]
    fn exported_qp_round_trips_through_our_loader() {
        let platform = Platform::default_ifv();
        let mut mpc = MpcWashout::new(&MpcConfig::default(), &platform, 0.01).unwrap();
        let now = VehicleMotion::from_acceleration(
            Vector3::new(1.0, 0.5, 0.0),
            Vector3::new(0.0, 0.0, 0.1),
        );
        for _ in 0..20 {
            mpc.step(&CueInput {
                now,
                dt: 0.01,
                preview: &[],
            })
            .unwrap();
        }
        let dir = std::env::temp_dir().join(format!("washout-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("qp.json");
        mpc.export_qp(&path).unwrap();
        assert_eq!(qp_files(&dir).unwrap(), vec![path.clone()]);

        let ours = time_qp(&path, None, 2).unwrap();
        let mut f = std::fs::File::open(&path).unwrap();
        let mut theirs = DefaultSolver::<f64>::load_from_file(&mut f, None).unwrap();
        theirs.solve();
        assert_eq!(ours.status, "Solved");
        assert_eq!(format!("{:?}", theirs.solution.status), "Solved");
        let obj = theirs.solution.obj_val;
        assert!(obj.abs() > 1e-9, "a moving vehicle gives a non-trivial QP");
        assert!(
            (ours.objective - obj).abs() <= 1e-6 * (1.0 + obj.abs()),
            "{} vs {obj}",
            ours.objective
        );
        assert_eq!((ours.n, ours.m), mpc.qp_size());
        assert!(ours.solve_s > 0.0 && ours.setup_s > 0.0);

        let faer = time_qp(&path, Some("faer"), 1).unwrap();
        assert_eq!(faer.status, "Solved");
        assert!((faer.objective - obj).abs() <= 1e-5 * (1.0 + obj.abs()));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn keep_shortest_takes_the_minimum_per_tick() {
        let mut best = vec![3.0, 1.0, 7.5];
        keep_shortest(&mut best, &[2.0, 4.0, 7.5]).unwrap();
        assert_eq!(best, vec![2.0, 1.0, 7.5]);
        let e = keep_shortest(&mut best, &[1.0]).unwrap_err();
        assert!(e.to_string().contains("3 and 1 ticks"), "{e}");
    }

    #[test]
    fn count_over_is_strict() {
        let v = [1.0, 2.0, 2.0, 3.0, 10.0];
        assert_eq!(count_over(&v, 2.0), 2);
        assert_eq!(count_over(&v, 0.5), 5);
        assert_eq!(count_over(&v, 10.0), 0);
    }

    /// A report counts the ticks over the period and over the budget from the samples, and the
    /// overall report pools the scenarios' samples (not their percentiles) with the shortest
    /// period and budget.
    #[test]
    fn reports_count_misses_and_pool_the_samples() {
        let mut a = vec![5000.0, 100.0, 20000.0, 300.0];
        let r = TickReport::new("a", &mut a, 10.0, Some(4.0), 1);
        assert_eq!((r.ticks, r.over_period, r.over_budget), (4, 1, 2));
        assert_eq!(r.tick_us.max, 20000.0);
        let runs = [
            ScenarioBench {
                report: r,
                samples_us: vec![5000.0, 100.0, 20000.0, 300.0],
            },
            ScenarioBench {
                report: TickReport::new("b", &mut [200.0], 5.0, Some(3.0), 2),
                samples_us: vec![200.0],
            },
        ];
        let all = overall(&runs);
        assert_eq!(all.scenario, "all");
        assert_eq!((all.ticks, all.fallbacks), (5, 3));
        assert_eq!((all.period_ms, all.budget_ms), (5.0, Some(3.0)));
        // Over 5 ms: 20000; over 3 ms: 5000 and 20000.
        assert_eq!((all.over_period, all.over_budget), (1, 2));
        let classical = TickReport::new("c", &mut [1.0], 10.0, None, 0);
        assert_eq!(classical.over_budget, 0);
    }

    /// Two runs of the classical washout on one scenario follow one trajectory: the repeated
    /// bench times every tick of it once, at the scenario's own period, without a budget.
    #[test]
    fn a_repeated_bench_times_the_same_ticks() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/scenarios");
        let l = crate::load::load(
            &crate::load::MotionSource::scenario(&dir.join("accel-step.toml")),
            None,
            None,
        )
        .unwrap();
        let opts = BenchOptions {
            mode: Mode::Classical,
            repeat: 2,
            preview_s: None,
        };
        let b = bench_scenario(&l, &opts).unwrap();
        assert_eq!(b.samples_us.len(), l.trace.len());
        assert_eq!(b.report.ticks, l.trace.len());
        assert_eq!(b.report.budget_ms, None);
        assert!((b.report.period_ms - 1e3 * l.trace.dt).abs() < 1e-12);
        assert!(b.samples_us.iter().all(|t| t.is_finite() && *t >= 0.0));
    }
}
