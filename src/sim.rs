//! The offline closed loop of `washout run`: vehicle motion in, cueing algorithm, true inverse
//! kinematics, the motion felt in the cab (full nonlinear kinematics), the perceived motion of
//! vehicle and simulator through the same vestibular model, and the metrics.
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use washout_cueing::{
    build, CueInput, CueStatus, CueingConfig, Mode, PlatformMotion, VehicleMotion,
};
use washout_kinematics::Platform;
use washout_perception::{cab::felt_in_cab, VestibularModel};
use washout_scenario::VehicleTrace;

use crate::metrics::{false_rotation_rate, PairStats, Summary, TickTimes};

/// Column names of `timeseries.csv`, in order.
pub const COLUMNS: [&str; 45] = [
    "t",
    "in_ax",
    "in_ay",
    "in_az",
    "in_wx",
    "in_wy",
    "in_wz",
    "x",
    "y",
    "z",
    "roll",
    "pitch",
    "yaw",
    "v1",
    "v2",
    "v3",
    "v4",
    "v5",
    "v6",
    "sim_fx",
    "sim_fy",
    "sim_fz",
    "sim_wx",
    "sim_wy",
    "sim_wz",
    "ref_fx",
    "ref_fy",
    "ref_fz",
    "pref_fx",
    "pref_fy",
    "pref_fz",
    "psim_fx",
    "psim_fy",
    "psim_fz",
    "pref_wx",
    "pref_wy",
    "pref_wz",
    "psim_wx",
    "psim_wy",
    "psim_wz",
    "tick_us",
    "fallback",
    "max_stroke_fraction",
    "false_rate_deg_s",
    "piston_speed_max",
];

/// One row of `timeseries.csv` (see [`COLUMNS`]).
pub type Row = [f64; 45];

/// Options of an offline run.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Give the controller a preview of the future vehicle motion (oracle; MPC with
    /// `mpc.preview = true` uses it).
    pub preview: bool,
    /// Write the QP of every `export_every`-th tick into this folder.
    pub export_qp: Option<PathBuf>,
    /// Tick interval of the QP export (default 100).
    pub export_every: usize,
    /// Keep the rows (for the time-series file and plots).
    pub keep_rows: bool,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// Figures of merit.
    pub summary: Summary,
    /// The time series (empty unless `keep_rows`).
    pub rows: Vec<Row>,
    /// QP files written.
    pub exported: Vec<PathBuf>,
    /// Controller compute time of every tick, µs, sorted ascending (for deadline counts).
    pub tick_samples_us: Vec<f64>,
}

