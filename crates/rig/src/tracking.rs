//! [`TrackingMonitor`]: does the base follow the setpoints sent to it?
//!
//! A base that moves where the drive did not send it (a foreign host commanding it, a runaway
//! cylinder, a wrong platform file) must be noticed. The monitor keeps the setpoints of the last
//! `lag` seconds (the base's expected response lag: servo valve, position loop, transport delay,
//! the link) and, per leg, the band `[min, max]` of those setpoints. A base that follows its
//! setpoints with a lag shorter than `lag` stays inside the band (a first-order or rate-limited
//! follower of any signal stays between the signal's extremes over its settling window). The
//! error of a leg is how far its measured displacement lies outside the band; when the largest
//! leg error exceeds `max_error` on more than `max_ticks` consecutive fresh feedback samples,
//! [`update`](TrackingMonitor::update) returns a [`TrackingFault`] naming the leg, the value,
//! the band and the limit. Ticks without fresh feedback neither count nor reset the run.
//!
//! Defaults ([`TrackingConfig::default`]): `lag` 150 ms (the default `[hydraulics]` position
//! loop of 40 1/s settles to 0.25 % in 150 ms), `max_error` 15 mm, `max_ticks` 3. A base driven
//! elsewhere at its flow limit (0.5 m/s on the IFV base) leaves the band by 15 mm within about
//! 30 ms, so with three ticks at 100 Hz it is detected about 60 ms after it starts moving.
//!
//! The monitor is meant for the engaged phases only (the engage and park ramps are the base's
//! own): call [`reset`](TrackingMonitor::reset) when driving starts.
//! [`update`](TrackingMonitor::update) does not allocate.

use std::time::Duration;

use nalgebra::Vector6;
use washout_kinematics::LEGS;

use crate::RigError;

/// Longest lag window, ticks.
pub const MAX_LAG_TICKS: usize = 1000;

/// Largest plausible [`TrackingConfig::max_error`], as a fraction of the smaller side of the
/// stroke: a larger tolerance lets a base wander a large part of its stroke unnoticed.
pub const PLAUSIBLE_ERROR_FRACTION: f64 = 0.25;
/// Longest plausible [`TrackingConfig::lag`]: motion bases respond within about 0.1-0.3 s; a
/// longer window widens the band to whatever was commanded that long ago.
pub const PLAUSIBLE_LAG: Duration = Duration::from_secs(1);
/// Longest plausible run of samples beyond the error ([`TrackingConfig::max_ticks`] periods):
/// a base moving away at its flow limit for longer has used much of its stroke.
pub const PLAUSIBLE_RUN: Duration = Duration::from_secs(1);

/// A tracking setting outside its plausible range ([`TrackingConfig::implausible`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ImplausibleSetting {
    /// Which setting: `max_error`, `lag` or `max_ticks`.
    pub setting: &'static str,
    /// Its value (m, ms or ticks, without the unit).
    pub value: String,
    /// The plausible range, with its unit.
    pub range: String,
    /// Why values beyond it are implausible.
    pub why: String,
}

/// Settings of a [`TrackingMonitor`] (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingConfig {
    /// Largest tolerated distance of a leg's feedback outside its setpoint band, m. Default
    /// 0.015 m.
    pub max_error: f64,
    /// The base's expected response lag: the band covers the setpoints of this long. Default
    /// 150 ms.
    pub lag: Duration,
    /// Consecutive fresh samples beyond `max_error` tolerated; one more is a fault. Default 2
    /// (the third trips).
    pub max_ticks: u32,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        TrackingConfig {
            max_error: 0.015,
            lag: Duration::from_millis(150),
            max_ticks: 2,
        }
    }
}

