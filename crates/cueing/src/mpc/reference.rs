//! Prediction of the vehicle's motion (the MPC's reference) over the horizon.
//!
//! Channels `y = [f_x, f_y, f_z - G, ω_roll, ω_pitch, ω_yaw]` (SI units, see
//! [`super::model::reference_vector`]). Step k of the prediction grid (lengths `h_k`, first step
//! the control tick) is referenced at its mid time measured from the emitted command (node 1),
//! `t_k = max(0, t_{k-1} + h_k / 2 - dt)` with `t_{k-1}` the grid time at the step's start, so the
//! first step keeps the current value. Per channel:
//!
//! `y(t) = y(now) exp(-t / τ_decay) + ẏ τ_trend (1 - exp(-t / τ_trend))`
//!
//! (`reference_decay_s`, `inf` holds; `reference_trend_s`, 0 switches the trend off), with `ẏ`
//! the reference's rate of change per tick through the first-order filter
//! `ẏ ← ẏ + g (Δy / dt - ẏ)`, `g = dt / (τ_filter + dt)` (`reference_slope_filter_s`); or, with
//! `reference_model = "linear"`, the fitted linear predictor of [`super::linear`] at each step's time. With
//! `preview` (an oracle, or the host's preview channel) step k is instead the mean of the
//! vehicle's motion over the step's span (the sample nearest to `t_k` held the preview's value
//! at one instant for a whole long step: with 5 steps a 0.5 s late preview then cost 5.3 % on
//! the lane change's first 5 s, more than the 5 % allowed; with the mean it is inside). With
//! a preview weight `w < 1` ([`ReferencePredictor::set_preview_weight`]) step k is
//! `w · y_preview + (1 − w) · y_closed_form` (the slope filter runs on every tick either way, so
//! the closed form is current when the preview is dropped).
//!
//! The predictor also gives the reference's angular acceleration per step
//! ([`ReferencePredictor::alpha`]): `(ω_0 - ω_prev) / dt` for step 0 (ω_prev: step 0's rate at the
//! last tick) and `(ω_k - ω_{k-1}) / h_k` after. The rate band at node k+1 moves by that much from
//! node k, so allowing the platform this much beyond its tilt- and yaw-acceleration limits keeps
//! the band reachable (the QP feasible) when the vehicle's own rate changes.
use nalgebra::{DVector, Vector3};

use super::linear::LinearPrediction;
use super::model::reference_vector;
use super::MpcConfig;
use crate::{CueInput, VehicleMotion};

/// The reference prediction and its state (the filtered slope). Allocation-free after
/// [`ReferencePredictor::new`].
pub struct ReferencePredictor {
    dt: f64,
    /// Grid step lengths `h_k`, s.
    h: Vec<f64>,
    decay_s: [f64; 6],
    trend_s: [f64; 6],
    slope_filter_s: f64,
    preview: bool,
    /// Weight of a given preview against the closed form, [0, 1].
    preview_weight: f64,
    /// The preview's prediction per step while blending.
    y_preview: Vec<DVector<f64>>,
    /// The reference now.
    now: DVector<f64>,
    /// The reference at the previous tick and its filtered rate of change.
    last: [f64; 6],
    slope: [f64; 6],
    /// Predicted reference per step.
    y: Vec<DVector<f64>>,
    /// Angular-velocity reference of step 0 at the last tick.
    w_prev: Vector3<f64>,
    /// Angular acceleration of the reference per step.
    alpha: Vec<Vector3<f64>>,
    /// One preview sample as a reference vector (scratch of the step average).
    sample: DVector<f64>,
    /// The fitted linear predictor, when configured (replaces the closed form).
    linear: Option<LinearPrediction>,
}

impl ReferencePredictor {
    /// For tick `dt` and grid step lengths `h` (s), with the prediction keys of `cfg`; starts
    /// with the vehicle at rest.
    pub fn new(cfg: &MpcConfig, dt: f64, h: &[f64]) -> Self {
        let n = h.len();
        let mut me = ReferencePredictor {
            dt,
            h: h.to_vec(),
            decay_s: cfg.reference_decay_s,
            trend_s: cfg.reference_trend_s,
            slope_filter_s: cfg.reference_slope_filter_s,
            preview: cfg.preview,
            preview_weight: 1.0,
            y_preview: vec![DVector::zeros(6); n],
            now: DVector::zeros(6),
            last: [0.0; 6],
            slope: [0.0; 6],
            y: vec![DVector::zeros(6); n],
            w_prev: Vector3::zeros(),
            alpha: vec![Vector3::zeros(); n],
            sample: DVector::zeros(6),
            linear: None,
        };
        if let Some(lin) = cfg.linear_predictor() {
            let times: Vec<f64> = (0..n).map(|k| me.step_time(k)).collect();
            me.linear = Some(LinearPrediction::new(lin, dt, &times));
        }
        me.reset(&VehicleMotion::at_rest());
        me
    }

