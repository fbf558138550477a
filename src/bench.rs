//! `washout bench`: check a rig computer in a minute (the timing itself: `washout_sim::bench`).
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

use washout_cueing::Mode;
use washout_sim::bench::{bench_scenario, overall, qp_files, time_qp, BenchOptions, TickReport};
use washout_sim::metrics::TickTimes;
use washout_sim::{load, MotionSource};

use crate::args::FileArgs;
use crate::run::AppError;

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

/// Run `washout bench`.
pub fn main(args: BenchArgs) -> Result<(), AppError> {
    if let Some(dir) = &args.qp_dir {
        return qp_main(dir, &args);
    }
    let files = washout_scenario::library(&args.scenarios)?;
    if files.is_empty() {
        return Err(format!("no scenario files (*.toml) in {}", args.scenarios.display()).into());
    }
    let opts = BenchOptions {
        mode: args.mode,
        repeat: args.repeat,
        preview_s: args.preview_s,
    };
    let mut runs = Vec::new();
    for f in &files {
        let l = load(
            &MotionSource::scenario(f),
            args.files.platform(),
            args.files.config(),
        )?;
        let run = bench_scenario(&l, &opts)?;
        if !args.json {
            print_row(&run.report, runs.is_empty());
        }
        runs.push(run);
    }
    let total = overall(&runs);
    if args.json {
        let mut reports: Vec<TickReport> = runs.into_iter().map(|r| r.report).collect();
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

fn qp_main(dir: &Path, args: &BenchArgs) -> Result<(), AppError> {
    let files: Vec<PathBuf> = qp_files(dir)?;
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