impl TrackingConfig {
    /// The settings outside their plausible range for a base with the stroke
    /// `[stroke_min, stroke_max]` m driven at period `dt` s: `max_error` within
    /// [`PLAUSIBLE_ERROR_FRACTION`] of the smaller side of the stroke, `lag` within
    /// [`PLAUSIBLE_LAG`], `max_ticks` periods within [`PLAUSIBLE_RUN`]. Empty when all are
    /// plausible. (The hard limits are [`TrackingMonitor::new`]'s.)
    pub fn implausible(
        &self,
        stroke_min: f64,
        stroke_max: f64,
        dt: f64,
    ) -> Vec<ImplausibleSetting> {
        let mut out = Vec::new();
        let side = stroke_max.min(-stroke_min);
        let max_error = PLAUSIBLE_ERROR_FRACTION * side;
        if self.max_error.is_nan() || self.max_error > max_error {
            out.push(ImplausibleSetting {
                setting: "max_error",
                value: format!("{}", self.max_error),
                range: format!("(0, {max_error:.4}] m"),
                why: format!(
                    "at most {PLAUSIBLE_ERROR_FRACTION} of the smaller side of the stroke, {side} m: a larger tolerance lets the base wander unnoticed"
                ),
            });
        }
        if self.lag > PLAUSIBLE_LAG {
            out.push(ImplausibleSetting {
                setting: "lag",
                value: format!("{}", self.lag.as_millis()),
                range: format!("1..={} ms", PLAUSIBLE_LAG.as_millis()),
                why: "motion bases respond within a few hundred ms; a longer window accepts whatever was commanded that long ago".to_string(),
            });
        }
        let max_ticks = if dt > 0.0 {
            (PLAUSIBLE_RUN.as_secs_f64() / dt + 1e-9).floor()
        } else {
            0.0
        };
        if f64::from(self.max_ticks) > max_ticks {
            out.push(ImplausibleSetting {
                setting: "max_ticks",
                value: format!("{}", self.max_ticks),
                range: format!(
                    "0..={max_ticks} ticks ({} s at {} Hz)",
                    PLAUSIBLE_RUN.as_secs_f64(),
                    1.0 / dt
                ),
                why: "a base moving away for longer than that has used much of its stroke before it is stopped".to_string(),
            });
        }
        out
    }
}

/// The base did not follow its setpoints (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "leg {leg} measured at {feedback:.4} m, {error:.4} m outside the setpoints of the last \
     {lag_ms} ms [{low:.4}, {high:.4}] m for {ticks} ticks (limit {limit} m for {max_ticks} ticks)"
)]
pub struct TrackingFault {
    /// Leg, 1-based.
    pub leg: usize,
    /// Its measured displacement, m.
    pub feedback: f64,
    /// Lower edge of its setpoint band, m.
    pub low: f64,
    /// Upper edge of its setpoint band, m.
    pub high: f64,
    /// Distance outside the band, m.
    pub error: f64,
    /// Consecutive samples beyond the limit.
    pub ticks: u32,
    /// The configured `max_error`, m.
    pub limit: f64,
    /// The configured `max_ticks`.
    pub max_ticks: u32,
    /// The lag window, ms.
    pub lag_ms: u64,
}

/// Feedback-versus-setpoint tracking monitor (see the module documentation).
#[derive(Debug, Clone)]
pub struct TrackingMonitor {
    config: TrackingConfig,
    ring: Vec<Vector6<f64>>,
    head: usize,
    filled: usize,
    over: u32,
    worst: f64,
}

impl TrackingMonitor {
    /// A monitor for a loop of period `dt` (s). `Err(Config)` for a non-positive or non-finite
    /// `max_error`, a zero `lag` or one longer than [`MAX_LAG_TICKS`] ticks.
    pub fn new(config: TrackingConfig, dt: f64) -> Result<TrackingMonitor, RigError> {
        if !(config.max_error.is_finite() && config.max_error > 0.0 && config.max_error <= 1.0) {
            return Err(RigError::config(
                "tracking.max_error",
                config.max_error,
                "must lie in (0, 1] m",
            ));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(RigError::config("tracking.dt", dt, "must be positive"));
        }
        let ticks = (config.lag.as_secs_f64() / dt).ceil();
        if config.lag.is_zero() || ticks > MAX_LAG_TICKS as f64 {
            return Err(RigError::config(
                "tracking.lag",
                format!("{:?}", config.lag),
                format!("must be positive and at most {MAX_LAG_TICKS} ticks"),
            ));
        }
        Ok(TrackingMonitor {
            config,
            // The band spans the setpoints of `lag` plus the current one.
            ring: vec![Vector6::zeros(); ticks as usize + 1],
            head: 0,
            filled: 0,
            over: 0,
            worst: 0.0,
        })
    }

    /// The settings.
    pub fn config(&self) -> &TrackingConfig {
        &self.config
    }