    /// Restart with `vehicle` as the steady input: no slope, no angular acceleration.
    pub fn reset(&mut self, vehicle: &VehicleMotion) {
        self.w_prev = vehicle.angular_velocity;
        self.alpha.iter_mut().for_each(|a| *a = Vector3::zeros());
        reference_vector(
            &vehicle.specific_force,
            &vehicle.angular_velocity,
            &mut self.now,
        );
        for c in 0..6 {
            self.last[c] = self.now[c];
        }
        self.slope = [0.0; 6];
        let now = self.now_array();
        if let Some(l) = self.linear.as_mut() {
            l.reset(&now);
        }
    }

    /// The reference now as an array.
    fn now_array(&self) -> [f64; 6] {
        std::array::from_fn(|c| self.now[c])
    }

    /// One tick: take the vehicle's motion now (and the preview, when configured and given),
    /// update the slope and predict every step and its angular acceleration.
    pub fn update(&mut self, input: &CueInput<'_>) {
        self.observe(&input.now);
        let w = self.preview_weight;
        if !self.preview || input.preview.is_empty() || w <= 0.0 {
            self.predict_closed_form();
        } else if w >= 1.0 {
            self.predict_from_preview(input.preview);
        } else {
            self.predict_from_preview(input.preview);
            std::mem::swap(&mut self.y, &mut self.y_preview);
            self.predict_closed_form();
            for (y, p) in self.y.iter_mut().zip(self.y_preview.iter()) {
                for c in 0..6 {
                    y[c] = w * p[c] + (1.0 - w) * y[c];
                }
            }
        }
        self.update_alpha();
    }

    /// How much a given preview replaces the closed form, clamped to [0, 1] (NaN: 0).
    pub fn set_preview_weight(&mut self, weight: f64) {
        self.preview_weight = if weight.is_nan() {
            0.0
        } else {
            weight.clamp(0.0, 1.0)
        };
    }

    /// The predicted reference of each step.
    pub fn steps(&self) -> &[DVector<f64>] {
        &self.y
    }

    /// The reference now.
    pub fn now(&self) -> &DVector<f64> {
        &self.now
    }

    /// The reference's angular acceleration per step, rad/s².
    pub fn alpha(&self) -> &[Vector3<f64>] {
        &self.alpha
    }

    /// The filtered rate of change of each channel, per s.
    pub fn slope(&self) -> &[f64; 6] {
        &self.slope
    }

    /// The reference time of step k from the emitted command (see the module doc), s.
    pub fn step_time(&self, k: usize) -> f64 {
        let t0: f64 = self.h[..k].iter().sum();
        (t0 + 0.5 * self.h[k] - self.dt).max(0.0)
    }

    /// The reference now and the filtered slope.
    fn observe(&mut self, now: &VehicleMotion) {
        reference_vector(&now.specific_force, &now.angular_velocity, &mut self.now);
        let gain = self.dt / (self.slope_filter_s + self.dt);
        for c in 0..6 {
            let rate = (self.now[c] - self.last[c]) / self.dt;
            self.slope[c] += gain * (rate - self.slope[c]);
            self.last[c] = self.now[c];
        }
        let now = self.now_array();
        if let Some(l) = self.linear.as_mut() {
            l.observe(&now);
        }
    }

    /// `y(t) = y(now) exp(-t / τ_decay) + ẏ τ_trend (1 - exp(-t / τ_trend))` at each step's time,
    /// or the linear predictor's value there.
    fn predict_closed_form(&mut self) {
        if let Some(l) = &self.linear {
            let now = self.now_array();
            for (k, y) in self.y.iter_mut().enumerate() {
                for c in 0..6 {
                    y[c] = l.predict(&now, k, c);
                }
            }
            return;
        }
        let mut t0 = 0.0;
        for k in 0..self.h.len() {
            let h = self.h[k];
            let t = (t0 + 0.5 * h - self.dt).max(0.0);
            for c in 0..6 {
                self.y[k][c] = self.now[c] * (-t / self.decay_s[c]).exp();
                let tt = self.trend_s[c];
                if tt > 0.0 {
                    self.y[k][c] += self.slope[c] * tt * (1.0 - (-t / tt).exp());
                }
            }
            t0 += h;
        }
    }

