//! Synthetic motion profiles: components that are evaluated on the tick grid and summed.
//!
//! A scenario's `[[profile]]` list holds components tagged by `kind`:
//!
//! | kind | module | adds to |
//! |---|---|---|
//! | `step`, `ramp`, `sine`, `multisine` | [`signal`] | any axis (`ax ay az` m/s^2, `wx wy wz` rad/s) |
//! | `speed_profile` | [`speed`] | `ax` (= dv/dt), optional `wy` (body pitch) |
//! | `path` | [`path`] | `ay` (= v^2 kappa), `wz` (= v kappa), optional `wx` (body roll) |
//! | `rough_ground` | [`ground`] | `az`, optional `wy`, `wx` (front/rear, left/right wheel inputs) |
//! | `bump` | [`ground`] | `az`, optional `wy` |
//!
//! Times are seconds from the scenario start, lengths metres, speeds m/s (`speed`) or km/h
//! (`speed_kmh`; give one of the two), angles degrees in `_deg` keys only.

pub mod body;
pub mod ground;
pub mod path;
pub mod signal;
pub mod speed;

use serde::Deserialize;

use crate::error::ParamError;
use crate::trace::{VehicleTrace, MAX_ACCEL, MAX_OMEGA};

/// One of the six motion channels of a [`VehicleTrace`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Longitudinal acceleration, m/s^2 (forward positive).
    Ax,
    /// Lateral acceleration, m/s^2 (left positive).
    Ay,
    /// Vertical acceleration without gravity, m/s^2 (up positive).
    Az,
    /// Roll rate, rad/s (positive lowers the right side).
    Wx,
    /// Pitch rate, rad/s (positive lowers the nose).
    Wy,
    /// Yaw rate, rad/s (positive turns the nose left).
    Wz,
}

impl Axis {
    /// Plausibility limit of the axis ([`MAX_ACCEL`] or [`MAX_OMEGA`]).
    pub fn limit(self) -> f64 {
        match self {
            Axis::Ax | Axis::Ay | Axis::Az => MAX_ACCEL,
            _ => MAX_OMEGA,
        }
    }
}

impl VehicleTrace {
    /// Adds `v` to channel `axis` of sample `k`.
    pub(crate) fn add(&mut self, axis: Axis, k: usize, v: f64) {
        match axis {
            Axis::Ax => self.accel[k][0] += v,
            Axis::Ay => self.accel[k][1] += v,
            Axis::Az => self.accel[k][2] += v,
            Axis::Wx => self.omega[k][0] += v,
            Axis::Wy => self.omega[k][1] += v,
            Axis::Wz => self.omega[k][2] += v,
        }
    }
}

/// A profile component (TOML: one `[[profile]]` table, `kind = "..."`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Component {
    /// Acceleration or rate step, see [`signal::Step`].
    Step(signal::Step),
    /// Linear ramp, see [`signal::Ramp`].
    Ramp(signal::Ramp),
    /// Single sine, see [`signal::Sine`].
    Sine(signal::Sine),
    /// Sum of sines on several axes, see [`signal::Multisine`] (boxed: it is large).
    Multisine(Box<signal::Multisine>),
    /// Longitudinal speed schedule, see [`speed::SpeedProfile`].
    SpeedProfile(speed::SpeedProfile),
    /// Driving a path, see [`path::PathDrive`].
    Path(path::PathDrive),
    /// Band-limited random road, see [`ground::RoughGround`].
    RoughGround(ground::RoughGround),
    /// Single bump or pothole, see [`ground::Bump`].
    Bump(ground::Bump),
}

