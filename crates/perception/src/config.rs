//! Vestibular model parameters: published sets, the TOML configuration and the continuous
//! transfer functions built from them.

use serde::{Deserialize, Serialize};
use washout_lti::TransferFunction;

use crate::PerceptionError;

/// Which published vestibular model to use.
///
/// In TOML: `model = "telban-cardullo"` (default), `"reid-nahon"`, `"young-meiry"` or `"custom"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VestibularModelKind {
    /// Telban & Cardullo (2005): otolith [`OtolithParams::TELBAN_CARDULLO`], canals
    /// [`CanalParams::TELBAN_CARDULLO`] (neural lag optional, off by default).
    #[default]
    TelbanCardullo,
    /// Reid & Nahon (1985/86, as used in the Chalmers model): otolith
    /// [`OtolithParams::REID_NAHON`], canals [`CanalParams::REID_NAHON`] (per-axis long time
    /// constant, 0.1 s neural lag).
    ReidNahon,
    /// Young & Meiry (1968) otolith `1.5 (s + 0.076) / ((s + 0.19)(s + 1.5))`. The paper gives no
    /// canal model; the canals are Telban & Cardullo's.
    YoungMeiry,
    /// Explicit time constants from the `[custom]` table ([`CustomVestibular`]).
    Custom,
}

impl VestibularModelKind {
    /// The name used in configuration files.
    pub fn name(&self) -> &'static str {
        match self {
            VestibularModelKind::TelbanCardullo => "telban-cardullo",
            VestibularModelKind::ReidNahon => "reid-nahon",
            VestibularModelKind::YoungMeiry => "young-meiry",
            VestibularModelKind::Custom => "custom",
        }
    }
}

impl std::fmt::Display for VestibularModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Otolith model `K (τa s + 1) / ((τL s + 1)(τS s + 1))` (input: specific force of one axis in
/// the head frame, m/s²; output: perceived specific force, in the same units scaled by `K`).
///
/// DC gain `K`: a sustained specific force is perceived at `K` times its value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OtolithParams {
    /// Gain `K` (dimensionless).
    pub gain: f64,
    /// Lead time constant `τa`, s.
    pub tau_lead_s: f64,
    /// Long lag time constant `τL`, s.
    pub tau_long_s: f64,
    /// Short lag time constant `τS`, s.
    pub tau_short_s: f64,
}

impl OtolithParams {
    /// Telban & Cardullo (2005): `K = 0.4`, `τa = 10 s`, `τL = 5 s`, `τS = 0.016 s`.
    pub const TELBAN_CARDULLO: OtolithParams = OtolithParams {
        gain: 0.4,
        tau_lead_s: 10.0,
        tau_long_s: 5.0,
        tau_short_s: 0.016,
    };

    /// Reid & Nahon: `K = 0.4`, `τa = 13.2 s`, `τL = 5.33 s`, `τS = 0.66 s`.
    pub const REID_NAHON: OtolithParams = OtolithParams {
        gain: 0.4,
        tau_lead_s: 13.2,
        tau_long_s: 5.33,
        tau_short_s: 0.66,
    };

    /// Young & Meiry (1968) `1.5 (s + 0.076) / ((s + 0.19)(s + 1.5))` in time-constant form:
    /// `τa = 1/0.076`, `τL = 1/0.19`, `τS = 1/1.5` s and `K = 1.5 · 0.076 / (0.19 · 1.5) = 0.4`.
    pub const YOUNG_MEIRY: OtolithParams = OtolithParams {
        gain: 1.5 * 0.076 / (0.19 * 1.5),
        tau_lead_s: 1.0 / 0.076,
        tau_long_s: 1.0 / 0.19,
        tau_short_s: 1.0 / 1.5,
    };

    /// Check every number is positive and finite; `prefix` names the parameter set in errors.
    pub fn validate(&self, prefix: &str) -> Result<(), PerceptionError> {
        positive(prefix, "gain", self.gain)?;
        positive(prefix, "tau_lead_s", self.tau_lead_s)?;
        positive(prefix, "tau_long_s", self.tau_long_s)?;
        positive(prefix, "tau_short_s", self.tau_short_s)
    }

    /// `K (τa s + 1) / (τL τS s² + (τL + τS) s + 1)`.
    pub fn transfer_function(&self) -> Result<TransferFunction, PerceptionError> {
        self.validate("otolith")?;
        let (k, ta, tl, ts) = (
            self.gain,
            self.tau_lead_s,
            self.tau_long_s,
            self.tau_short_s,
        );
        Ok(TransferFunction::new(
            vec![k * ta, k],
            vec![tl * ts, tl + ts, 1.0],
        )?)
    }
}