    /// Forget the setpoint history and the current run (call when driving starts).
    pub fn reset(&mut self) {
        self.filled = 0;
        self.head = 0;
        self.over = 0;
    }

    /// The largest leg error seen since construction, m.
    pub fn worst_error(&self) -> f64 {
        self.worst
    }

    /// Record the setpoint sent this tick and check the feedback (`None`: no fresh sample this
    /// tick). Returns the largest leg error of this sample (0 without one).
    pub fn update(
        &mut self,
        sent: &Vector6<f64>,
        feedback: Option<&Vector6<f64>>,
    ) -> Result<f64, TrackingFault> {
        self.ring[self.head] = *sent;
        self.head = (self.head + 1) % self.ring.len();
        self.filled = (self.filled + 1).min(self.ring.len());
        let Some(fb) = feedback else {
            return Ok(0.0);
        };
        let mut worst = (0usize, 0.0f64, 0.0, 0.0);
        for leg in 0..LEGS {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..self.filled {
                let v = self.ring[k][leg];
                lo = lo.min(v);
                hi = hi.max(v);
            }
            let x = fb[leg];
            // NaN feedback counts as infinitely far.
            let e = if x.is_nan() {
                f64::INFINITY
            } else {
                (lo - x).max(x - hi).max(0.0)
            };
            if e > worst.1 || leg == 0 {
                worst = (leg, e, lo, hi);
            }
        }
        let (leg, e, lo, hi) = worst;
        self.worst = self.worst.max(e);
        if e > self.config.max_error {
            self.over += 1;
            if self.over > self.config.max_ticks {
                return Err(TrackingFault {
                    leg: leg + 1,
                    feedback: fb[leg],
                    low: lo,
                    high: hi,
                    error: e,
                    ticks: self.over,
                    limit: self.config.max_error,
                    max_ticks: self.config.max_ticks,
                    lag_ms: self.config.lag.as_millis() as u64,
                });
            }
        } else {
            self.over = 0;
        }
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Actuator, Setpoint, SimRig, Supervisor, SupervisorConfig};
    use washout_kinematics::{Platform, Pose};

    /// Drive a SimRig along the supervised 1 Hz, 0.12 m heave (near the speed limit) for 6 s;
    /// the largest band error and the largest lag behind the current setpoint.
    fn follow(feed_forward: bool) -> (f64, f64) {
        let platform = Platform::default_ifv();
        let dt = 0.01;
        let mut rig = SimRig::new(&platform).unwrap();
        rig.force_engaged();
        let mut sup = Supervisor::new(&platform, dt, SupervisorConfig::default()).unwrap();
        let mut mon = TrackingMonitor::new(TrackingConfig::default(), dt).unwrap();
        let (mut band, mut lag) = (0.0f64, 0.0f64);
        for k in 0..600 {
            let t = k as f64 * dt;
            let z = 0.12 * (2.0 * std::f64::consts::PI * t).sin();
            let mut sp = sup.update_pose(&Pose { z, ..Pose::NEUTRAL }).setpoint;
            if !feed_forward {
                // As over the Moog link: lengths only.
                sp = Setpoint::hold(sp.displacement);
            }
            rig.send(&sp).unwrap();
            let fb = rig.poll(dt).unwrap();
            lag = lag.max((fb.displacement - sp.displacement).amax());
            band = band.max(
                mon.update(&sp.displacement, Some(&fb.displacement))
                    .unwrap(),
            );
        }
        (band, lag)
    }

    #[test]
    fn a_sim_rig_following_a_fast_cue_stays_in_the_band() {
        // With the velocity feed-forward (in-process rig) and without it (over the link, where
        // the rig lags by v / Kp): the feedback stays within a few mm of the band of the last
        // 150 ms, far inside the 15 mm tolerance, although without feed-forward it lags the
        // current setpoint by more than that.
        let (band_ff, lag_ff) = follow(true);
        let (band, lag) = follow(false);
        println!("feed-forward: band {band_ff} m, lag {lag_ff} m; lengths only: band {band} m, lag {lag} m");
        assert!(band_ff <= 0.003, "{band_ff}");
        assert!(band <= 0.003, "{band}");
        assert!(lag > 0.012, "{lag}");
    }

