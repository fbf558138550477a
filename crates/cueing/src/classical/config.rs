//! Parameters of the classical washout (`[classical]` table of the cueing config file).

use serde::{Deserialize, Serialize};
use washout_kinematics::Compact;
use washout_lti::TransferFunction;

use crate::CueingError;

/// Classical washout parameters: the `[classical]` table of the cueing config. Every key is
/// optional; the defaults are the paper's values where it gives them, published values otherwise
/// (REFERENCES.md sections 1-2).
///
/// Per-axis arrays are ordered `[x, y, z]` for translation and `[roll, pitch, yaw]` for rotation.
///
/// ```
/// use washout_cueing::classical::ClassicalConfig;
/// let cfg: ClassicalConfig = toml::from_str("split_hz = 0.4\nlambda = [-2.0, -2.0, -3.0]").unwrap();
/// assert_eq!(cfg.split_hz, 0.4);
/// assert_eq!(cfg.tilt_rate_limit_deg_s, 3.0); // default kept
/// cfg.validate().unwrap();
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassicalConfig {
    /// Crossover of the complementary split `A(s) + B(s) = 1` between the low-frequency (tilt)
    /// and high-frequency (translation) parts, Hz. Default 0.5 (the paper). `wc = 2 pi split_hz`.
    pub split_hz: f64,
    /// Order of the complementary split, 1 or 2. Default 1.
    /// * 1: `A = wc/(s + wc)`, `B = s/(s + wc)`; at the crossover `|A| = |B| = 1/sqrt 2`.
    /// * 2: `A = (2 zeta wc s + wc^2)/(s^2 + 2 zeta wc s + wc^2)`, `B = s^2/(s^2 + 2 zeta wc s + wc^2)`
    ///   with `zeta = split_zeta`: a steeper high-pass, at the price of a low-pass `A` that
    ///   overshoots (`|A(j wc)| = sqrt(1 + 4 zeta^2)/(2 zeta)`).
    pub split_order: u8,
    /// Damping of the second-order split (unused for order 1). Default 1.0.
    pub split_zeta: f64,
    /// Translation gain per axis `[x, y, z]` applied to the high-frequency acceleration,
    /// dimensionless, >= 0. Default `[0.6, 0.6, 0.5]` (TU Delft SRS, REFERENCES section 2).
    pub translation_gain: [f64; 3],
    /// Washout pole `lambda` per axis `[x, y, z]`, 1/s, < 0: the two integrators closed by the
    /// state feedback `g1 = -2 lambda`, `g2 = lambda^2` give `X(s)/A_hf(s) = 1/(s - lambda)^2`.
    /// More negative = faster washout, less travel. Default `-pi` for each axis (a sustained
    /// 1 m/s^2 into `1/(s - lambda)^2` alone would leave `1/lambda^2 = 0.101 m`, REFERENCES
    /// section 1; the high-pass in front brings it back to zero).
    pub lambda: [f64; 3],
    /// Gain on the low-frequency acceleration inside the tilt coordination
    /// `phi = asin(tilt_gain a_lf / G)`, dimensionless, in `[0, MAX_TILT_GAIN]` (2). Default 1.0
    /// (the paper's eq. 7).
    pub tilt_gain: f64,
    /// Largest tilt rate (roll and pitch of the tilt coordination), deg/s. Default 3.0 (the paper's
    /// example; Groen & Bles 2004 threshold). Never exceeded by the tilt part of the command.
    pub tilt_rate_limit_deg_s: f64,
    /// Largest tilt acceleration, deg/s^2. Default 5.0 (literature: a few deg/s^2, 4-8 common).
    pub tilt_accel_limit_deg_s2: f64,
    /// Largest tilt angle, deg; absent = the platform's roll and pitch pose limits. The asin
    /// argument is clamped so the tilt target stays inside both.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_tilt_deg: Option<f64>,
    /// Gain on the vehicle's angular velocity per axis `[roll, pitch, yaw]`, >= 0. Default
    /// `[0.6, 0.6, 0.6]` (TU Delft SRS rotational gain).
    pub rotation_gain: [f64; 3],
    /// Natural frequency of the second-order rotational high-pass
    /// `HP(s) = s^2/(s^2 + 2 zeta wn s + wn^2)` on the angular rate, rad/s, per axis. Default
    /// `[1.0, 1.0, 1.0]` (TU Delft SRS: 0.8-1.0).
    pub rotation_hp_wn: [f64; 3],
    /// Damping of the rotational high-pass per axis. Default `[1.0, 1.0, 1.0]` (TU Delft SRS).
    pub rotation_hp_zeta: [f64; 3],
}

impl Default for ClassicalConfig {
    fn default() -> Self {
        let pi = std::f64::consts::PI;
        ClassicalConfig {
            split_hz: 0.5,
            split_order: 1,
            split_zeta: 1.0,
            translation_gain: [0.6, 0.6, 0.5],
            lambda: [-pi, -pi, -pi],
            tilt_gain: 1.0,
            tilt_rate_limit_deg_s: 3.0,
            tilt_accel_limit_deg_s2: 5.0,
            max_tilt_deg: None,
            rotation_gain: [0.6, 0.6, 0.6],
            rotation_hp_wn: [1.0, 1.0, 1.0],
            rotation_hp_zeta: [1.0, 1.0, 1.0],
        }
    }
}

