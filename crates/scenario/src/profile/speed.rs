//! `kind = "speed_profile"`: a longitudinal speed schedule; `a_x = dv/dt`.
//!
//! The vehicle starts at `initial_speed` (m/s) or `initial_speed_kmh` (default 0). Each
//! `[[profile.segments]]` entry changes the speed, starting at `at_s`, to `to_speed` (m/s) or
//! `to_speed_kmh`, with acceleration magnitude at most `accel` (m/s^2) and jerk-limited
//! transitions:
//!
//! * `taper = "hold"` (default): `|a_x|` rises at `jerk` (m/s^3) to `accel`, is held, and falls at
//!   `release_jerk` (default `jerk`) so that the speed reaches the target exactly as `a_x`
//!   reaches 0. With `c = (1/jerk + 1/release_jerk) / 2` the hold lasts
//!   `(dv - accel^2 c) / accel`; when `dv < accel^2 c` the peak is lowered to `sqrt(dv / c)`.
//!   A hard stop is `to_speed = 0` with a high `release_jerk`: the deceleration ends abruptly at
//!   standstill, and the speed never goes negative.
//! * `taper = "linear"`: `|a_x|` rises at `jerk` to `accel` and then decays linearly to 0 while
//!   the speed approaches the target (an engine that runs out of power as speed rises); the
//!   decay lasts `2 (dv - accel^2 / (2 jerk)) / accel`. When that would be shorter than the rise
//!   the profile is a triangle of peak `sqrt(dv jerk)`.
//!
//! Segments must not overlap (`at_s` at or after the previous segment's end); between segments
//! the speed is constant. `a_x(t)` is piecewise linear, so `v(t)` is integrated exactly.
//!
//! Optional body pitch: `pitch_gain_deg_per_ms2` (deg of pitch per m/s^2 of `a_x`; braking dives
//! the nose, positive pitch), `pitch_natural_hz` (default 1.5), `pitch_damping` (default 0.5),
//! see [`super::body`]; adds the pitch rate to `wy`.

use serde::Deserialize;

use super::body::{default_damping, default_natural_hz, BodyModel};
use super::{in_range, non_negative, positive_up_to, resolve_speed, Axis};
use crate::error::ParamError;
use crate::trace::VehicleTrace;

/// How a segment ends, see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Taper {
    /// Plateau then a jerk-limited release.
    #[default]
    Hold,
    /// Linear decay from the peak to 0.
    Linear,
}

/// One speed change of a [`SpeedProfile`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Start time, s.
    pub at_s: f64,
    /// Target speed, m/s.
    #[serde(default)]
    pub to_speed: Option<f64>,
    /// Target speed, km/h.
    #[serde(default)]
    pub to_speed_kmh: Option<f64>,
    /// Peak acceleration magnitude, m/s^2, (0, 15].
    pub accel: f64,
    /// Onset jerk, m/s^3, (0, 1000].
    pub jerk: f64,
    /// Release jerk, m/s^3 (default `jerk`).
    #[serde(default)]
    pub release_jerk: Option<f64>,
    /// Shape after the onset.
    #[serde(default)]
    pub taper: Taper,
}

/// `kind = "speed_profile"`, see the module docs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedProfile {
    /// Initial speed, m/s.
    #[serde(default)]
    pub initial_speed: Option<f64>,
    /// Initial speed, km/h.
    #[serde(default)]
    pub initial_speed_kmh: Option<f64>,
    /// Speed changes in time order.
    pub segments: Vec<Segment>,
    /// Pitch angle per longitudinal acceleration, deg/(m/s^2); no pitch when absent.
    #[serde(default)]
    pub pitch_gain_deg_per_ms2: Option<f64>,
    /// Natural frequency of the pitch mode, Hz.
    #[serde(default = "default_natural_hz")]
    pub pitch_natural_hz: f64,
    /// Damping ratio of the pitch mode.
    #[serde(default = "default_damping")]
    pub pitch_damping: f64,
}

/// The evaluated schedule: `a_x(t)` piecewise linear through `knots`, `v(t) = v0 + int a_x`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedSchedule {
    v0: f64,
    knots: Vec<(f64, f64)>,
}

impl SpeedSchedule {
    /// Longitudinal acceleration at `t`, m/s^2.
    pub fn accel(&self, t: f64) -> f64 {
        let i = self.knots.partition_point(|k| k.0 <= t);
        if i == 0 || i == self.knots.len() {
            return 0.0;
        }
        let (t0, a0) = self.knots[i - 1];
        let (t1, a1) = self.knots[i];
        a0 + (a1 - a0) * (t - t0) / (t1 - t0)
    }

    /// Speed at `t`, m/s (exact integral of the piecewise-linear acceleration).
    pub fn speed(&self, t: f64) -> f64 {
        let mut v = self.v0;
        for w in self.knots.windows(2) {
            let (t0, a0) = w[0];
            let (t1, a1) = w[1];
            if t <= t0 {
                break;
            }
            if t >= t1 {
                v += 0.5 * (a0 + a1) * (t1 - t0);
            } else {
                let a = a0 + (a1 - a0) * (t - t0) / (t1 - t0);
                v += 0.5 * (a0 + a) * (t - t0);
                break;
            }
        }
        v
    }
}

