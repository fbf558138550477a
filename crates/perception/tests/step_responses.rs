//! Time-domain responses of the discretised vestibular model against closed forms worked by hand
//! from the continuous transfer functions (partial fractions). The discretisation is an exact
//! zero-order hold, so for a step applied from sample 0 the discrete output at sample k equals
//! the continuous step response at t = k dt to rounding (forward Euler would be off by O(dt)).

use nalgebra::Vector3;
use washout_kinematics::G;
use washout_perception::{
    CanalParams, OtolithParams, PerceptionError, VestibularConfig, VestibularModel,
    VestibularModelKind,
};

const DT: f64 = 0.01;

fn model(kind: VestibularModelKind) -> VestibularModel {
    VestibularModel::new(&VestibularConfig::with_model(kind), DT).unwrap()
}

/// Otolith step response, `K (τa s + 1) / ((τL s + 1)(τS s + 1))` driven by a unit step.
///
/// `Y(s) = K (τa s + 1) / (s (τL s + 1)(τS s + 1))`. Partial fractions:
/// `Y = K [1/s + A/(s + 1/τL) + B/(s + 1/τS)]`, with the residues
/// * at `s = −1/τL`: `(τa s + 1) / (s τL (τS s + 1))` → `(1 − τa/τL) / ((−1/τL) τL (1 − τS/τL))`
///   `= −(τL − τa)/(τL − τS)`, i.e. `A = (τa − τL)/(τL − τS)`;
/// * at `s = −1/τS`: by symmetry `B = (τa − τS)/(τS − τL)`.
///
/// Check: `1 + A + B = 1 + (τa − τL − τa + τS)/(τL − τS) = 0`, so `y(0) = 0`.
/// Telban & Cardullo (K 0.4, τa 10, τL 5, τS 0.016): A = 5/4.984 = 1.00321, B = −9.984/4.984 =
/// −2.00321. So `y(t) = K [1 + A e^{−t/τL} + B e^{−t/τS}]`.
fn otolith_step(p: &OtolithParams, t: f64) -> f64 {
    let (k, ta, tl, ts) = (p.gain, p.tau_lead_s, p.tau_long_s, p.tau_short_s);
    let a = (ta - tl) / (tl - ts);
    let b = (ta - ts) / (ts - tl);
    k * (1.0 + a * (-t / tl).exp() + b * (-t / ts).exp())
}

/// Canal response to a unit angular-velocity step.
///
/// Two poles: `Y(s) = τL τa s / ((τL s + 1)(τa s + 1)) = s / ((s + 1/τL)(s + 1/τa))`; residues
/// `(−1/τL)/(1/τa − 1/τL) = τa/(τa − τL)` and `(−1/τa)/(1/τL − 1/τa) = −τL/(τa − τL)`:
/// `y(t) = [τa e^{−t/τL} − τL e^{−t/τa}] / (τa − τL)`, `y(0) = 1`.
///
/// Three poles (time constants τ1 = τL, τ2 = τa, τ3 = τS):
/// `Y(s) = τL τa s / Π(τj s + 1)`; the residue at `s = −1/τi` is
/// `τL τa (−1/τi) / (τi Π_{j≠i} (1 − τj/τi)) = −τL τa / Π_{j≠i} (τi − τj)`, so
/// `y(t) = Σ_i c_i e^{−t/τi}`, `c_i = −τL τa / Π_{j≠i}(τi − τj)`, and `y(0) = Σ c_i = 0`.
fn canal_step(p: &CanalParams, t: f64) -> f64 {
    let (tl, ta) = (p.tau_long_s, p.tau_adapt_s);
    match p.tau_neural_s {
        None => (ta * (-t / tl).exp() - tl * (-t / ta).exp()) / (ta - tl),
        Some(ts) => {
            let taus = [tl, ta, ts];
            (0..3)
                .map(|i| {
                    let prod: f64 = (0..3)
                        .filter(|&j| j != i)
                        .map(|j| taus[i] - taus[j])
                        .product();
                    -tl * ta / prod * (-t / taus[i]).exp()
                })
                .sum()
        }
    }
}

#[test]
fn hand_worked_telban_residues() {
    // The numbers quoted in the doc comment of `otolith_step`.
    let p = OtolithParams::TELBAN_CARDULLO;
    let a = (p.tau_lead_s - p.tau_long_s) / (p.tau_long_s - p.tau_short_s);
    let b = (p.tau_lead_s - p.tau_short_s) / (p.tau_short_s - p.tau_long_s);
    assert!(
        (a - 1.003210).abs() < 1e-6 && (b + 2.003210).abs() < 1e-6,
        "{a} {b}"
    );
    assert!(otolith_step(&p, 0.0).abs() < 1e-15);
    assert!((canal_step(&CanalParams::TELBAN_CARDULLO, 0.0) - 1.0).abs() < 1e-15);
    assert!(canal_step(&CanalParams::REID_NAHON[0], 0.0).abs() < 1e-12);
}

