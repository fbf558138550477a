//! Test signals on one axis: `step`, `ramp`, `sine`, and `multisine` on several axes.
//!
//! Amplitudes are in the axis' unit: m/s^2 for `ax ay az`, rad/s for `wx wy wz`; magnitudes
//! above 50 m/s^2 or 10 rad/s are rejected.

use std::f64::consts::PI;

use serde::Deserialize;

use super::{amplitude, default_zero, finite, non_negative, positive_up_to, Axis, Window};
use crate::error::ParamError;
use crate::trace::VehicleTrace;

/// `kind = "step"`: `x(t) = A r(t - start_s) - A r(t - end_s)` with the rise
/// `r(u) = clamp(u / ramp_s, 0, 1)` (`r(u) = [u >= 0]` when `ramp_s = 0`); without `end_s` the
/// step is held to the end.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// Axis (`ax`, `ay`, `az`, `wx`, `wy`, `wz`).
    pub axis: Axis,
    /// Step height `A` in the axis unit.
    pub amplitude: f64,
    /// Start of the rise, s (default 0).
    #[serde(default = "default_zero")]
    pub start_s: f64,
    /// Rise time (linear), s (default 0: an ideal step).
    #[serde(default = "default_zero")]
    pub ramp_s: f64,
    /// Optional start of the release (same ramp back to 0), s; after the rise has ended.
    #[serde(default)]
    pub end_s: Option<f64>,
}

impl Step {
    fn rise(&self, u: f64) -> f64 {
        if u < 0.0 {
            0.0
        } else if self.ramp_s == 0.0 {
            1.0
        } else {
            (u / self.ramp_s).min(1.0)
        }
    }

    pub(crate) fn add_to(&self, trace: &mut VehicleTrace, field: &str) -> Result<(), ParamError> {
        amplitude(&format!("{field}.amplitude"), self.axis, self.amplitude)?;
        non_negative(&format!("{field}.start_s"), self.start_s)?;
        non_negative(&format!("{field}.ramp_s"), self.ramp_s)?;
        if let Some(end) = self.end_s {
            if !(end.is_finite() && end >= self.start_s + self.ramp_s) {
                return Err(ParamError::new(
                    format!("{field}.end_s"),
                    end,
                    format!(
                        "must be at or after the end of the rise, {} s",
                        self.start_s + self.ramp_s
                    ),
                ));
            }
        }
        for k in 0..trace.len() {
            let t = trace.t[k];
            let mut v = self.rise(t - self.start_s);
            if let Some(end) = self.end_s {
                v -= self.rise(t - end);
            }
            trace.add(self.axis, k, self.amplitude * v);
        }
        Ok(())
    }
}

/// `kind = "ramp"`: 0 before `start_s`, linear from `from` at `start_s` to `to` at `end_s`, held
/// at `to` until `until_s` (default: the scenario end), 0 after it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ramp {
    /// Axis.
    pub axis: Axis,
    /// Start of the ramp, s.
    pub start_s: f64,
    /// End of the ramp, s (after `start_s`).
    pub end_s: f64,
    /// Value at `start_s` (default 0).
    #[serde(default = "default_zero")]
    pub from: f64,
    /// Value at `end_s`, held afterwards.
    pub to: f64,
    /// Optional end of the hold, s (at or after `end_s`).
    #[serde(default)]
    pub until_s: Option<f64>,
}

impl Ramp {
    pub(crate) fn add_to(&self, trace: &mut VehicleTrace, field: &str) -> Result<(), ParamError> {
        amplitude(&format!("{field}.from"), self.axis, self.from)?;
        amplitude(&format!("{field}.to"), self.axis, self.to)?;
        let w = Window::new(field, self.start_s, self.end_s, 0.0)?;
        let until = self.until_s.unwrap_or(f64::INFINITY);
        if until.is_nan() || until < self.end_s {
            return Err(ParamError::new(
                format!("{field}.until_s"),
                until,
                format!("must be at or after end_s = {}", self.end_s),
            ));
        }
        for k in 0..trace.len() {
            let t = trace.t[k];
            let v = if t < w.start || t >= until {
                0.0
            } else if t < w.end {
                self.from + (self.to - self.from) * (t - w.start) / (w.end - w.start)
            } else {
                self.to
            };
            trace.add(self.axis, k, v);
        }
        Ok(())
    }
}

/// `kind = "sine"`: `x(t) = A e(t) sin(2 pi f (t - start_s) + phase)` inside the window
/// `[start_s, end_s]`, `e` a smoothstep fade of `fade_s` at both ends (rectangular when 0).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sine {
    /// Axis.
    pub axis: Axis,
    /// Amplitude `A` in the axis unit.
    pub amplitude: f64,
    /// Frequency, Hz (0, 50].
    pub frequency_hz: f64,
    /// Phase, degrees (default 0).
    #[serde(default = "default_zero")]
    pub phase_deg: f64,
    /// Window start, s (default 0).
    #[serde(default = "default_zero")]
    pub start_s: f64,
    /// Window end, s (default: the scenario end).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// Fade-in and fade-out time, s (default 0).
    #[serde(default = "default_zero")]
    pub fade_s: f64,
}