impl SpeedProfile {
    /// Validates and evaluates the schedule.
    pub(crate) fn schedule(&self, field: &str) -> Result<SpeedSchedule, ParamError> {
        let v0 = resolve_speed(
            &format!("{field}.initial_speed"),
            self.initial_speed,
            self.initial_speed_kmh,
        )?
        .unwrap_or(0.0);
        let mut knots: Vec<(f64, f64)> = Vec::new();
        let mut v = v0;
        let mut free_from = 0.0;
        for (j, s) in self.segments.iter().enumerate() {
            let f = format!("{field}.segments[{j}]");
            non_negative(&format!("{f}.at_s"), s.at_s)?;
            if s.at_s < free_from - 1e-9 {
                return Err(ParamError::new(
                    format!("{f}.at_s"),
                    s.at_s,
                    format!("starts before the previous segment ends at {free_from} s"),
                ));
            }
            let target = resolve_speed(&format!("{f}.to_speed"), s.to_speed, s.to_speed_kmh)?
                .ok_or_else(|| {
                    ParamError::new(
                        format!("{f}.to_speed"),
                        "(missing)",
                        "give `to_speed` (m/s) or `to_speed_kmh`",
                    )
                })?;
            positive_up_to(&format!("{f}.accel"), s.accel, 15.0)?;
            positive_up_to(&format!("{f}.jerk"), s.jerk, 1000.0)?;
            let j2 = s.release_jerk.unwrap_or(s.jerk);
            positive_up_to(&format!("{f}.release_jerk"), j2, 1000.0)?;
            let dv = (target - v).abs();
            let sign = if target >= v { 1.0 } else { -1.0 };
            let t0 = s.at_s;
            let mut seg = vec![(t0, 0.0)];
            if dv > 0.0 {
                match s.taper {
                    Taper::Hold => {
                        let c = 0.5 * (1.0 / s.jerk + 1.0 / j2);
                        let (a, hold) = if dv >= s.accel * s.accel * c {
                            (s.accel, (dv - s.accel * s.accel * c) / s.accel)
                        } else {
                            ((dv / c).sqrt(), 0.0)
                        };
                        let t1 = t0 + a / s.jerk;
                        let t2 = t1 + hold;
                        seg.push((t1, sign * a));
                        if hold > 0.0 {
                            seg.push((t2, sign * a));
                        }
                        seg.push((t2 + a / j2, 0.0));
                    }
                    Taper::Linear => {
                        let a = s.accel;
                        let rise = a / s.jerk;
                        let decay = 2.0 * (dv - a * a / (2.0 * s.jerk)) / a;
                        let (a, rise, decay) = if decay >= rise {
                            (a, rise, decay)
                        } else {
                            let ap = (dv * s.jerk).sqrt();
                            (ap, ap / s.jerk, ap / s.jerk)
                        };
                        seg.push((t0 + rise, sign * a));
                        seg.push((t0 + rise + decay, 0.0));
                    }
                }
            }
            free_from = seg[seg.len() - 1].0;
            // Drop a knot that repeats the previous one (a segment starting where the last ended).
            for kn in seg {
                if knots.last() != Some(&kn) {
                    knots.push(kn);
                }
            }
            v = target;
        }
        Ok(SpeedSchedule { v0, knots })
    }

    pub(crate) fn add_to(&self, trace: &mut VehicleTrace, field: &str) -> Result<(), ParamError> {
        let sched = self.schedule(field)?;
        let ax: Vec<f64> = trace.t.iter().map(|&t| sched.accel(t)).collect();
        for (k, a) in ax.iter().enumerate() {
            trace.add(Axis::Ax, k, *a);
        }
        if let Some(gain) = self.pitch_gain_deg_per_ms2 {
            in_range(&format!("{field}.pitch_gain_deg_per_ms2"), gain, 0.0, 5.0)?;
            let body = BodyModel::new(
                &format!("{field}.pitch"),
                self.pitch_natural_hz,
                self.pitch_damping,
            )?;
            let u: Vec<f64> = ax.iter().map(|a| -gain.to_radians() * a).collect();
            for (k, r) in body.rates(&u, trace.dt).into_iter().enumerate() {
                trace.add(Axis::Wy, k, r);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_speed_is_the_integral_of_its_acceleration() {
        let p = SpeedProfile {
            initial_speed: Some(5.0),
            initial_speed_kmh: None,
            segments: vec![
                Segment {
                    at_s: 0.3,
                    to_speed: Some(12.0),
                    to_speed_kmh: None,
                    accel: 2.0,
                    jerk: 3.0,
                    release_jerk: None,
                    taper: Taper::Linear,
                },
                Segment {
                    at_s: 9.0,
                    to_speed: Some(0.0),
                    to_speed_kmh: None,
                    accel: 6.0,
                    jerk: 10.0,
                    release_jerk: Some(80.0),
                    taper: Taper::Hold,
                },
                Segment {
                    at_s: 13.0,
                    to_speed: Some(0.5),
                    to_speed_kmh: None,
                    accel: 3.0,
                    jerk: 4.0,
                    release_jerk: None,
                    taper: Taper::Hold,
                },
            ],
            pitch_gain_deg_per_ms2: None,
            pitch_natural_hz: 1.5,
            pitch_damping: 0.5,
        };
        let s = p.schedule("p").unwrap();
        // Fine midpoint-rule integration of accel() against speed().
        let h = 1e-4;
        let mut v = 5.0;
        for i in 0..200_000 {
            let t = i as f64 * h;
            v += s.accel(t + 0.5 * h) * h;
            if i % 10_000 == 9_999 {
                assert!((v - s.speed(t + h)).abs() < 1e-6, "t = {}", t + h);
            }
        }
        assert!((s.speed(8.9) - 12.0).abs() < 1e-12);
        assert!(s.speed(12.9).abs() < 1e-12);
        // A short change (0.5 m/s) lowers the peak to sqrt(dv / c) with c = 1/4.
        let peak = (0..1000)
            .map(|i| s.accel(13.0 + i as f64 * 1e-3))
            .fold(0.0, f64::max);
        assert!((peak - (0.5f64 / 0.25).sqrt()).abs() < 5e-3, "{peak}");
        assert!((s.speed(20.0) - 0.5).abs() < 1e-12);
    }
}