    #[test]
    fn a_base_driven_elsewhere_trips_within_the_documented_time() {
        let dt = 0.01;
        let cfg = TrackingConfig::default();
        let mut mon = TrackingMonitor::new(cfg, dt).unwrap();
        let hold = Vector6::repeat(0.05);
        for _ in 0..50 {
            assert_eq!(mon.update(&hold, Some(&hold)), Ok(0.0));
        }
        // Leg 4 runs away at 0.6 m/s while the setpoint holds.
        let mut fb = hold;
        let mut tripped = None;
        for k in 1..=20 {
            fb[3] = 0.05 + 0.006 * k as f64;
            // Every other tick without fresh feedback: neither counts nor resets.
            let sample = if k % 2 == 0 { None } else { Some(&fb) };
            if let Err(f) = mon.update(&hold, sample) {
                tripped = Some((k, f));
                break;
            }
        }
        let (k, f) = tripped.expect("trips");
        // Fresh samples on odd ticks: 6 mm at tick 1, then 18, 30, 42 mm at ticks 3, 5, 7:
        // the third beyond 15 mm (tick 7) trips.
        assert_eq!(k, 7, "{f}");
        assert_eq!(f.leg, 4);
        assert_eq!(f.ticks, 3);
        assert!((f.feedback - 0.092).abs() < 1e-12, "{f}");
        assert!((f.error - 0.042).abs() < 1e-12, "{f}");
        assert_eq!((f.low, f.high), (0.05, 0.05));
        let msg = f.to_string();
        assert!(
            msg.contains("leg 4") && msg.contains("limit 0.015 m"),
            "{msg}"
        );
        // After a reset the history starts again.
        mon.reset();
        assert_eq!(mon.update(&fb, Some(&fb)), Ok(0.0));
    }

    #[test]
    fn nan_feedback_counts_and_bad_settings_are_refused() {
        let mut mon = TrackingMonitor::new(TrackingConfig::default(), 0.01).unwrap();
        let z = Vector6::zeros();
        let nan = Vector6::repeat(f64::NAN);
        assert!(mon.update(&z, Some(&nan)).is_ok());
        assert!(mon.update(&z, Some(&nan)).is_ok());
        assert!(mon.update(&z, Some(&nan)).is_err());
        for bad in [
            TrackingConfig {
                max_error: f64::NAN,
                ..TrackingConfig::default()
            },
            TrackingConfig {
                max_error: 0.0,
                ..TrackingConfig::default()
            },
            TrackingConfig {
                lag: Duration::ZERO,
                ..TrackingConfig::default()
            },
            TrackingConfig {
                lag: Duration::from_secs(3600),
                ..TrackingConfig::default()
            },
        ] {
            assert!(TrackingMonitor::new(bad, 0.01).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn implausible_settings_are_named_with_their_range() {
        let d = TrackingConfig::default();
        // The IFV stroke ±0.33 m at 100 Hz: the defaults are plausible.
        assert!(d.implausible(-0.33, 0.33, 0.01).is_empty());
        // At the limits: 0.25 · 0.33 m, 1 s of lag, 100 ticks (1 s at 100 Hz).
        let at = TrackingConfig {
            max_error: 0.0825,
            lag: Duration::from_millis(1000),
            max_ticks: 100,
        };
        assert!(at.implausible(-0.33, 0.33, 0.01).is_empty(), "{at:?}");
        let beyond = TrackingConfig {
            max_error: 1.0,
            lag: Duration::from_millis(1001),
            max_ticks: 4_000_000_000,
        };
        let found = beyond.implausible(-0.33, 0.33, 0.01);
        let names: Vec<&str> = found.iter().map(|i| i.setting).collect();
        assert_eq!(names, ["max_error", "lag", "max_ticks"]);
        assert_eq!(found[0].value, "1");
        assert_eq!(found[0].range, "(0, 0.0825] m");
        assert_eq!(found[1].range, "1..=1000 ms");
        assert_eq!(found[2].value, "4000000000");
        assert_eq!(found[2].range, "0..=100 ticks (1 s at 100 Hz)");
        // The smaller side of an asymmetric stroke counts; at 50 Hz a second is 50 ticks.
        let c = TrackingConfig {
            max_error: 0.03,
            max_ticks: 51,
            ..d
        };
        let found = c.implausible(-0.1, 0.33, 0.02);
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!(found[0].range, "(0, 0.0250] m");
        assert_eq!(found[1].range, "0..=50 ticks (1 s at 50 Hz)");
    }
}
