//! The figures of a drive: counted every tick without allocating (the histograms are allocated
//! once, at start-up), over the whole drive and over the status window.
use std::time::{Duration, Instant};

use washout_cueing::CueStatus;
use washout_kinematics::Platform;
use washout_rig::Setpoint;

use crate::input::InputCounters;
use crate::pipeline::TickOutput;
use crate::timing::Histogram;

/// Figures of a drive, reported at the end ([`crate::report::DriveReport`]).
#[derive(Debug, Clone)]
pub struct DriveStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks while driving (cueing active).
    pub drive_ticks: u64,
    /// Ticks whose lateness exceeded [`LATE_FRACTION`](crate::timing::LATE_FRACTION) of the period.
    pub late: u64,
    /// Deadlines skipped (ticks more than a period late).
    pub skipped: u64,
    /// Lateness of every tick.
    pub lateness: Histogram,
    /// Cueing step time of every driving tick.
    pub solve: Histogram,
    /// Work time of every tick (wake-up to the end of the tick's processing).
    pub work: Histogram,
    /// Cueing fallbacks.
    pub fallbacks: u64,
    /// Cueing steps that failed.
    pub cue_errors: u64,
    /// Largest stroke fraction of any setpoint.
    pub max_stroke: f64,
    /// Setpoints with a displacement outside the stroke.
    pub stroke_violations: u64,
    /// Vehicle input counters.
    pub input: InputCounters,
    /// Tick rate over the last status window, Hz.
    pub last_rate_hz: f64,
    /// Lateness p99 over the last status window, µs.
    pub last_late_p99_us: u64,
    /// Cueing solve time p99 over the last status window, µs.
    pub last_solve_p99_us: u64,
    window_lateness: Histogram,
    window_solve: Histogram,
    window_ticks: u64,
    window_start: Instant,
    window_stroke: f64,
    window_clamped: u64,
    window_fallbacks: u64,
}

impl DriveStats {
    /// Empty figures, the status window starting at `now`.
    pub fn new(now: Instant) -> DriveStats {
        let range = Duration::from_millis(100);
        DriveStats {
            ticks: 0,
            drive_ticks: 0,
            late: 0,
            skipped: 0,
            lateness: Histogram::new(range),
            solve: Histogram::new(range),
            work: Histogram::new(range),
            fallbacks: 0,
            cue_errors: 0,
            max_stroke: 0.0,
            stroke_violations: 0,
            input: InputCounters::default(),
            last_rate_hz: 0.0,
            last_late_p99_us: 0,
            last_solve_p99_us: 0,
            window_lateness: Histogram::new(range),
            window_solve: Histogram::new(range),
            window_ticks: 0,
            window_start: now,
            window_stroke: 0.0,
            window_clamped: 0,
            window_fallbacks: 0,
        }
    }
}

impl DriveStats {
    /// Count a tick and its lateness.
    pub(crate) fn record_tick(&mut self, lateness: Duration, late_limit: Duration, skipped: u64) {
        self.ticks += 1;
        self.lateness.record(lateness);
        self.window_lateness.record(lateness);
        self.window_ticks += 1;
        if lateness > late_limit {
            self.late += 1;
        }
        self.skipped = skipped;
    }

    /// Count a driving tick's cueing step: solve time, fallback, error, supervisor clamps.
    pub(crate) fn record_cue(&mut self, out: &TickOutput) {
        self.drive_ticks += 1;
        self.solve.record(out.solve);
        self.window_solve.record(out.solve);
        if let CueStatus::Fallback(reason) = out.status {
            self.fallbacks += 1;
            self.window_fallbacks += 1;
            tracing::debug!(?reason, "cueing fallback");
        }
        if let Some(e) = &out.error {
            self.cue_errors += 1;
            tracing::warn!(error = %e, "cueing step failed: washing to neutral this tick, restarting the algorithm");
        }
        let f = out.flags;
        if f.stroke || f.speed || f.accel || f.braking || f.rejected || f.stale {
            self.window_clamped += 1;
        }
    }

    /// The stroke used by a setpoint (window and whole drive).
    pub(crate) fn record_stroke(&mut self, platform: &Platform, setpoint: &Setpoint) {
        for i in 0..washout_kinematics::LEGS {
            let f = platform.stroke_fraction(setpoint.displacement[i]);
            self.window_stroke = self.window_stroke.max(f);
            self.max_stroke = self.max_stroke.max(f);
        }
        let d = &setpoint.displacement;
        if d.iter()
            .any(|&x| !(platform.stroke_min..=platform.stroke_max).contains(&x))
        {
            self.stroke_violations += 1;
        }
    }
}

/// The figures of one status window ([`DriveStats::close_window`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusWindow {
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Lateness p99, µs.
    pub late_p99_us: u64,
    /// Cueing solve time p99 and maximum, µs.
    pub solve_p99_us: u64,
    /// Cueing solve time maximum, µs.
    pub solve_max_us: u64,
    /// Cueing fallbacks.
    pub fallbacks: u64,
    /// Largest stroke fraction of a setpoint.
    pub stroke: f64,
    /// Ticks the supervisor clamped or rejected.
    pub clamped: u64,
}

impl DriveStats {
    /// End the status window at `now`: its figures (also kept as the `last_*` fields), and a
    /// new window from `now`.
    pub fn close_window(&mut self, now: Instant) -> StatusWindow {
        let elapsed = now
            .saturating_duration_since(self.window_start)
            .as_secs_f64();
        let w = StatusWindow {
            rate_hz: self.window_ticks as f64 / elapsed.max(1e-9),
            late_p99_us: self.window_lateness.quantile(0.99).as_micros() as u64,
            solve_p99_us: self.window_solve.quantile(0.99).as_micros() as u64,
            solve_max_us: self.window_solve.max().as_micros() as u64,
            fallbacks: self.window_fallbacks,
            stroke: self.window_stroke,
            clamped: self.window_clamped,
        };
        self.last_rate_hz = w.rate_hz;
        self.last_late_p99_us = w.late_p99_us;
        self.last_solve_p99_us = w.solve_p99_us;
        self.window_lateness.clear();
        self.window_solve.clear();
        self.window_ticks = 0;
        self.window_start = now;
        self.window_stroke = 0.0;
        self.window_clamped = 0;
        self.window_fallbacks = 0;
        w
    }
}
