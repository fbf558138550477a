//! Frequency response of the discretised vestibular channels, measured by driving each channel
//! with a sinusoid and fitting the response, against the continuous transfer functions
//! (`TransferFunction::freq_response`) and against the published formulas evaluated directly.

use nalgebra::{DMatrix, DVector, Vector3};
use washout_lti::{Complex, TransferFunction};
use washout_perception::{
    CanalParams, OtolithParams, VestibularConfig, VestibularModel, VestibularModelKind,
    VestibularParams,
};

/// The published otolith formula `K (τa jω + 1) / ((τL jω + 1)(τS jω + 1))`, evaluated directly.
fn otolith_formula(p: &OtolithParams, w: f64) -> Complex<f64> {
    let jw = Complex::new(0.0, w);
    let one = Complex::new(1.0, 0.0);
    (jw * p.tau_lead_s + one) * p.gain / ((jw * p.tau_long_s + one) * (jw * p.tau_short_s + one))
}

/// The published canal formula `τL τa (jω)² / ((τL jω + 1)(τa jω + 1)[(τS jω + 1)])`.
fn canal_formula(p: &CanalParams, w: f64) -> Complex<f64> {
    let jw = Complex::new(0.0, w);
    let one = Complex::new(1.0, 0.0);
    let mut h = jw * jw * (p.tau_long_s * p.tau_adapt_s)
        / ((jw * p.tau_long_s + one) * (jw * p.tau_adapt_s + one));
    if let Some(ts) = p.tau_neural_s {
        h /= jw * ts + one;
    }
    h
}

/// The transfer functions hold the published formulas.
#[test]
fn transfer_functions_are_the_published_formulas() {
    let lag = VestibularConfig {
        canal_neural_lag: Some(true),
        ..Default::default()
    };
    let cases: [(VestibularConfig, OtolithParams, [CanalParams; 3]); 4] = [
        (
            VestibularConfig::default(),
            OtolithParams::TELBAN_CARDULLO,
            [CanalParams::TELBAN_CARDULLO; 3],
        ),
        (
            lag,
            OtolithParams::TELBAN_CARDULLO,
            [CanalParams {
                tau_neural_s: Some(0.005),
                ..CanalParams::TELBAN_CARDULLO
            }; 3],
        ),
        (
            VestibularConfig::with_model(VestibularModelKind::ReidNahon),
            OtolithParams::REID_NAHON,
            CanalParams::REID_NAHON,
        ),
        (
            VestibularConfig::with_model(VestibularModelKind::YoungMeiry),
            OtolithParams::YOUNG_MEIRY,
            [CanalParams::TELBAN_CARDULLO; 3],
        ),
    ];
    for (cfg, oto, canal) in cases {
        let p = cfg.params().unwrap();
        for (axis, canal_axis) in canal.iter().enumerate() {
            for w in [0.01, 0.1, 0.5, 1.0, 3.0, 10.0, 50.0] {
                let h = p.otolith_tf(axis).freq_response(w);
                let e = otolith_formula(&oto, w);
                assert!(
                    (h - e).norm() < 1e-12 * e.norm(),
                    "{:?} oto {axis} at {w}: {h} vs {e}",
                    cfg.model
                );
                let h = p.canal_tf(axis).freq_response(w);
                let e = canal_formula(canal_axis, w);
                assert!(
                    (h - e).norm() < 1e-12 * e.norm(),
                    "{:?} canal {axis} at {w}: {h} vs {e}",
                    cfg.model
                );
            }
        }
    }
    // Young & Meiry as published, 1.5 (jω + 0.076) / ((jω + 0.19)(jω + 1.5)), against its
    // time-constant form above, and K = 0.4 at DC.
    let p = VestibularConfig::with_model(VestibularModelKind::YoungMeiry)
        .params()
        .unwrap();
    for w in [0.0, 0.05, 0.3, 2.0, 20.0] {
        let jw = Complex::new(0.0, w);
        let e = (jw + 0.076) * 1.5 / ((jw + 0.19) * (jw + 1.5));
        let h = p.otolith_tf(2).freq_response(w);
        assert!((h - e).norm() < 1e-12 * e.norm(), "{w}: {h} vs {e}");
    }
    assert!((p.otolith_tf(0).dc_gain() - 0.4).abs() < 1e-12);
}

/// Feed-through `D = lim_{s→∞} H(s)`: 1 for the two-pole canal form, 0 for the strictly proper
/// otolith and three-pole canal forms.
fn feedthrough(tf: &TransferFunction) -> f64 {
    if tf.num().len() == tf.den().len() {
        tf.num()[0] / tf.den()[0]
    } else {
        0.0
    }
}