/// Evaluates the components on `n` ticks of `dt` (scenario end `(n - 1) dt`) and sums them.
pub(crate) fn synthesize(
    components: &[Component],
    dt: f64,
    n: usize,
) -> Result<VehicleTrace, ParamError> {
    let mut trace = VehicleTrace::zeros(dt, n);
    let t_end = (n.saturating_sub(1)) as f64 * dt;
    let mut schedules = Vec::new();
    for (i, c) in components.iter().enumerate() {
        if let Component::SpeedProfile(p) = c {
            schedules.push(p.schedule(&format!("profile[{i}]"))?);
        }
    }
    for (i, c) in components.iter().enumerate() {
        let field = format!("profile[{i}]");
        match c {
            Component::Step(p) => p.add_to(&mut trace, &field)?,
            Component::Ramp(p) => p.add_to(&mut trace, &field)?,
            Component::Sine(p) => p.add_to(&mut trace, &field, t_end)?,
            Component::Multisine(p) => p.add_to(&mut trace, &field, t_end)?,
            Component::SpeedProfile(p) => p.add_to(&mut trace, &field)?,
            Component::Path(p) => {
                let follow = if p.follow_speed_profile {
                    if schedules.len() != 1 {
                        return Err(ParamError::new(
                            format!("{field}.follow_speed_profile"),
                            true,
                            format!(
                                "needs exactly one speed_profile component in the scenario, found {}",
                                schedules.len()
                            ),
                        ));
                    }
                    Some(&schedules[0])
                } else {
                    None
                };
                p.add_to(&mut trace, &field, follow)?
            }
            Component::RoughGround(p) => p.add_to(&mut trace, &field, t_end)?,
            Component::Bump(p) => p.add_to(&mut trace, &field)?,
        }
    }
    Ok(trace)
}

// ---------------------------------------------------------------------------------------------
// Shared helpers.

/// Quintic smoothstep `q(u) = 10u^3 - 15u^4 + 6u^5` on `[0, 1]` (0 below, 1 above) with its first
/// and second derivatives; `q'` and `q''` vanish at both ends.
pub(crate) fn smoothstep(u: f64) -> [f64; 3] {
    if u <= 0.0 {
        return [0.0; 3];
    }
    if u >= 1.0 {
        return [1.0, 0.0, 0.0];
    }
    let u2 = u * u;
    [
        u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) * (1.0 - u),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    ]
}

/// A window `[start, end]` with smoothstep fades of length `fade` at both ends (rectangular when
/// `fade = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Window {
    pub start: f64,
    pub end: f64,
    pub fade: f64,
}

impl Window {
    /// Validated window.
    pub(crate) fn new(field: &str, start: f64, end: f64, fade: f64) -> Result<Self, ParamError> {
        non_negative(&format!("{field}.start_s"), start)?;
        non_negative(&format!("{field}.fade_s"), fade)?;
        if !(end.is_finite() && end > start) {
            return Err(ParamError::new(
                format!("{field}.end_s"),
                end,
                format!("must be finite and after start_s = {start}"),
            ));
        }
        if 2.0 * fade > end - start {
            return Err(ParamError::new(
                format!("{field}.fade_s"),
                fade,
                format!("two fades must fit in the window of {} s", end - start),
            ));
        }
        Ok(Window { start, end, fade })
    }

    /// Envelope `e(x)` and its derivatives `e'`, `e''`.
    pub(crate) fn eval(&self, x: f64) -> [f64; 3] {
        if x < self.start || x > self.end {
            return [0.0; 3];
        }
        if self.fade == 0.0 {
            return if x < self.end {
                [1.0, 0.0, 0.0]
            } else {
                [0.0; 3]
            };
        }
        let f = self.fade;
        if x < self.start + f {
            let [e, d1, d2] = smoothstep((x - self.start) / f);
            [e, d1 / f, d2 / (f * f)]
        } else if x > self.end - f {
            let [e, d1, d2] = smoothstep((self.end - x) / f);
            [e, -d1 / f, d2 / (f * f)]
        } else {
            [1.0, 0.0, 0.0]
        }
    }
}