#[test]
fn otolith_step_matches_partial_fractions() {
    for (kind, p) in [
        (
            VestibularModelKind::TelbanCardullo,
            OtolithParams::TELBAN_CARDULLO,
        ),
        (VestibularModelKind::ReidNahon, OtolithParams::REID_NAHON),
    ] {
        let mut m = model(kind);
        // Different amplitudes per axis: each channel is linear and independent.
        let amp = Vector3::new(1.0, -2.0, 0.5);
        let mut worst: f64 = 0.0;
        for k in 0..3000 {
            let t = k as f64 * DT;
            let y = m.step(amp, Vector3::zeros());
            for i in 0..3 {
                worst = worst.max((y.f[i] - amp[i] * otolith_step(&p, t)).abs());
            }
            assert_eq!(y.w, Vector3::zeros());
        }
        assert!(worst < 1e-9, "{kind}: worst error {worst}");
    }
}

#[test]
fn young_meiry_step_matches_its_factored_form() {
    // 1.5 (s + 0.076) / (s (s + 0.19)(s + 1.5)): residues
    //   s = 0:     1.5 * 0.076 / (0.19 * 1.5)                 = 0.4
    //   s = -0.19: 1.5 (-0.114) / ((-0.19)(1.31))             = 0.687023
    //   s = -1.5:  1.5 (-1.424) / ((-1.5)(-1.31))             = -1.087023
    let r0: f64 = 1.5 * 0.076 / (0.19 * 1.5);
    let r1: f64 = 1.5 * (-0.19 + 0.076) / (-0.19 * (-0.19 + 1.5));
    let r2: f64 = 1.5 * (-1.5 + 0.076) / (-1.5 * (-1.5 + 0.19));
    assert!(
        (r0 - 0.4).abs() < 1e-12 && (r1 - 0.687023).abs() < 1e-6 && (r2 + 1.087023).abs() < 1e-6
    );
    let mut m = model(VestibularModelKind::YoungMeiry);
    for k in 0..2000 {
        let t = k as f64 * DT;
        let y = m.step(Vector3::new(1.0, 1.0, 1.0), Vector3::zeros());
        let expect = r0 + r1 * (-0.19 * t).exp() + r2 * (-1.5 * t).exp();
        assert!(
            (y.f.x - expect).abs() < 1e-9,
            "t {t}: {} vs {expect}",
            y.f.x
        );
    }
}

#[test]
fn canal_velocity_step_matches_closed_form() {
    let mut lag_cfg = VestibularConfig::with_model(VestibularModelKind::TelbanCardullo);
    lag_cfg.canal_neural_lag = Some(true);
    let mut telban_lag = CanalParams::TELBAN_CARDULLO;
    telban_lag.tau_neural_s = Some(0.005);
    let cases = [
        (
            VestibularConfig::default(),
            [CanalParams::TELBAN_CARDULLO; 3],
        ),
        (lag_cfg, [telban_lag; 3]),
        (
            VestibularConfig::with_model(VestibularModelKind::YoungMeiry),
            [CanalParams::TELBAN_CARDULLO; 3],
        ),
        (
            VestibularConfig::with_model(VestibularModelKind::ReidNahon),
            CanalParams::REID_NAHON,
        ),
    ];
    for (cfg, canal) in cases {
        let mut m = VestibularModel::new(&cfg, DT).unwrap();
        let w = Vector3::new(0.2, -0.1, 0.3);
        let mut worst: f64 = 0.0;
        for k in 0..4000 {
            let t = k as f64 * DT;
            let y = m.step(Vector3::zeros(), w);
            for i in 0..3 {
                worst = worst.max((y.w[i] - w[i] * canal_step(&canal[i], t)).abs());
            }
        }
        assert!(worst < 1e-9, "{:?}: worst error {worst}", cfg.model);
    }
}