impl Sine {
    pub(crate) fn add_to(
        &self,
        trace: &mut VehicleTrace,
        field: &str,
        t_end: f64,
    ) -> Result<(), ParamError> {
        amplitude(&format!("{field}.amplitude"), self.axis, self.amplitude)?;
        positive_up_to(&format!("{field}.frequency_hz"), self.frequency_hz, 50.0)?;
        finite(&format!("{field}.phase_deg"), self.phase_deg)?;
        let w = Window::new(
            field,
            self.start_s,
            self.end_s.unwrap_or(t_end),
            self.fade_s,
        )?;
        let phase = self.phase_deg.to_radians();
        for k in 0..trace.len() {
            let t = trace.t[k];
            let e = w.eval(t)[0];
            if e != 0.0 {
                let v = (2.0 * PI * self.frequency_hz * (t - w.start) + phase).sin();
                trace.add(self.axis, k, self.amplitude * e * v);
            }
        }
        Ok(())
    }
}

/// Tones of one axis of a [`Multisine`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tones {
    /// Frequencies, Hz, each in (0, 50].
    pub frequencies_hz: Vec<f64>,
    /// Amplitudes in the axis unit, as many as frequencies; their sum may not exceed the axis
    /// limit.
    pub amplitudes: Vec<f64>,
    /// Phases, degrees, as many as frequencies (default all 0).
    #[serde(default)]
    pub phases_deg: Option<Vec<f64>>,
}

/// `kind = "multisine"`: on each axis given (`ax = { frequencies_hz = [...], amplitudes = [...],
/// phases_deg = [...] }`, and so on for `ay az wx wy wz`),
/// `x(t) = e(t) sum_i A_i sin(2 pi f_i (t - start_s) + phase_i)` with the window and fades of
/// [`Sine`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Multisine {
    /// Window start, s (default 0).
    #[serde(default = "default_zero")]
    pub start_s: f64,
    /// Window end, s (default: the scenario end).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// Fade-in and fade-out time, s (default 0).
    #[serde(default = "default_zero")]
    pub fade_s: f64,
    /// Longitudinal acceleration tones.
    #[serde(default)]
    pub ax: Option<Tones>,
    /// Lateral acceleration tones.
    #[serde(default)]
    pub ay: Option<Tones>,
    /// Vertical acceleration tones.
    #[serde(default)]
    pub az: Option<Tones>,
    /// Roll-rate tones.
    #[serde(default)]
    pub wx: Option<Tones>,
    /// Pitch-rate tones.
    #[serde(default)]
    pub wy: Option<Tones>,
    /// Yaw-rate tones.
    #[serde(default)]
    pub wz: Option<Tones>,
}

impl Multisine {
    pub(crate) fn add_to(
        &self,
        trace: &mut VehicleTrace,
        field: &str,
        t_end: f64,
    ) -> Result<(), ParamError> {
        let w = Window::new(
            field,
            self.start_s,
            self.end_s.unwrap_or(t_end),
            self.fade_s,
        )?;
        let axes = [
            (Axis::Ax, "ax", &self.ax),
            (Axis::Ay, "ay", &self.ay),
            (Axis::Az, "az", &self.az),
            (Axis::Wx, "wx", &self.wx),
            (Axis::Wy, "wy", &self.wy),
            (Axis::Wz, "wz", &self.wz),
        ];
        if axes.iter().all(|(_, _, t)| t.is_none()) {
            return Err(ParamError::new(
                field,
                "multisine",
                "needs tones on at least one axis (ax, ay, az, wx, wy, wz)",
            ));
        }
        for (axis, name, tones) in axes {
            let Some(tones) = tones else { continue };
            let f = format!("{field}.{name}");
            let n = tones.frequencies_hz.len();
            if n == 0 || tones.amplitudes.len() != n {
                return Err(ParamError::new(
                    format!("{f}.amplitudes"),
                    tones.amplitudes.len(),
                    format!("needs one amplitude per frequency ({n}), at least one"),
                ));
            }
            let zeros = vec![0.0; n];
            let phases = tones.phases_deg.as_ref().unwrap_or(&zeros);
            if phases.len() != n {
                return Err(ParamError::new(
                    format!("{f}.phases_deg"),
                    phases.len(),
                    format!("needs one phase per frequency ({n})"),
                ));
            }
            let each = tones
                .frequencies_hz
                .iter()
                .zip(&tones.amplitudes)
                .zip(phases);
            for (i, ((&fr, &am), &ph)) in each.enumerate() {
                positive_up_to(&format!("{f}.frequencies_hz[{i}]"), fr, 50.0)?;
                finite(&format!("{f}.amplitudes[{i}]"), am)?;
                finite(&format!("{f}.phases_deg[{i}]"), ph)?;
            }
            let total: f64 = tones.amplitudes.iter().map(|a| a.abs()).sum();
            amplitude(&format!("{f}.amplitudes (sum)"), axis, total)?;
            for k in 0..trace.len() {
                let t = trace.t[k];
                let e = w.eval(t)[0];
                if e == 0.0 {
                    continue;
                }
                let tau = t - w.start;
                let v: f64 = (0..n)
                    .map(|i| {
                        tones.amplitudes[i]
                            * (2.0 * PI * tones.frequencies_hz[i] * tau + phases[i].to_radians())
                                .sin()
                    })
                    .sum();
                trace.add(axis, k, e * v);
            }
        }
        Ok(())
    }
}
