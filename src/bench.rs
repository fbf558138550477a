//! `washout bench`: check a rig computer in a minute.
//!
//! * Default: run every scenario of the library offline (no output files) in MPC mode (or
//!   `--mode classical`) and print the distribution of the controller's compute time per tick
//!   (p50, p99, max) and the deadline misses — ticks longer than the tick period and, for the
//!   MPC, longer than its per-tick budget `mpc.budget_ms` — per scenario and overall.
//! * `--qp-dir DIR`: load every QP exported by `washout run --export-qp DIR` (Clarabel's JSON),
//!   build a Clarabel solver with the settings stored in the file (the MPC's) and time `solve()`
//!   with a wall clock; `--json` prints one record per QP (times, iterations, status, objective,
//!   solution) for `benches/qp_compare/compare.py`.
use std::path::{Path, PathBuf};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use serde::{Deserialize, Serialize};
use washout_cueing::Mode;

use washout_sim::metrics::TickTimes;
use washout_sim::{load, MotionSource};

use crate::args::FileArgs;
use crate::run::AppError;
use washout_sim::{simulate, SimOptions};

/// Arguments of `washout bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Cueing algorithm.
    #[arg(long, default_value = "mpc")]
    pub mode: Mode,
    /// Folder of scenario files (`*.toml`).
    #[arg(long, default_value = "problems/scenarios")]
    pub scenarios: PathBuf,
    /// `--platform`, `--config`.
    #[command(flatten)]
    pub files: FileArgs,
    /// Time Clarabel on the QPs exported into this folder instead of running scenarios.
    #[arg(long)]
    pub qp_dir: Option<PathBuf>,
    /// With `--qp-dir`: override the stored sparse LDL backend (`qdldl` or `faer`).
    #[arg(long)]
    pub linear_solver: Option<String>,
    /// With `--qp-dir`: solve each QP this many times (fresh solver each time) and keep the
    /// median time. Over scenarios: run each scenario this many times and keep each tick's
    /// shortest time (the algorithm's own cost: a stall of the machine hits one run, not all);
    /// with more than one run the MPC's wall-clock budget is not enforced, so that every run
    /// follows the same trajectory, and ticks over it are counted, not fallen back on.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Time the ticks with an honest S-second preview through the preview channel (its
    /// resampling and check are part of the timed tick), as `washout run --preview-s`.
    #[arg(long)]
    pub preview_s: Option<f64>,
}

/// Deadline figures of a set of ticks.
#[derive(Debug, Clone, Serialize)]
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

/// Keep in `best` each tick's shorter time of `best` and `again`, two runs of one trajectory.
pub fn keep_shortest(best: &mut [f64], again: &[f64]) -> Result<(), String> {
    if best.len() != again.len() {
        return Err(format!(
            "the runs timed {} and {} ticks: not the same trajectory",
            best.len(),
            again.len()
        ));
    }
    for (b, a) in best.iter_mut().zip(again) {
        *b = b.min(*a);
    }
    Ok(())
}

/// Ticks in the sorted `samples` (µs) strictly above `limit_us`.
pub fn count_over(sorted_us: &[f64], limit_us: f64) -> usize {
    sorted_us.len() - sorted_us.partition_point(|v| *v <= limit_us)
}

