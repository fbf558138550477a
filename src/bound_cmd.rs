//! `washout bound`: the best perceived specific-force RMSE that any washout could reach on each
//! scenario within the platform's limits ([`washout_cueing::bound`]), next to what the cueing
//! modes reach, so that a target such as "30 % below the classical washout" can be checked
//! against what is physically possible.
use std::fmt::Write as _;
use std::path::PathBuf;

use washout_cueing::bound::{solve_bound, BoundAxis, BoundInput, BoundLimits};
use washout_cueing::{CueingConfig, Mode};
use washout_kinematics::Platform;
use washout_lti::DiscreteSiso;
use washout_scenario::VehicleTrace;

use crate::compare::{change_percent, run_all, scenario_files};
use crate::run::{load, AppError};

/// Arguments of `washout bound`.
#[derive(Debug, Clone, clap::Args)]
pub struct BoundArgs {
    /// Scenario files (TOML); default: every `*.toml` of the library folder.
    pub scenarios: Vec<PathBuf>,
    /// The library folder used when no scenario is given (as for `washout compare`).
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Controller configuration (TOML): its perception model and the MPC's false-rotation and
    /// tilt-acceleration limits define the bound; default: each scenario's, else the embedded
    /// default.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Platform file (TOML); default: each scenario's, else the embedded IFV base.
    #[arg(long)]
    pub platform: Option<PathBuf>,
    /// Cueing modes to run and show next to the bound, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "classical,mpc")]
    pub modes: Vec<Mode>,
    /// Only the bound (and the still platform), no cueing runs.
    #[arg(long)]
    pub bound_only: bool,
    /// Let the optimal platform move before the vehicle does (the bound of an oracle that knows
    /// the future, such as the MPC with `--preview`); default: rest until the vehicle first
    /// moves (the bound of every causal washout).
    #[arg(long)]
    pub anticipate: bool,
    /// Also write the rows as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write each scenario's optimal trajectory as `<DIR>/<scenario>-bound.csv` (README,
    /// "washout bound").
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The bound of one vehicle motion, per axis x, y, z.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TraceBound {
    /// Perceived specific-force RMSE with the platform held still, m/s².
    pub still: [f64; 3],
    /// Lower bound on the perceived specific-force RMSE, m/s².
    pub bound: [f64; 3],
    /// Time from which the platform may move (the vehicle's first departure from rest, or 0
    /// with `anticipate`), s.
    pub rest_until_s: f64,
    /// Largest stroke fraction (true inverse kinematics) of the three axes' optimal trajectories
    /// combined into one pose per tick: at most 1 means the leg strokes, left out of the
    /// problem, would not have changed the bound.
    pub stroke_fraction: f64,
}

/// First tick at which the vehicle's motion departs from rest (any axis).
pub fn first_motion(trace: &VehicleTrace) -> usize {
    let moving = |k: usize| {
        trace.accel[k].iter().any(|a| a.abs() > 1e-12)
            || trace.omega[k].iter().any(|w| w.abs() > 1e-12)
    };
    (0..trace.t.len())
        .find(|&k| moving(k))
        .unwrap_or(trace.t.len())
}

/// The per-axis bound problems of `trace` on `platform` with `config`'s perception model and MPC
/// limits, solved. `anticipate`: the platform may move from the first tick (an oracle's bound)
/// instead of resting until the vehicle first moves (a causal washout's bound).
pub fn bound_trace(
    trace: &VehicleTrace,
    platform: &Platform,
    config: &CueingConfig,
    anticipate: bool,
) -> Result<TraceBound, AppError> {
    bound_trace_with_trajectory(trace, platform, config, anticipate).map(|(b, _)| b)
}

/// The optimal trajectories of a bound: per tick the pose `[x, y, z, roll, pitch, yaw]` (yaw 0)
/// and the perceived specific-force error x, y, z.
#[derive(Debug, Clone, Default)]
pub struct BoundTrajectory {
    /// Poses, m and rad.
    pub poses: Vec<[f64; 6]>,
    /// Perceived specific-force error (simulator minus vehicle), m/s².
    pub error: Vec<[f64; 3]>,
}

/// As [`bound_trace`], with the optimal trajectories.
pub fn bound_trace_with_trajectory(
    trace: &VehicleTrace,
    platform: &Platform,
    config: &CueingConfig,
    anticipate: bool,
) -> Result<(TraceBound, BoundTrajectory), AppError> {
    let n = trace.t.len();
    if n == 0 {
        return Err("the vehicle motion has no samples".into());
    }
    if platform.head.x != 0.0 || platform.head.y != 0.0 {
        tracing::warn!(
            "the bound assumes the head on the centre line; head = {:?} m: yaw-induced forces \
             at the head are left out",
            platform.head
        );
    }
    if n > 100_000 {
        tracing::warn!(
            ticks = n,
            "a long motion for the bound: one QP of about {} variables per axis (minutes, GBs)",
            8 * n
        );
    }
    let params = config.perception.params()?;
    let rest_until = if anticipate { 0 } else { first_motion(trace) };
    let lo = platform.pose_limits.min.to_array();
    let hi = platform.pose_limits.max.to_array();
    let mpc = &config.mpc;
    let mut out = TraceBound {
        still: [0.0; 3],
        bound: [0.0; 3],
        rest_until_s: rest_until as f64 * trace.dt,
        stroke_fraction: 0.0,
    };
    // Optimal poses per tick: x, y, z, roll, pitch (yaw stays neutral).
    let mut poses = vec![[0.0f64; 6]; n];
    let mut error = vec![[0.0f64; 3]; n];
    for (i, axis) in [BoundAxis::X, BoundAxis::Y, BoundAxis::Z]
        .into_iter()
        .enumerate()
    {
        let reference: Vec<f64> = trace.accel.iter().map(|a| a[i]).collect();
        // Tilt about y for x (pitch), about x for y (roll).
        let tilt_idx = if i == 0 { 1 } else { 0 };
        let rate: Vec<f64> = trace.omega.iter().map(|w| w[tilt_idx]).collect();
        let tf = params.otolith_tf(i);
        let mut still = DiscreteSiso::new(&tf, trace.dt)?;
        let mut sq = 0.0;
        for (k, f) in reference.iter().enumerate() {
            let e = still.step(-f);
            error[k][i] = e;
            sq += e * e;
        }
        out.still[i] = (sq / n as f64).sqrt();
        if reference.iter().all(|f| f.abs() < 1e-12) {
            continue; // nothing to cue: the bound is 0 (the still platform reaches it)
        }
        let limits = BoundLimits {
            position: [lo[i], hi[i]],
            tilt: [lo[3 + tilt_idx], hi[3 + tilt_idx]],
            rate_limit: mpc.false_rate_limit_deg_s[tilt_idx].to_radians(),
            accel_limit: Some(mpc.tilt_accel_limit_deg_s2.to_radians()),
        };
        let input = BoundInput {
            dt: trace.dt,
            reference: &reference,
            vehicle_rate: &rate,
            rest_until,
            head_height: platform.head.z,
        };
        let sol = solve_bound(axis, &input, &limits, &tf)?;
        out.bound[i] = sol.rmse;
        for (k, pose) in poses.iter_mut().enumerate() {
            error[k][i] = sol.perceived_error[k];
            pose[i] = sol.position[k];
            if axis != BoundAxis::Z {
                pose[3 + tilt_idx] = sol.tilt[k];
            }
        }
    }
    out.stroke_fraction = poses
        .iter()
        .map(|p| {
            let d = platform.displacements(&washout_kinematics::Pose::from_array(*p));
            d.iter()
                .map(|v| platform.stroke_fraction(*v))
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    Ok((out, BoundTrajectory { poses, error }))
}

/// One scenario's row.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BoundRow {
    /// The scenario file's stem.
    pub file: String,
    /// The bound.
    #[serde(flatten)]
    pub bound: TraceBound,
    /// Perceived specific-force RMSE x, y, z of each cueing mode run, m/s².
    pub modes: Vec<(String, [f64; 3])>,
}

/// The table of `washout bound` (plain text).
pub fn format_table(rows: &[BoundRow]) -> String {
    let modes: Vec<String> = rows
        .first()
        .map(|r| r.modes.iter().map(|(m, _)| m.clone()).collect())
        .unwrap_or_default();
    let mut header: Vec<String> = [
        "scenario", "still_fx", "still_fy", "bound_fx", "bound_fy", "bound_fz", "stroke%",
    ]
    .map(String::from)
    .to_vec();
    for m in &modes {
        header.push(format!("{m}_fx"));
        header.push(format!("{m}_fy"));
    }
    let has_cls = modes.iter().any(|m| *m == Mode::Classical.to_string());
    if has_cls {
        header.push("bound_dfx%".into());
        header.push("bound_dfy%".into());
    }
    let cells = |name: &str, still: [f64; 3], bound: [f64; 3], stroke: f64, runs: &[[f64; 3]]| {
        let mut c = vec![
            name.to_string(),
            format!("{:.3}", still[0]),
            format!("{:.3}", still[1]),
            format!("{:.3}", bound[0]),
            format!("{:.3}", bound[1]),
            format!("{:.3}", bound[2]),
            format!("{:.1}", 100.0 * stroke),
        ];
        for r in runs {
            c.push(format!("{:.3}", r[0]));
            c.push(format!("{:.3}", r[1]));
        }
        if has_cls {
            let cls = modes
                .iter()
                .position(|m| *m == Mode::Classical.to_string())
                .map(|i| runs[i]);
            for a in 0..2 {
                c.push(
                    cls.and_then(|r| change_percent(bound[a], r[a]))
                        .map(|v| format!("{v:+.1}"))
                        .unwrap_or_else(|| "-".into()),
                );
            }
        }
        c
    };
    let mut lines: Vec<Vec<String>> = Vec::new();
    for r in rows {
        let runs: Vec<[f64; 3]> = r.modes.iter().map(|(_, f)| *f).collect();
        lines.push(cells(
            &r.file,
            r.bound.still,
            r.bound.bound,
            r.bound.stroke_fraction,
            &runs,
        ));
    }
    let nr = rows.len().max(1) as f64;
    let mean3 = |f: &dyn Fn(&BoundRow) -> [f64; 3]| {
        [0, 1, 2].map(|a| rows.iter().map(|r| f(r)[a]).sum::<f64>() / nr)
    };
    let still = mean3(&|r| r.bound.still);
    let bound = mean3(&|r| r.bound.bound);
    let runs: Vec<[f64; 3]> = (0..modes.len()).map(|i| mean3(&|r| r.modes[i].1)).collect();
    let stroke = rows
        .iter()
        .map(|r| r.bound.stroke_fraction)
        .fold(0.0, f64::max);
    lines.push(cells("mean", still, bound, stroke, &runs));
    let mut width: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for l in &lines {
        for (i, c) in l.iter().enumerate() {
            width[i] = width[i].max(c.len());
        }
    }
    let mut out = String::new();
    let row = |out: &mut String, cells: &[String]| {
        for (i, c) in cells.iter().enumerate() {
            if i == 0 {
                let _ = write!(out, "{c:<w$}", w = width[i]);
            } else {
                let _ = write!(out, "  {c:>w$}", w = width[i]);
            }
        }
        out.push('\n');
    };
    row(&mut out, &header);
    let total = width.iter().sum::<usize>() + 2 * (width.len() - 1);
    let rule = "-".repeat(total);
    out.push_str(&rule);
    out.push('\n');
    for (i, l) in lines.iter().enumerate() {
        if i + 1 == lines.len() {
            out.push_str(&rule);
            out.push('\n');
        }
        row(&mut out, l);
    }
    out.push_str(
        "still: perceived f RMSE with the platform held still; bound: lower bound on the perceived f \
         RMSE of any washout within the limits\n(clairvoyant optimum of a relaxed problem, README \
         \"washout bound\"); stroke%: largest stroke fraction of the optimal trajectories combined \
         (true IK; mean row: the largest);\n<mode>_f: the mode's RMSE; bound_df%: bound vs \
         classical, percent. RMSE in m/s².\n",
    );
    out
}

/// Column names of the trajectory CSV of `washout bound --out`.
pub const TRAJECTORY_COLUMNS: [&str; 13] = [
    "t", "ref_fx", "ref_fy", "ref_fz", "x", "y", "z", "roll", "pitch", "yaw", "err_fx", "err_fy",
    "err_fz",
];

/// Write the optimal trajectory: one line per tick, [`TRAJECTORY_COLUMNS`] (SI units: s, m/s²,
/// m, rad; `ref_f` the vehicle's specific force with `ref_fz` excluding gravity at rest, `err_f`
/// the perceived error of the optimal trajectory, simulator minus vehicle).
pub fn write_trajectory(
    path: &std::path::Path,
    trace: &VehicleTrace,
    traj: &BoundTrajectory,
) -> Result<(), AppError> {
    let mut s = TRAJECTORY_COLUMNS.join(",");
    s.push('\n');
    for k in 0..trace.t.len() {
        let a = trace.accel[k];
        let p = traj.poses[k];
        let e = traj.error[k];
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            trace.t[k], a[0], a[1], a[2], p[0], p[1], p[2], p[3], p[4], p[5], e[0], e[1], e[2]
        );
    }
    std::fs::write(path, s).map_err(|e| format!("cannot write {}: {e}", path.display()).into())
}

/// `washout bound`.
pub fn main(args: BoundArgs) -> Result<(), AppError> {
    let files = scenario_files(&args.scenarios, args.library.as_deref())?;
    let modes: Vec<Mode> = if args.bound_only {
        Vec::new()
    } else {
        args.modes.clone()
    };
    let runs = if modes.is_empty() {
        Vec::new()
    } else {
        run_all(
            &files,
            &modes,
            args.platform.as_deref(),
            args.config.as_deref(),
            1,
            true,
            false,
        )?
    };
    let mut rows = Vec::with_capacity(files.len());
    for (s, file) in files.iter().enumerate() {
        let l = load(
            Some(file),
            None,
            100.0,
            args.platform.as_deref(),
            args.config.as_deref(),
        )
        .map_err(|e| crate::run::in_file(file, &e))?;
        let (bound, traj) =
            bound_trace_with_trajectory(&l.trace, &l.platform, &l.config, args.anticipate)
                .map_err(|e| crate::run::in_file(file, &e))?;
        let file_stem = crate::compare::stem(file);
        if let Some(dir) = &args.out {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            let path = dir.join(format!("{file_stem}-bound.csv"));
            write_trajectory(&path, &l.trace, &traj)?;
        }
        let mode_rows = (0..modes.len())
            .map(|m| {
                let r = &runs[s * modes.len() + m];
                (r.summary.mode.clone(), r.summary.rmse_perceived_f)
            })
            .collect();
        rows.push(BoundRow {
            file: file_stem,
            bound,
            modes: mode_rows,
        });
    }
    print!("{}", format_table(&rows));
    if let Some(p) = &args.json {
        let json = serde_json::to_string_pretty(&rows)?;
        std::fs::write(p, json + "\n").map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