/// Largest `tilt_gain`: twice the paper's 1 (beyond it the tilt cues more than the vehicle's
/// own acceleration by a factor no tuning has wanted, and saturates `asin` at half the
/// acceleration that a gain of 1 needs).
pub const MAX_TILT_GAIN: f64 = 2.0;

pub(crate) fn config_err(field: &str, value: impl std::fmt::Display, reason: &str) -> CueingError {
    CueingError::Config {
        field: format!("classical.{field}"),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

fn positive(field: &str, v: f64) -> Result<(), CueingError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(config_err(
            field,
            Compact(v),
            "must be a positive finite number",
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), CueingError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(config_err(
            field,
            Compact(v),
            "must be a finite number >= 0 (a negative gain inverts the cue)",
        ))
    }
}

impl ClassicalConfig {
    /// Check every value. Errors name the field (`classical.lambda[1]`), the value and the reason.
    pub fn validate(&self) -> Result<(), CueingError> {
        positive("split_hz", self.split_hz)?;
        if !matches!(self.split_order, 1 | 2) {
            return Err(config_err(
                "split_order",
                self.split_order,
                "must be 1 or 2",
            ));
        }
        positive("split_zeta", self.split_zeta)?;
        for i in 0..3 {
            non_negative(&format!("translation_gain[{i}]"), self.translation_gain[i])?;
            let l = self.lambda[i];
            if !(l.is_finite() && l < 0.0) {
                return Err(config_err(
                    &format!("lambda[{i}]"),
                    Compact(l),
                    "must be a finite negative number (a pole in the left half plane, 1/s)",
                ));
            }
            non_negative(&format!("rotation_gain[{i}]"), self.rotation_gain[i])?;
            positive(&format!("rotation_hp_wn[{i}]"), self.rotation_hp_wn[i])?;
            positive(&format!("rotation_hp_zeta[{i}]"), self.rotation_hp_zeta[i])?;
        }
        non_negative("tilt_gain", self.tilt_gain)?;
        if self.tilt_gain > MAX_TILT_GAIN {
            return Err(config_err(
                "tilt_gain",
                Compact(self.tilt_gain),
                "must be at most 2 (MAX_TILT_GAIN)",
            ));
        }
        positive("tilt_rate_limit_deg_s", self.tilt_rate_limit_deg_s)?;
        positive("tilt_accel_limit_deg_s2", self.tilt_accel_limit_deg_s2)?;
        if let Some(m) = self.max_tilt_deg {
            if !(m.is_finite() && m > 0.0 && m < 90.0) {
                return Err(config_err(
                    "max_tilt_deg",
                    Compact(m),
                    "must lie in (0, 90) degrees",
                ));
            }
        }
        Ok(())
    }

    /// Crossover of the split, rad/s: `wc = 2 pi split_hz`.
    pub fn split_rad_s(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.split_hz
    }

    /// The complementary split filters `(A, B)` (low-pass, high-pass), `A + B = 1`; see
    /// [`ClassicalConfig::split_order`] for the formulas. Validates the config first.
    pub fn split_filters(&self) -> Result<(TransferFunction, TransferFunction), CueingError> {
        self.validate()?;
        let wc = self.split_rad_s();
        let lti = |e: washout_lti::LtiError| config_err("split_hz", self.split_hz, &e.to_string());
        let (a, b) = if self.split_order == 1 {
            (
                TransferFunction::new(vec![wc], vec![1.0, wc]).map_err(lti)?,
                TransferFunction::new(vec![1.0, 0.0], vec![1.0, wc]).map_err(lti)?,
            )
        } else {
            let den = vec![1.0, 2.0 * self.split_zeta * wc, wc * wc];
            (
                TransferFunction::new(vec![2.0 * self.split_zeta * wc, wc * wc], den.clone())
                    .map_err(lti)?,
                TransferFunction::new(vec![1.0, 0.0, 0.0], den).map_err(lti)?,
            )
        };
        Ok((a, b))
    }

    /// The rotational channel of axis `i` (0 roll, 1 pitch, 2 yaw) from vehicle angular rate to
    /// platform angle, without the gain: `HP(s)/s = s/(s^2 + 2 zeta wn s + wn^2)`.
    pub fn rotation_angle_filter(&self, i: usize) -> Result<TransferFunction, CueingError> {
        self.validate()?;
        let i = i.min(2);
        let (wn, z) = (self.rotation_hp_wn[i], self.rotation_hp_zeta[i]);
        TransferFunction::new(vec![1.0, 0.0], vec![1.0, 2.0 * z * wn, wn * wn])
            .map_err(|e| config_err(&format!("rotation_hp_wn[{i}]"), wn, &e.to_string()))
    }
}