/// Drive `channel` (0..3 otolith x,y,z; 3..6 canal roll,pitch,yaw) with `sin(ω t)` and fit
/// `y_k ≈ a sin(ω t_k) + b cos(ω t_k) + Σ c_i e^{−(t_k − t0)/τ_i}` by least squares over the
/// samples after `t0` (the exponentials absorb the start-up transient of the slow poles `slow`;
/// the fast ones have died out by `t0`). Returns the complex gain `a + j b = M e^{jφ}`, where
/// `y_ss = M sin(ω t + φ)`.
fn measured_gain(
    params: &VestibularParams,
    channel: usize,
    w: f64,
    dt: f64,
    slow: &[f64],
) -> Complex<f64> {
    let mut m = VestibularModel::from_params(params.clone(), dt).unwrap();
    let t0 = 3.0;
    let period = 2.0 * std::f64::consts::PI / w;
    let t_end = t0 + (2.0 * period).max(12.0);
    let n = (t_end / dt) as usize;
    let every = 5;
    let rows: Vec<usize> = (0..n)
        .filter(|k| *k as f64 * dt >= t0 && k % every == 0)
        .collect();
    let ncol = 2 + slow.len();
    let mut a = DMatrix::zeros(rows.len(), ncol);
    let mut y = DVector::zeros(rows.len());
    let mut r = 0;
    for k in 0..n {
        let t = k as f64 * dt;
        let u = (w * t).sin();
        let mut f = Vector3::zeros();
        let mut om = Vector3::zeros();
        if channel < 3 {
            f[channel] = u;
        } else {
            om[channel - 3] = u;
        }
        let out = m.step(f, om);
        if r < rows.len() && rows[r] == k {
            a[(r, 0)] = (w * t).sin();
            a[(r, 1)] = (w * t).cos();
            for (i, tau) in slow.iter().enumerate() {
                a[(r, 2 + i)] = (-(t - t0) / tau).exp();
            }
            y[r] = if channel < 3 {
                out.f[channel]
            } else {
                out.w[channel - 3]
            };
            r += 1;
        }
    }
    let sol = a.svd(true, true).solve(&y, 1e-14).unwrap();
    // a sin + b cos = Im[(a + j b) e^{jωt}]: the complex gain is a + j b.
    Complex::new(sol[0], sol[1])
}

#[test]
fn sinusoid_fits_match_freq_response() {
    let dt = 0.001;
    let lag = VestibularConfig {
        canal_neural_lag: Some(true),
        ..Default::default()
    };
    for cfg in [
        lag,
        VestibularConfig::with_model(VestibularModelKind::ReidNahon),
    ] {
        let p = cfg.params().unwrap();
        for channel in 0..6 {
            let tf = if channel < 3 {
                p.otolith_tf(channel)
            } else {
                p.canal_tf(channel - 3)
            };
            // Slow poles (τ > 0.2 s) whose transient outlives t0 = 3 s.
            let slow: Vec<f64> = if channel < 3 {
                let o = p.otolith(channel);
                [o.tau_long_s, o.tau_short_s]
                    .into_iter()
                    .filter(|t| *t > 0.2)
                    .collect()
            } else {
                let c = p.canal(channel - 3);
                vec![c.tau_long_s, c.tau_adapt_s]
            };
            let d = feedthrough(&tf);
            for w in [0.3, 1.0, 3.0, 10.0] {
                let g = measured_gain(&p, channel, w, dt, &slow);
                // The strictly proper part H − D sees the held (zero-order-hold) input, whose
                // fundamental is the sinusoid delayed by dt/2 and scaled by sinc(ω dt/2); the
                // feed-through D sees the samples themselves. What is left is the aliasing of the
                // hold's harmonics at ω ± 2πk/dt, about Σ_k |H(j 2πk/dt)| ω dt/(2πk): for the
                // Telban otolith (H ≈ 50/s up there) 4e-5 of |H| at 10 rad/s with dt = 1 ms.
                let x = w * dt / 2.0;
                let hold = Complex::from_polar(x.sin() / x, -x);
                let h = tf.freq_response(w);
                let expect = (h - d) * hold + d;
                let tol = 2e-4 * h.norm();
                assert!(
                    (g - expect).norm() < tol,
                    "{:?} channel {channel} at {w} rad/s: measured |{:.6}| {:.5} rad, expected |{:.6}| {:.5} rad",
                    cfg.model,
                    g.norm(),
                    g.arg(),
                    expect.norm(),
                    expect.arg()
                );
                // And the hold correction is small: magnitude within 3e-4 of |H| and phase within
                // ω dt/2 (+ tolerance) of ∠H.
                let ratio = g / h;
                assert!((ratio.norm() - 1.0).abs() < 1e-4 + 2e-4, "{ratio}");
                assert!(ratio.arg().abs() <= x + 2e-4, "{ratio}");
            }
        }
    }
}