/// One speed given as m/s (`speed`) or km/h (`speed_kmh`), at most one of them.
pub(crate) fn resolve_speed(
    field: &str,
    mps: Option<f64>,
    kmh: Option<f64>,
) -> Result<Option<f64>, ParamError> {
    let v = match (mps, kmh) {
        (Some(_), Some(k)) => {
            return Err(ParamError::new(
                format!("{field}_kmh"),
                k,
                format!("give either `{field}` (m/s) or `{field}_kmh`, not both"),
            ))
        }
        (Some(v), None) => v,
        (None, Some(k)) => k / 3.6,
        (None, None) => return Ok(None),
    };
    if !(v.is_finite() && (0.0..=MAX_SPEED).contains(&v)) {
        return Err(ParamError::new(
            field,
            v,
            format!("speed must be in [0, {MAX_SPEED}] m/s"),
        ));
    }
    Ok(Some(v))
}

/// Highest accepted vehicle speed, m/s (360 km/h).
pub const MAX_SPEED: f64 = 100.0;

pub(crate) fn finite(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ParamError::new(field, v, "must be finite"))
    }
}

pub(crate) fn non_negative(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, v, "must be finite and >= 0"))
    }
}

pub(crate) fn in_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ParamError::new(
            field,
            v,
            format!("must be in [{lo}, {hi}]"),
        ))
    }
}

pub(crate) fn positive_up_to(field: &str, v: f64, hi: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(())
    } else {
        Err(ParamError::new(field, v, format!("must be in (0, {hi}]")))
    }
}

pub(crate) fn amplitude(field: &str, axis: Axis, v: f64) -> Result<(), ParamError> {
    let lim = axis.limit();
    if v.is_finite() && v.abs() <= lim {
        Ok(())
    } else {
        Err(ParamError::new(
            field,
            v,
            format!("magnitude must be at most {lim} for axis {axis:?}"),
        ))
    }
}

pub(crate) fn default_zero() -> f64 {
    0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central difference of `f` at `x`.
    fn diff(f: impl Fn(f64) -> f64, x: f64) -> f64 {
        let h = 1e-6;
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn smoothstep_derivatives_match_finite_differences() {
        for i in 1..20 {
            let u = i as f64 / 20.0;
            let [_, d1, d2] = smoothstep(u);
            assert!((d1 - diff(|x| smoothstep(x)[0], u)).abs() < 1e-6);
            assert!((d2 - diff(|x| smoothstep(x)[1], u)).abs() < 1e-6);
        }
        assert_eq!(smoothstep(0.0), [0.0; 3]);
        assert_eq!(smoothstep(1.0), [1.0, 0.0, 0.0]);
        assert!((smoothstep(0.5)[0] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn window_derivatives_match_finite_differences() {
        let w = Window::new("w", 1.0, 5.0, 1.5).unwrap();
        for i in 1..80 {
            let x = 1.0 + i as f64 * 0.05;
            let [_, e1, e2] = w.eval(x);
            assert!((e1 - diff(|t| w.eval(t)[0], x)).abs() < 1e-5, "{x}");
            assert!((e2 - diff(|t| w.eval(t)[1], x)).abs() < 1e-4, "{x}");
        }
        assert_eq!(w.eval(3.0), [1.0, 0.0, 0.0]);
        assert_eq!(w.eval(0.5), [0.0; 3]);
        assert!(Window::new("w", 1.0, 2.0, 0.6).is_err());
    }

    #[test]
    fn speeds_in_kmh_convert_and_conflicts_are_rejected() {
        assert_eq!(resolve_speed("v", None, Some(36.0)).unwrap(), Some(10.0));
        assert_eq!(resolve_speed("v", Some(3.0), None).unwrap(), Some(3.0));
        assert_eq!(resolve_speed("v", None, None).unwrap(), None);
        assert!(resolve_speed("v", Some(3.0), Some(10.8)).is_err());
        assert!(resolve_speed("v", Some(-1.0), None).is_err());
        assert!(resolve_speed("v", Some(f64::NAN), None).is_err());
    }
}