/// Semicircular canal model (input: angular velocity of one axis in the head frame, rad/s;
/// output: perceived angular velocity, rad/s):
///
/// `τL τa s² / ((τL s + 1)(τa s + 1))`, times `1 / (τS s + 1)` when `tau_neural_s = Some(τS)`.
///
/// `τL` is the cupula's long time constant, `τa` the adaptation, `τS` the short (neural) lag.
/// Unit gain in the mid band (`1/τL ≪ ω ≪ 1/τS`), zero for a sustained rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CanalParams {
    /// Long time constant `τL`, s.
    pub tau_long_s: f64,
    /// Adaptation time constant `τa`, s.
    pub tau_adapt_s: f64,
    /// Short (neural) lag `τS`, s; `None` leaves the factor out.
    pub tau_neural_s: Option<f64>,
}

impl CanalParams {
    /// Telban & Cardullo (2005) as in the MATMPC driving-simulator example: `τL = 5.73 s`,
    /// `τa = 80 s`, no short lag.
    pub const TELBAN_CARDULLO: CanalParams = CanalParams {
        tau_long_s: 5.73,
        tau_adapt_s: 80.0,
        tau_neural_s: None,
    };

    /// The short lag of Telban & Cardullo's full canal model, `τS = 0.005 s`.
    pub const TELBAN_CARDULLO_NEURAL_LAG_S: f64 = 0.005;

    /// Reid & Nahon, per axis (roll, pitch, yaw): `τL = 6.1, 5.3, 10.2 s`, `τa = 30 s`,
    /// `τS = 0.1 s`.
    pub const REID_NAHON: [CanalParams; 3] = [
        CanalParams {
            tau_long_s: 6.1,
            tau_adapt_s: 30.0,
            tau_neural_s: Some(0.1),
        },
        CanalParams {
            tau_long_s: 5.3,
            tau_adapt_s: 30.0,
            tau_neural_s: Some(0.1),
        },
        CanalParams {
            tau_long_s: 10.2,
            tau_adapt_s: 30.0,
            tau_neural_s: Some(0.1),
        },
    ];

    /// Check every time constant is positive and finite; `prefix` names the set in errors.
    pub fn validate(&self, prefix: &str) -> Result<(), PerceptionError> {
        positive(prefix, "tau_long_s", self.tau_long_s)?;
        positive(prefix, "tau_adapt_s", self.tau_adapt_s)?;
        if let Some(ts) = self.tau_neural_s {
            positive(prefix, "tau_neural_s", ts)?;
        }
        Ok(())
    }

    /// `τL τa s² / ((τL s + 1)(τa s + 1)[(τS s + 1)])`.
    pub fn transfer_function(&self) -> Result<TransferFunction, PerceptionError> {
        self.validate("canal")?;
        let (tl, ta) = (self.tau_long_s, self.tau_adapt_s);
        let two_pole = TransferFunction::new(vec![tl * ta, 0.0, 0.0], vec![tl * ta, tl + ta, 1.0])?;
        Ok(match self.tau_neural_s {
            None => two_pole,
            Some(ts) => two_pole.series(&TransferFunction::new(vec![1.0], vec![ts, 1.0])?),
        })
    }
}

/// Explicit parameters for `model = "custom"`: one otolith model for all three axes, canals with
/// a per-axis long time constant.
///
/// ```toml
/// model = "custom"
/// [custom]
/// otolith_gain = 0.4
/// otolith_tau_lead_s = 10.0
/// otolith_tau_long_s = 5.0
/// otolith_tau_short_s = 0.016
/// canal_tau_long_s = [5.73, 5.73, 5.73]
/// canal_tau_adapt_s = 80.0
/// canal_tau_neural_s = 0.005   # optional
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomVestibular {
    /// Otolith gain `K`.
    pub otolith_gain: f64,
    /// Otolith lead `τa`, s.
    pub otolith_tau_lead_s: f64,
    /// Otolith long lag `τL`, s.
    pub otolith_tau_long_s: f64,
    /// Otolith short lag `τS`, s.
    pub otolith_tau_short_s: f64,
    /// Canal long time constant `τL` per axis (roll, pitch, yaw), s.
    pub canal_tau_long_s: [f64; 3],
    /// Canal adaptation `τa`, s.
    pub canal_tau_adapt_s: f64,
    /// Canal short lag `τS`, s (optional; absent = no short lag).
    #[serde(default)]
    pub canal_tau_neural_s: Option<f64>,
}