    /// The oracle: `preview[i]` is the vehicle i + 1 ticks ahead; step k takes the mean of the
    /// samples over its span (the command is judged against the vehicle now, so node times are
    /// shifted back by one tick: the span `[t_k - dt, t_k + h_k - dt)` with `t_k` the step's
    /// start on the grid, sample times rounded to ticks, time 0 the current value, the last
    /// sample held past the preview's end); a span shorter than a tick takes the sample nearest
    /// to its middle. The mean is the constant closest to the reference over the step, which the
    /// cost holds constant.
    fn predict_from_preview(&mut self, preview: &[VehicleMotion]) {
        let mut t0 = 0.0;
        for k in 0..self.h.len() {
            let h = self.h[k];
            let first = ((t0 - self.dt) / self.dt).round().max(0.0) as usize;
            let end = ((t0 + h - self.dt) / self.dt).round().max(0.0) as usize;
            let (first, end) = if end > first {
                (first, end)
            } else {
                let mid = ((t0 + 0.5 * h - self.dt) / self.dt).round().max(0.0) as usize;
                (mid, mid + 1)
            };
            self.y[k].fill(0.0);
            for m in first..end {
                if m == 0 {
                    self.y[k] += &self.now;
                } else {
                    let s = &preview[(m - 1).min(preview.len() - 1)];
                    reference_vector(&s.specific_force, &s.angular_velocity, &mut self.sample);
                    self.y[k] += &self.sample;
                }
            }
            self.y[k] /= (end - first) as f64;
            t0 += h;
        }
    }

    /// Angular acceleration of the reference per step (unfiltered); step 0 from the last tick.
    fn update_alpha(&mut self) {
        let w0 = Vector3::new(self.y[0][3], self.y[0][4], self.y[0][5]);
        self.alpha[0] = (w0 - self.w_prev) / self.dt;
        for k in 1..self.h.len() {
            let (a, b) = (&self.y[k - 1], &self.y[k]);
            let dw = Vector3::new(b[3] - a[3], b[4] - a[4], b[5] - a[5]);
            self.alpha[k] = dw / self.h[k];
        }
        self.w_prev = w0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::model::geometric_grid;

    const DT: f64 = 0.01;

    fn input(v: VehicleMotion) -> CueInput<'static> {
        CueInput {
            now: v,
            dt: DT,
            preview: &[],
        }
    }

    fn lateral(ay: f64, wz: f64) -> VehicleMotion {
        VehicleMotion::from_acceleration(Vector3::new(0.0, ay, 0.0), Vector3::new(0.0, 0.0, wz))
    }

    /// A ramp of slope s started from the reset value: the filter sees the constant rate s from
    /// the first tick, so after k ticks `ẏ = s (1 - (1 - g)^k)` exactly, and the prediction is the
    /// closed form of the module doc at every step.
    #[test]
    fn ramp_gives_the_closed_form() {
        let h = geometric_grid(DT, 2.0, 6).unwrap();
        let cfg = MpcConfig {
            reference_decay_s: [f64::INFINITY, 0.5, f64::INFINITY, 0.5, 0.5, 0.5],
            reference_trend_s: [0.0, 0.4, 0.0, 0.0, 0.0, 0.2],
            reference_slope_filter_s: 0.05,
            ..MpcConfig::default()
        };
        let mut p = ReferencePredictor::new(&cfg, DT, &h);
        let (s, sw) = (2.0, 0.3);
        let ticks = 7;
        for k in 1..=ticks {
            p.update(&input(lateral(s * k as f64 * DT, sw * k as f64 * DT)));
        }
        let g: f64 = DT / (0.05 + DT);
        let slope = s * (1.0 - (1.0 - g).powi(ticks));
        let slope_w = sw * (1.0 - (1.0 - g).powi(ticks));
        assert!(
            (p.slope()[1] - slope).abs() < 1e-9,
            "{} vs {slope}",
            p.slope()[1]
        );
        assert!((p.slope()[5] - slope_w).abs() < 1e-9);
        let (y0, w0) = (s * ticks as f64 * DT, sw * ticks as f64 * DT);
        let mut t0 = 0.0;
        for k in 0..h.len() {
            let t = (t0 + 0.5 * h[k] - DT).max(0.0);
            assert!((p.step_time(k) - t).abs() < 1e-12);
            let fy = y0 * (-t / 0.5f64).exp() + slope * 0.4 * (1.0 - (-t / 0.4f64).exp());
            let wz = w0 * (-t / 0.5f64).exp() + slope_w * 0.2 * (1.0 - (-t / 0.2f64).exp());
            let y = &p.steps()[k];
            assert!((y[1] - fy).abs() < 1e-9, "step {k}: f_y {} vs {fy}", y[1]);
            assert!((y[5] - wz).abs() < 1e-9, "step {k}: w_z {} vs {wz}", y[5]);
            // Held channels: f_x = 0, f_z - G = 0.
            assert_eq!(y[0], 0.0);
            assert!(y[2].abs() < 1e-12);
            t0 += h[k];
        }
        // The first step is the command: it keeps the current value.
        assert_eq!(p.step_time(0), 0.0);
        assert!((p.steps()[0][1] - y0).abs() < 1e-12);
    }