#[test]
fn canal_decays_at_about_its_long_time_constant() {
    // Two-pole form: y'(0) = [−τa/τL + τL/τa]/(τa − τL) = −(1/τL + 1/τa): the initial decay is
    // that of an exponential with time constant τL τa/(τL + τa) = 5.347 s, within 7.2 % of τL.
    let mut m = model(VestibularModelKind::TelbanCardullo);
    let w = Vector3::new(1.0, 1.0, 1.0);
    let y0 = m.step(Vector3::zeros(), w).w.x;
    let y1 = m.step(Vector3::zeros(), w).w.x;
    let y2 = m.step(Vector3::zeros(), w).w.x;
    // Central difference at t = dt, then carried back to t = 0 with the second difference.
    let slope0 = (y2 - y0) / (2.0 * DT) - (y2 - 2.0 * y1 + y0) / DT;
    let p = CanalParams::TELBAN_CARDULLO;
    let expect = -(1.0 / p.tau_long_s + 1.0 / p.tau_adapt_s);
    assert!((slope0 / expect - 1.0).abs() < 1e-3, "{slope0} vs {expect}");
    let tau_eff = -1.0 / slope0;
    assert!((tau_eff / p.tau_long_s - 1.0).abs() < 0.08, "{tau_eff}");
    // The response is a decaying exponential in the first seconds: y(τL) is near e^-1.
    let mut m = model(VestibularModelKind::TelbanCardullo);
    let n = (p.tau_long_s / DT).round() as usize;
    let mut y = 0.0;
    for _ in 0..=n {
        y = m.step(Vector3::zeros(), w).w.x;
    }
    assert!((y - (-1.0f64).exp()).abs() < 0.05, "{y}");
}

#[test]
fn sustained_specific_force_is_perceived_at_dc_gain() {
    for kind in [
        VestibularModelKind::TelbanCardullo,
        VestibularModelKind::ReidNahon,
        VestibularModelKind::YoungMeiry,
    ] {
        let mut m = model(kind);
        let f = Vector3::new(1.5, -2.0, G);
        let w = Vector3::new(0.1, 0.2, -0.3);
        let mut y = m.step(f, w);
        for _ in 0..10_000 {
            y = m.step(f, w);
        }
        // All three published otoliths have K = 0.4 (Young & Meiry: 1.5*0.076/(0.19*1.5)).
        assert!(
            (y.f - 0.4 * f).norm() < 1e-5 * f.norm(),
            "{kind}: {:?}",
            y.f
        );
        // The canals do not sense a sustained rate (zero at s = 0): after 100 s what is left is
        // the adaptation tail −τL/(τa − τL) e^{−t/τa}: 0.022 (Telban), at most 0.018 (Reid &
        // Nahon, yaw) per unit rate.
        assert!(y.w.norm() < 0.025 * w.norm(), "{kind}: {:?}", y.w);
    }
}

#[test]
fn reset_steady_at_rest_perceives_k_g() {
    let mut m = model(VestibularModelKind::TelbanCardullo);
    let f = Vector3::new(0.0, 0.0, G);
    m.reset_steady(f, Vector3::zeros()).unwrap();
    for _ in 0..1000 {
        let y = m.step(f, Vector3::zeros());
        assert!(
            (y.f - Vector3::new(0.0, 0.0, 0.4 * G)).norm() < 1e-9,
            "{:?}",
            y.f
        );
        assert!(y.w.norm() < 1e-12);
    }
    // A steady rotation: canals output 0, and stay there.
    let w = Vector3::new(0.3, -0.2, 0.1);
    m.reset_steady(f, w).unwrap();
    for _ in 0..100 {
        assert!(m.step(f, w).w.norm() < 1e-9);
    }
}

#[test]
fn reset_zeroes_the_state() {
    let mut m = model(VestibularModelKind::ReidNahon);
    for _ in 0..100 {
        m.step(Vector3::new(1.0, 2.0, 3.0), Vector3::new(0.1, 0.2, 0.3));
    }
    assert!(m.output(Vector3::zeros(), Vector3::zeros()).f.norm() > 0.1);
    m.reset();
    let y = m.step(Vector3::zeros(), Vector3::zeros());
    assert_eq!(y.f, Vector3::zeros());
    assert_eq!(y.w, Vector3::zeros());
}

#[test]
fn bad_inputs_are_refused() {
    for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        let e = VestibularModel::new(&VestibularConfig::default(), dt).unwrap_err();
        assert!(matches!(e, PerceptionError::BadSampleTime(_)), "{e}");
    }
    let mut m = model(VestibularModelKind::TelbanCardullo);
    let f = Vector3::new(0.5, 0.0, G);
    m.step(f, Vector3::zeros());
    let before = m.output(f, Vector3::zeros());
    let e = m.try_step(f, Vector3::new(0.0, f64::NAN, 0.0)).unwrap_err();
    assert!(
        matches!(
            e,
            PerceptionError::NonFiniteInput {
                input: "w",
                axis: 1,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(
        m.output(f, Vector3::zeros()),
        before,
        "state must be unchanged"
    );
    assert!(m
        .reset_steady(Vector3::new(f64::INFINITY, 0.0, 0.0), Vector3::zeros())
        .is_err());
    assert!(m.try_step(f, Vector3::zeros()).is_ok());
}