/// Errors of an offline run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Building or stepping the cueing algorithm failed.
    #[error(transparent)]
    Cueing(#[from] washout_cueing::CueingError),
    /// The vestibular model could not be built.
    #[error(transparent)]
    Perception(#[from] washout_perception::PerceptionError),
    /// Writing an exported QP failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The trace is empty.
    #[error("the vehicle motion has no samples")]
    Empty,
}

/// Run `trace` through the `mode` washout on `platform`.
pub fn simulate(
    name: &str,
    trace: &VehicleTrace,
    platform: &Platform,
    config: &CueingConfig,
    mode: Mode,
    opts: &SimOptions,
) -> Result<SimResult, SimError> {
    let n = trace.t.len();
    if n == 0 {
        return Err(SimError::Empty);
    }
    let dt = trace.dt;
    let motions: Vec<VehicleMotion> = (0..n)
        .map(|k| {
            VehicleMotion::from_acceleration(
                Vector3::from(trace.accel[k]),
                Vector3::from(trace.omega[k]),
            )
        })
        .collect();
    let mut alg = build(mode, config, platform, dt)?;
    alg.reset(&PlatformMotion::neutral(), &motions[0])?;
    let mut vm_ref = VestibularModel::new(&config.perception, dt)?;
    let mut vm_sim = VestibularModel::new(&config.perception, dt)?;
    let rest = VehicleMotion::at_rest();
    vm_ref.reset_steady(rest.specific_force, rest.angular_velocity)?;
    vm_sim.reset_steady(rest.specific_force, rest.angular_velocity)?;

    let mut rows = if opts.keep_rows {
        Vec::with_capacity(n)
    } else {
        Vec::new()
    };
    let mut ticks = Vec::with_capacity(n);
    let mut exported = Vec::new();
    let mut pf: [PairStats; 3] = Default::default();
    let mut pw: [PairStats; 3] = Default::default();
    let (mut max_frac, mut max_false, mut max_speed) = (0.0f64, 0.0f64, 0.0f64);
    let (mut stroke_viol, mut pose_viol, mut non_finite, mut fallbacks) = (0, 0, 0, 0);
    let horizon = (5.0 / dt).ceil() as usize;
    let every = opts.export_every.max(1);
    for k in 0..n {
        let now = motions[k];
        let preview: &[VehicleMotion] = if opts.preview {
            &motions[(k + 1).min(n)..(k + 1 + horizon).min(n)]
        } else {
            &[]
        };
        let t0 = Instant::now();
        let out = alg.step(&CueInput { now, dt, preview })?;
        let tick_us = t0.elapsed().as_secs_f64() * 1e6;
        ticks.push(tick_us);
        let fb = matches!(out.status, CueStatus::Fallback(_));
        if fb {
            fallbacks += 1;
        }
        if let Some(dir) = &opts.export_qp {
            if k % every == 0 {
                let path = dir.join(format!("qp_{k:06}.json"));
                let wrote = alg.export_problem(&path).map_err(|source| SimError::Io {
                    path: path.clone(),
                    source,
                })?;
                if wrote {
                    exported.push(path);
                }
            }
        }
        let c = out.command;
        if !c.is_finite() {
            non_finite += 1;
            continue;
        }
        let report = platform.check_workspace(&c.pose);
        if report.leg_violations().next().is_some() {
            stroke_viol += 1;
        }
        if report
            .violations()
            .any(|v| matches!(v.kind, washout_kinematics::ViolationKind::Axis(_)))
        {
            pose_viol += 1;
        }
        let d = report.displacements;
        let frac = d
            .iter()
            .map(|v| platform.stroke_fraction(*v))
            .fold(0.0, f64::max);
        max_frac = max_frac.max(frac);
        let speed = (platform.jacobian_pose(&c.pose) * c.velocity).amax();
        max_speed = max_speed.max(speed);
        let felt = felt_in_cab(&platform.head, &c.pose, &c.velocity, &c.acceleration);
        let ps = vm_sim.step(felt.f, felt.w);
        let pr = vm_ref.step(now.specific_force, now.angular_velocity);
        for a in 0..3 {
            pf[a].push(pr.f[a], ps.f[a]);
            pw[a].push(pr.w[a], ps.w[a]);
        }
        let fr = false_rotation_rate(&felt.w.into(), &now.angular_velocity.into()).to_degrees();
        max_false = max_false.max(fr);
        if opts.keep_rows {
            let p = c.pose;
            let a = trace.accel[k];
            let w = trace.omega[k];
            let f = now.specific_force;
            rows.push([
                trace.t[k],
                a[0],
                a[1],
                a[2],
                w[0],
                w[1],
                w[2],
                p.x,
                p.y,
                p.z,
                p.roll,
                p.pitch,
                p.yaw,
                d[0],
                d[1],
                d[2],
                d[3],
                d[4],
                d[5],
                felt.f.x,
                felt.f.y,
                felt.f.z,
                felt.w.x,
                felt.w.y,
                felt.w.z,
                f.x,
                f.y,
                f.z,
                pr.f.x,
                pr.f.y,
                pr.f.z,
                ps.f.x,
                ps.f.y,
                ps.f.z,
                pr.w.x,
                pr.w.y,
                pr.w.z,
                ps.w.x,
                ps.w.y,
                ps.w.z,
                tick_us,
                fb as u8 as f64,
                frac,
                fr,
                speed,
            ]);
        }
    }
    let summary = Summary {
        scenario: name.to_string(),
        mode: mode.to_string(),
        duration_s: n as f64 * dt,
        rate_hz: 1.0 / dt,
        rmse_perceived_f: [pf[0].rmse(), pf[1].rmse(), pf[2].rmse()],
        corr_perceived_f: [
            pf[0].correlation(),
            pf[1].correlation(),
            pf[2].correlation(),
        ],
        rmse_perceived_w: [pw[0].rmse(), pw[1].rmse(), pw[2].rmse()],
        max_stroke_fraction: max_frac,
        stroke_violations: stroke_viol,
        pose_limit_violations: pose_viol,
        max_false_rotation_rate_deg_s: max_false,
        max_piston_speed: max_speed,
        non_finite_outputs: non_finite,
        fallbacks,
        tick_us: TickTimes::from_samples(&mut ticks),
    };
    Ok(SimResult {
        summary,
        rows,
        exported,
        tick_samples_us: ticks,
    })
}

/// Write `timeseries.csv` (header [`COLUMNS`], one row per tick, SI units).
pub fn write_timeseries(path: &Path, rows: &[Row]) -> std::io::Result<()> {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{}", COLUMNS.join(","))?;
    for r in rows {
        for (i, v) in r.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            write!(w, "{v:.6e}")?;
        }
        w.write_all(b"\n")?;
    }
    w.flush()
}