/// Vestibular model configuration (TOML table; every key optional).
///
/// ```toml
/// model = "telban-cardullo"   # or "reid-nahon", "young-meiry", "custom"
/// canal_neural_lag = false    # telban-cardullo / young-meiry only: add 1/(0.005 s + 1)
/// ```
///
/// The default is Telban & Cardullo **without** the canal's 5 ms neural lag: that is the form
/// used by the MATMPC driving-simulator example, and the lag is half a 100 Hz control tick (below
/// 1 Hz it changes the canal's magnitude by under 0.05 % and its phase by under 2 deg) while it
/// adds a stiff 200 rad/s pole to every MPC prediction model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VestibularConfig {
    /// Which model (default `telban-cardullo`).
    pub model: VestibularModelKind,
    /// Add Telban & Cardullo's canal short lag `1 / (0.005 s + 1)` (default `false`). Only for
    /// `telban-cardullo` and `young-meiry` (whose canals are Telban's); `reid-nahon` always has
    /// its own 0.1 s lag and `custom` sets `canal_tau_neural_s`, so giving it there is an error.
    pub canal_neural_lag: Option<bool>,
    /// Explicit parameters, required with `model = "custom"` and refused otherwise.
    pub custom: Option<CustomVestibular>,
    /// Evaluation only (the `[perception]` table; ignored in `[mpc] vestibular`): a perceived
    /// specific-force error larger than this (otolith-output units, m/s² for Telban & Cardullo's
    /// unit-gain otolith) counts as noticed in the metric `exceed_perceived_f`. Default
    /// [`DEFAULT_ERROR_THRESHOLD`].
    pub error_threshold: Option<f64>,
}

/// Default of [`VestibularConfig::error_threshold`]: 0.17, the surge/sway specific-force
/// perception threshold of about 0.17 m/s² used in the motion-cueing literature, in model units.
pub const DEFAULT_ERROR_THRESHOLD: f64 = 0.17;

impl VestibularConfig {
    /// A configuration for one of the published models with default options.
    pub fn with_model(model: VestibularModelKind) -> Self {
        VestibularConfig {
            model,
            ..Default::default()
        }
    }

    /// The perceived-error threshold of the evaluation ([`VestibularConfig::error_threshold`]).
    pub fn error_threshold(&self) -> f64 {
        self.error_threshold.unwrap_or(DEFAULT_ERROR_THRESHOLD)
    }

    /// Check the configuration (same checks as [`VestibularConfig::params`]).
    pub fn validate(&self) -> Result<(), PerceptionError> {
        self.params().map(|_| ())
    }

    /// Resolve to validated parameters and their transfer functions.
    pub fn params(&self) -> Result<VestibularParams, PerceptionError> {
        use VestibularModelKind as M;
        if let Some(v) = self.error_threshold {
            if !(v.is_finite() && v > 0.0) {
                return Err(PerceptionError::InvalidParameter {
                    field: "error_threshold".into(),
                    value: v,
                });
            }
        }
        if self.model != M::Custom && self.custom.is_some() {
            return Err(PerceptionError::UnexpectedCustom { model: self.model });
        }
        if matches!(self.model, M::ReidNahon | M::Custom) && self.canal_neural_lag.is_some() {
            return Err(PerceptionError::NeuralLagNotApplicable { model: self.model });
        }
        let telban_canals = || {
            let mut c = CanalParams::TELBAN_CARDULLO;
            if self.canal_neural_lag == Some(true) {
                c.tau_neural_s = Some(CanalParams::TELBAN_CARDULLO_NEURAL_LAG_S);
            }
            [c; 3]
        };
        match self.model {
            M::TelbanCardullo => {
                VestibularParams::new([OtolithParams::TELBAN_CARDULLO; 3], telban_canals())
            }
            M::ReidNahon => {
                VestibularParams::new([OtolithParams::REID_NAHON; 3], CanalParams::REID_NAHON)
            }
            M::YoungMeiry => {
                let mut p =
                    VestibularParams::new([OtolithParams::YOUNG_MEIRY; 3], telban_canals())?;
                // The published factored form, coefficient for coefficient.
                let tf = young_meiry_otolith_tf()?;
                p.otolith_tf = [tf.clone(), tf.clone(), tf];
                Ok(p)
            }
            M::Custom => {
                let c = self.custom.as_ref().ok_or(PerceptionError::MissingCustom)?;
                let oto = OtolithParams {
                    gain: c.otolith_gain,
                    tau_lead_s: c.otolith_tau_lead_s,
                    tau_long_s: c.otolith_tau_long_s,
                    tau_short_s: c.otolith_tau_short_s,
                };
                // Errors name the TOML keys.
                positive("custom", "otolith_gain", c.otolith_gain)?;
                positive("custom", "otolith_tau_lead_s", c.otolith_tau_lead_s)?;
                positive("custom", "otolith_tau_long_s", c.otolith_tau_long_s)?;
                positive("custom", "otolith_tau_short_s", c.otolith_tau_short_s)?;
                positive("custom", "canal_tau_adapt_s", c.canal_tau_adapt_s)?;
                if let Some(ts) = c.canal_tau_neural_s {
                    positive("custom", "canal_tau_neural_s", ts)?;
                }
                let mut canal = [CanalParams::TELBAN_CARDULLO; 3];
                for (i, ch) in canal.iter_mut().enumerate() {
                    let tl = c.canal_tau_long_s[i];
                    if !(tl.is_finite() && tl > 0.0) {
                        return Err(PerceptionError::InvalidParameter {
                            field: format!("custom.canal_tau_long_s[{i}]"),
                            value: tl,
                        });
                    }
                    *ch = CanalParams {
                        tau_long_s: tl,
                        tau_adapt_s: c.canal_tau_adapt_s,
                        tau_neural_s: c.canal_tau_neural_s,
                    };
                }
                VestibularParams::new([oto; 3], canal)
            }
        }
    }
}