fn report(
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

/// Run `washout bench`.
pub fn main(args: BenchArgs) -> Result<(), AppError> {
    if let Some(dir) = &args.qp_dir {
        return qp_main(dir, &args);
    }
    let files = washout_scenario::library(&args.scenarios)?;
    if files.is_empty() {
        return Err(format!("no scenario files (*.toml) in {}", args.scenarios.display()).into());
    }
    let mut reports = Vec::new();
    let mut all = Vec::new();
    let mut all_fb = 0;
    let mut periods = Vec::new();
    let mut budgets = Vec::new();
    for f in &files {
        let l = load(
            &MotionSource::scenario(f),
            args.files.platform(),
            args.files.config(),
        )?;
        let opts = SimOptions {
            realtime_budget: args.repeat <= 1,
            host_preview: args
                .preview_s
                .map(washout_sim::closed_loop::HostPreview::honest),
            ..SimOptions::default()
        };
        let mut res = simulate(&l.name, &l.trace, &l.platform, &l.config, args.mode, &opts)?;
        for _ in 1..args.repeat {
            let again = simulate(&l.name, &l.trace, &l.platform, &l.config, args.mode, &opts)?;
            keep_shortest(&mut res.tick_samples_us, &again.tick_samples_us)
                .map_err(|e| format!("{}: {e}", l.name))?;
        }
        let period_ms = l.trace.dt * 1e3;
        let budget = (args.mode == Mode::Mpc).then_some(l.config.mpc.budget_ms);
        periods.push(period_ms);
        budgets.extend(budget);
        all.extend_from_slice(&res.tick_samples_us);
        all_fb += res.summary.fallbacks;
        let r = report(
            &l.name,
            &mut res.tick_samples_us,
            period_ms,
            budget,
            res.summary.fallbacks,
        );
        if !args.json {
            print_row(&r, reports.is_empty());
        }
        reports.push(r);
    }
    // Overall: the shortest period and budget of the library (they normally agree).
    let period = periods.iter().copied().fold(f64::INFINITY, f64::min);
    let budget = budgets.iter().copied().reduce(f64::min);
    let total = report("all", &mut all, period, budget, all_fb);
    if args.json {
        reports.push(total);
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        print_row(&total, false);
        println!(
            "mode {} · {} scenarios · times are the controller's step only{}",
            args.mode,
            files.len(),
            if args.repeat > 1 {
                format!(
                    " · each tick's shortest of {} runs (budget counted, not enforced)",
                    args.repeat
                )
            } else {
                String::new()
            }
        );
    }
    Ok(())
}

fn print_row(r: &TickReport, header: bool) {
    if header {
        println!(
            "{:<44} {:>7} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9}",
            "scenario", "ticks", "p50 µs", "p99 µs", "max µs", ">period", ">budget", "fallback"
        );
    }
    let budget = match r.budget_ms {
        Some(_) => r.over_budget.to_string(),
        None => "-".into(),
    };
    println!(
        "{:<44} {:>7} {:>9.1} {:>9.1} {:>9.1} {:>10} {:>10} {:>9}",
        r.scenario,
        r.ticks,
        r.tick_us.p50,
        r.tick_us.p99,
        r.tick_us.max,
        r.over_period,
        budget,
        r.fallbacks
    );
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

/// Solve one exported QP `repeat` times; the stored settings unless `linear_solver` is given.
pub fn time_qp(
    path: &Path,
    linear_solver: Option<&str>,
    repeat: usize,
) -> Result<QpTiming, AppError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut qp: QpFile = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not a Clarabel problem file: {e}", path.display()))?;
    // The file stores an infinite time limit as f64::MAX (as Clarabel's own loader undoes).
    if qp.settings.time_limit == f64::MAX {
        qp.settings.time_limit = f64::INFINITY;
    }
    if let Some(ls) = linear_solver {
        qp.settings.direct_solve_method = ls.to_string();
    }
    let (mut setups, mut solves) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        let mut solver =
            DefaultSolver::new(&qp.P, &qp.q, &qp.A, &qp.b, &qp.cones, qp.settings.clone())
                .map_err(|e| format!("{}: Clarabel setup: {e}", path.display()))?;
        let t1 = Instant::now();
        solver.solve();
        let t2 = Instant::now();
        setups.push((t1 - t0).as_secs_f64());
        solves.push((t2 - t1).as_secs_f64());
        last = Some(solver.solution);
    }
    let sol = last.expect("at least one repeat");
    let x = sol.x;
    // P holds the upper triangle: xᵀPx = Σ_ij over stored entries, off-diagonals twice.
    let mut quad = 0.0;
    for col in 0..qp.P.n {
        for idx in qp.P.colptr[col]..qp.P.colptr[col + 1] {
            let row = qp.P.rowval[idx];
            let v = qp.P.nzval[idx];
            quad += if row == col { 1.0 } else { 2.0 } * v * x[row] * x[col];
        }
    }
    let lin: f64 = qp.q.iter().zip(&x).map(|(a, b)| a * b).sum();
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
        objective: 0.5 * quad + lin,
        x,
    })
}

fn qp_main(dir: &Path, args: &BenchArgs) -> Result<(), AppError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("no QP files (*.json) in {}", dir.display()).into());
    }
    let ls = args.linear_solver.as_deref();
    let timings = files
        .iter()
        .map(|f| time_qp(f, ls, args.repeat))
        .collect::<Result<Vec<_>, _>>()?;
    if args.json {
        println!("{}", serde_json::to_string(&timings)?);
        return Ok(());
    }
    let mut solve: Vec<f64> = timings.iter().map(|t| t.solve_s * 1e6).collect();
    let solved = timings.iter().filter(|t| t.status == "Solved").count();
    let iters: Vec<u32> = timings.iter().map(|t| t.iterations).collect();
    let t = TickTimes::from_samples(&mut solve);
    println!(
        "{} QPs ({} x {}) · solve p50 {:.0} µs p99 {:.0} µs max {:.0} µs · iterations {}..{} · solved {}/{}",
        timings.len(),
        timings[0].n,
        timings[0].m,
        t.p50,
        t.p99,
        t.max,
        iters.iter().min().unwrap_or(&0),
        iters.iter().max().unwrap_or(&0),
        solved,
        timings.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{count_over, keep_shortest, time_qp};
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
        assert!(e.contains("3 and 1 ticks"), "{e}");
    }

    #[test]
    fn count_over_is_strict() {
        let v = [1.0, 2.0, 2.0, 3.0, 10.0];
        assert_eq!(count_over(&v, 2.0), 2);
        assert_eq!(count_over(&v, 0.5), 5);
        assert_eq!(count_over(&v, 10.0), 0);
    }
}
