//! Parameters of the simulated hydraulic rig: the platform file's `[hydraulics]` table.

use washout_kinematics::Platform;

use crate::RigError;

/// Peak of the minimum-jerk ramp's normalised speed, `max s'(τ) = 15/8` (at `τ = 1/2`).
pub const RAMP_PEAK_SPEED: f64 = 1.875;
/// Peak of the minimum-jerk ramp's normalised acceleration, `max |s''(τ)| = 10/√3`
/// (at `τ = (3 ∓ √3)/6`).
pub const RAMP_PEAK_ACCEL: f64 = 5.773_502_691_896_258;

/// Parameters of [`SimRig`](crate::SimRig), read from the platform file's `[hydraulics]` table.
///
/// Every key is optional:
///
/// | key | default | accepted |
/// |---|---|---|
/// | `valve_bandwidth_hz` | 40 | (0, 1000]: servo-valve lag corner `ω_v = 2π f` |
/// | `position_gain_per_s` | 40 | (0, 1000]: position-loop gain `Kp`, 1/s |
/// | `transport_delay_s` | 0.002 | [0, 0.1]: dead time `T`, rounded to whole `sim_step_s` |
/// | `engage_time_s` | 2.0 | (0, 600]: engage ramp duration (peak ramp speed and acceleration must stay within the platform's `max_speed`, `max_accel`) |
/// | `park_displacement` | `actuators.stroke_min` | [stroke_min, stroke_max): where the cylinders rest when parked, m |
/// | `sim_step_s` | 0.0005 | [1e-5, 0.01]: internal integration substep `h` |
///
/// Unknown keys and values of the wrong type are rejected with the key, value and limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicParams {
    /// Servo-valve first-order lag corner frequency, Hz.
    pub valve_bandwidth_hz: f64,
    /// Proportional position-loop gain `Kp`, 1/s.
    pub position_gain_per_s: f64,
    /// Transport delay `T` on the command, s.
    pub transport_delay_s: f64,
    /// Engage (and minimum park) ramp duration, s.
    pub engage_time_s: f64,
    /// Piston displacement at rest when parked, m.
    pub park_displacement: f64,
    /// Internal substep `h` of the simulation, s.
    pub sim_step_s: f64,
}

const KEYS: [&str; 6] = [
    "valve_bandwidth_hz",
    "position_gain_per_s",
    "transport_delay_s",
    "engage_time_s",
    "park_displacement",
    "sim_step_s",
];

impl HydraulicParams {
    /// The defaults of the table above for `platform` (park at `stroke_min`).
    pub fn defaults(platform: &Platform) -> HydraulicParams {
        HydraulicParams {
            valve_bandwidth_hz: 40.0,
            position_gain_per_s: 40.0,
            transport_delay_s: 0.002,
            engage_time_s: 2.0,
            park_displacement: platform.stroke_min,
            sim_step_s: 0.0005,
        }
    }

    /// Read `platform.hydraulics` (absent table: all defaults) and validate.
    pub fn from_platform(platform: &Platform) -> Result<HydraulicParams, RigError> {
        HydraulicParams::from_table(platform.hydraulics.as_ref(), platform)
    }

    /// Read a `[hydraulics]` table for `platform` and validate.
    pub fn from_table(
        table: Option<&toml::Table>,
        platform: &Platform,
    ) -> Result<HydraulicParams, RigError> {
        let mut p = HydraulicParams::defaults(platform);
        if let Some(t) = table {
            for (key, value) in t {
                let full = format!("hydraulics.{key}");
                let slot = match key.as_str() {
                    "valve_bandwidth_hz" => &mut p.valve_bandwidth_hz,
                    "position_gain_per_s" => &mut p.position_gain_per_s,
                    "transport_delay_s" => &mut p.transport_delay_s,
                    "engage_time_s" => &mut p.engage_time_s,
                    "park_displacement" => &mut p.park_displacement,
                    "sim_step_s" => &mut p.sim_step_s,
                    _ => {
                        return Err(RigError::config(
                            &full,
                            value,
                            format!("unknown key (known: {})", KEYS.join(", ")),
                        ))
                    }
                };
                *slot = match value {
                    toml::Value::Float(f) => *f,
                    toml::Value::Integer(i) => *i as f64,
                    other => return Err(RigError::config(&full, other, "must be a number")),
                };
            }
        }
        p.validate(platform)?;
        Ok(p)
    }

    /// Check every value against the limits of the table above.
    pub fn validate(&self, platform: &Platform) -> Result<(), RigError> {
        fn within(key: &str, v: f64, lo: f64, lo_incl: bool, hi: f64) -> Result<(), RigError> {
            let ok_lo = if lo_incl { v >= lo } else { v > lo };
            if v.is_finite() && ok_lo && v <= hi {
                Ok(())
            } else {
                let open = if lo_incl { '[' } else { '(' };
                Err(RigError::config(
                    &format!("hydraulics.{key}"),
                    v,
                    format!("must lie in {open}{lo}, {hi}]"),
                ))
            }
        }
        within(
            "valve_bandwidth_hz",
            self.valve_bandwidth_hz,
            0.0,
            false,
            1000.0,
        )?;
        within(
            "position_gain_per_s",
            self.position_gain_per_s,
            0.0,
            false,
            1000.0,
        )?;
        within("transport_delay_s", self.transport_delay_s, 0.0, true, 0.1)?;
        within("engage_time_s", self.engage_time_s, 0.0, false, 600.0)?;
        within("sim_step_s", self.sim_step_s, 1e-5, true, 0.01)?;
        let pd = self.park_displacement;
        if !(pd.is_finite() && pd >= platform.stroke_min && pd < platform.stroke_max) {
            return Err(RigError::config(
                "hydraulics.park_displacement",
                pd,
                format!(
                    "must lie in [{}, {}) m (actuators.stroke_min .. stroke_max)",
                    platform.stroke_min, platform.stroke_max
                ),
            ));
        }
        let d = pd.abs();
        let t = self.engage_time_s;
        let peak_v = RAMP_PEAK_SPEED * d / t;
        if peak_v > platform.max_speed {
            return Err(RigError::config(
                "hydraulics.engage_time_s",
                t,
                format!(
                    "the engage ramp over {d} m would peak at {peak_v:.3} m/s > actuators.max_speed = {} m/s (need at least {:.3} s)",
                    platform.max_speed,
                    RAMP_PEAK_SPEED * d / platform.max_speed
                ),
            ));
        }
        let peak_a = RAMP_PEAK_ACCEL * d / (t * t);
        if peak_a > platform.max_accel {
            return Err(RigError::config(
                "hydraulics.engage_time_s",
                t,
                format!(
                    "the engage ramp over {d} m would peak at {peak_a:.3} m/s^2 > actuators.max_accel = {} m/s^2 (need at least {:.3} s)",
                    platform.max_accel,
                    (RAMP_PEAK_ACCEL * d / platform.max_accel).sqrt()
                ),
            ));
        }
        Ok(())
    }

    /// Valve corner `ω_v = 2π valve_bandwidth_hz`, rad/s.
    pub fn omega_v(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.valve_bandwidth_hz
    }

    /// Number of substeps realising the transport delay, `round(T / h)`.
    pub fn delay_steps(&self) -> usize {
        (self.transport_delay_s / self.sim_step_s).round() as usize
    }
}