/// Young & Meiry's otolith `1.5 (s + 0.076) / ((s + 0.19)(s + 1.5))` as published.
fn young_meiry_otolith_tf() -> Result<TransferFunction, PerceptionError> {
    // (s + 0.19)(s + 1.5) = s² + (0.19 + 1.5) s + 0.19 · 1.5
    Ok(TransferFunction::new(
        vec![1.5, 1.5 * 0.076],
        vec![1.0, 0.19 + 1.5, 0.19 * 1.5],
    )?)
}

fn positive(prefix: &str, name: &str, value: f64) -> Result<(), PerceptionError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PerceptionError::InvalidParameter {
            field: format!("{prefix}.{name}"),
            value,
        })
    }
}

/// Validated vestibular parameters for the three axes (x/roll, y/pitch, z/yaw of the head frame)
/// with their continuous transfer functions, built once.
#[derive(Debug, Clone, PartialEq)]
pub struct VestibularParams {
    otolith: [OtolithParams; 3],
    canal: [CanalParams; 3],
    otolith_tf: [TransferFunction; 3],
    canal_tf: [TransferFunction; 3],
}

impl VestibularParams {
    /// Validate per-axis parameters and build their transfer functions.
    pub fn new(
        otolith: [OtolithParams; 3],
        canal: [CanalParams; 3],
    ) -> Result<Self, PerceptionError> {
        for (i, o) in otolith.iter().enumerate() {
            o.validate(&format!("otolith[{i}]"))?;
        }
        for (i, c) in canal.iter().enumerate() {
            c.validate(&format!("canal[{i}]"))?;
        }
        let otolith_tf = [
            otolith[0].transfer_function()?,
            otolith[1].transfer_function()?,
            otolith[2].transfer_function()?,
        ];
        let canal_tf = [
            canal[0].transfer_function()?,
            canal[1].transfer_function()?,
            canal[2].transfer_function()?,
        ];
        Ok(Self {
            otolith,
            canal,
            otolith_tf,
            canal_tf,
        })
    }

    /// Otolith parameters of `axis` (0 x, 1 y, 2 z).
    ///
    /// # Panics
    /// If `axis > 2` (programmer error).
    pub fn otolith(&self, axis: usize) -> &OtolithParams {
        &self.otolith[axis]
    }

    /// Canal parameters of `axis` (0 roll, 1 pitch, 2 yaw).
    ///
    /// # Panics
    /// If `axis > 2` (programmer error).
    pub fn canal(&self, axis: usize) -> &CanalParams {
        &self.canal[axis]
    }

    /// Continuous otolith transfer function of `axis` (0 x, 1 y, 2 z): perceived over actual
    /// specific force.
    ///
    /// # Panics
    /// If `axis > 2` (programmer error).
    pub fn otolith_tf(&self, axis: usize) -> TransferFunction {
        self.otolith_tf[axis].clone()
    }

    /// Continuous canal transfer function of `axis` (0 roll, 1 pitch, 2 yaw): perceived over
    /// actual angular velocity.
    ///
    /// # Panics
    /// If `axis > 2` (programmer error).
    pub fn canal_tf(&self, axis: usize) -> TransferFunction {
        self.canal_tf[axis].clone()
    }
}