    /// The angular acceleration per step, by hand: a yaw-rate step from 0 to w held (no decay)
    /// gives w / dt on step 0 and nothing after; with a decay, the differences of the prediction
    /// over the step lengths.
    #[test]
    fn alpha_by_hand() {
        let h = geometric_grid(DT, 2.0, 4).unwrap();
        let mut held = ReferencePredictor::new(&MpcConfig::default(), DT, &h);
        held.update(&input(lateral(0.0, 0.2)));
        assert!((held.alpha()[0].z - 0.2 / DT).abs() < 1e-9);
        assert!(held.alpha()[1..].iter().all(|a| a.norm() == 0.0));
        // The next tick at the same rate: no more acceleration.
        held.update(&input(lateral(0.0, 0.2)));
        assert!(held.alpha()[0].norm() < 1e-12);

        let cfg = MpcConfig {
            reference_decay_s: [1.0; 6],
            ..MpcConfig::default()
        };
        let mut decay = ReferencePredictor::new(&cfg, DT, &h);
        decay.update(&input(lateral(0.0, 0.2)));
        for k in 1..h.len() {
            let (ta, tb) = (decay.step_time(k - 1), decay.step_time(k));
            let expect = 0.2 * ((-tb).exp() - (-ta).exp()) / h[k];
            assert!((decay.alpha()[k].z - expect).abs() < 1e-9, "step {k}");
        }
    }

    /// The oracle takes the mean of the preview over each step's span. With the vehicle's a_x
    /// equal to the number of ticks ahead (0 now), the mean over ticks `first..end` is the
    /// arithmetic mean `(first + end - 1) / 2`, within a tick of the step's mid time; the first
    /// step (one tick, ending at the emitted command) keeps the current value.
    #[test]
    fn preview_takes_the_mean_over_each_step() {
        let h = geometric_grid(DT, 2.0, 6).unwrap();
        let cfg = MpcConfig {
            preview: true,
            ..MpcConfig::default()
        };
        let mut p = ReferencePredictor::new(&cfg, DT, &h);
        // preview[i]: the vehicle (i + 1) ticks ahead, with a_x = i + 1 to identify it (longer
        // than the horizon: no sample is held).
        let future: Vec<VehicleMotion> = (0..400)
            .map(|i| {
                VehicleMotion::from_acceleration(
                    Vector3::new((i + 1) as f64, 0.0, 0.0),
                    Vector3::zeros(),
                )
            })
            .collect();
        p.update(&CueInput {
            now: lateral(0.0, 0.0),
            dt: DT,
            preview: &future,
        });
        assert!(p.steps()[0][0].abs() < 1e-12, "step 0 keeps the value now");
        let mut start = h[0];
        for k in 1..h.len() {
            let first = ((start - DT) / DT).round();
            let end = ((start + h[k] - DT) / DT).round();
            start += h[k];
            assert!(end > first + 1.0, "step {k} spans several ticks");
            let expect = 0.5 * (first + end - 1.0);
            let got = p.steps()[k][0];
            assert!(
                (got - expect).abs() < 1e-9,
                "step {k}: mean {expect} of ticks {first}..{end} expected, got {got}"
            );
            assert!((got - p.step_time(k) / DT).abs() <= 1.0, "step {k}");
        }
    }
    /// A weight between 0 and 1 gives exactly the linear blend of the two predictions.
    #[test]
    fn preview_weight_blends_linearly() {
        let h = geometric_grid(DT, 2.0, 6).unwrap();
        let cfg = MpcConfig {
            preview: true,
            reference_decay_s: [1.0; 6],
            ..MpcConfig::default()
        };
        let future: Vec<VehicleMotion> = (0..300).map(|i| lateral(0.01 * i as f64, 0.0)).collect();
        let run = |w: f64| {
            let mut p = ReferencePredictor::new(&cfg, DT, &h);
            p.set_preview_weight(w);
            for k in 0..5 {
                p.update(&CueInput {
                    now: lateral(0.5 + 0.1 * k as f64, 0.1),
                    dt: DT,
                    preview: &future,
                });
            }
            p.steps().to_vec()
        };
        let (closed, oracle, half) = (run(0.0), run(1.0), run(0.3));
        let nan = run(f64::NAN);
        for k in 0..h.len() {
            for c in 0..6 {
                let e = 0.3 * oracle[k][c] + 0.7 * closed[k][c];
                assert!((half[k][c] - e).abs() < 1e-12, "step {k} channel {c}");
                assert_eq!(nan[k][c], closed[k][c]);
            }
        }
        assert!(closed[5][1] != oracle[5][1], "the two predictions differ");
    }
}
