//! The backend-independent interface: setpoints, feedback, lifecycle states, fault bits and the
//! [`Actuator`] trait.

use std::fmt;
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use washout_kinematics::{Pose, LEGS};

use crate::{LinkCounters, RigError};

/// One tick's command to the six cylinders.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    /// Piston displacements `v_i` of eq. 6 (cylinder length minus its neutral length `v0_i`), m.
    pub displacement: Vector6<f64>,
    /// Velocity feed-forward `dv_i/dt`, m/s (zero when unknown).
    pub velocity: Vector6<f64>,
}

impl Setpoint {
    /// All cylinders at neutral (`v = 0`), at rest.
    pub const NEUTRAL: Setpoint = Setpoint {
        displacement: Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        velocity: Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// A setpoint at displacements `v` with zero velocity feed-forward.
    pub fn hold(v: Vector6<f64>) -> Setpoint {
        Setpoint {
            displacement: v,
            velocity: Vector6::zeros(),
        }
    }

    /// Check every number is finite: `Err(NonFiniteSetpoint)` names the first bad leg.
    pub fn check_finite(&self) -> Result<(), RigError> {
        for i in 0..LEGS {
            for value in [self.displacement[i], self.velocity[i]] {
                if !value.is_finite() {
                    return Err(RigError::NonFiniteSetpoint { leg: i + 1, value });
                }
            }
        }
        Ok(())
    }

    /// Check the displacements lie in `[min, max]` (m): `Err(CommandRange)` names the first
    /// leg outside.
    pub fn check_range(&self, min: f64, max: f64) -> Result<(), RigError> {
        for i in 0..LEGS {
            let value = self.displacement[i];
            if !(min..=max).contains(&value) {
                return Err(RigError::CommandRange {
                    leg: i + 1,
                    value,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }
}

/// Lifecycle state of a motion base, backend independent.
///
/// The usual cycle is `Parked -> Engaging -> Engaged -> Parking -> Parked`; any state can drop
/// into `Fault`, from which [`Actuator::reset`] returns to `Parked` (through `Parking` while the
/// cylinders are still settling).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RigState {
    /// No feedback received yet (network links only).
    Offline,
    /// Powered up but not ready to engage (Moog `POWER_UP`, `DISABLED`, `INHIBITED`).
    Unavailable,
    /// At rest on the park position, ready to engage (Moog `IDLE`).
    Parked,
    /// Ramping from park to neutral; setpoints are ignored (Moog `STANDBY`).
    Engaging,
    /// Following setpoints (Moog `ENGAGED`).
    Engaged,
    /// Ramping down to the park position; setpoints are ignored (Moog `PARKING`).
    Parking,
    /// A fault is latched; the cylinders ramp to park and stay there until a reset (Moog
    /// `FAULT1..3`).
    Fault,
}

impl RigState {
    /// Lower-case name, as written in CSV files: `offline`, `unavailable`, `parked`, `engaging`,
    /// `engaged`, `parking`, `fault`.
    pub fn name(self) -> &'static str {
        match self {
            RigState::Offline => "offline",
            RigState::Unavailable => "unavailable",
            RigState::Parked => "parked",
            RigState::Engaging => "engaging",
            RigState::Engaged => "engaged",
            RigState::Parking => "parking",
            RigState::Fault => "fault",
        }
    }
}

impl fmt::Display for RigState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Latched fault bits, with the Moog 6DOF2000E bit assignments (all backends use them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Faults(pub u32);

impl Faults {
    /// No fault.
    pub const NONE: Faults = Faults(0);
    /// Emergency stop pressed (normally-closed loop opened).
    pub const ESTOP: Faults = Faults(0x8000);
    /// An actuator does not follow its command (runaway).
    pub const ACT_RUNAWAY: Faults = Faults(0x2000);
    /// A commanded value was outside its range.
    pub const CMD_RANGE_ERR: Faults = Faults(0x0200);
    /// A malformed command frame was received.
    pub const INVALID_FRAME: Faults = Faults(0x0100);
    /// The host's command stream stopped (watchdog expired).
    pub const WATCHDOG: Faults = Faults(0x0080);
    /// Communication failure.
    pub const COMM: Faults = Faults(0x0008);
    /// A commanded pose was outside the motion envelope.
    pub const ENVELOPE: Faults = Faults(0x0002);

    const NAMES: [(Faults, &'static str); 7] = [
        (Faults::ESTOP, "ESTOP"),
        (Faults::ACT_RUNAWAY, "ACT_RUNAWAY"),
        (Faults::CMD_RANGE_ERR, "CMD_RANGE_ERR"),
        (Faults::INVALID_FRAME, "INVALID_FRAME"),
        (Faults::WATCHDOG, "WATCHDOG"),
        (Faults::COMM, "COMM"),
        (Faults::ENVELOPE, "ENVELOPE"),
    ];

    /// True when no bit is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True when every bit of `other` is set in `self`.
    pub fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0
    }

    /// `self` with the bits of `other` added.
    pub fn with(self, other: Faults) -> Faults {
        Faults(self.0 | other.0)
    }
}

impl fmt::Display for Faults {
    /// Names of the set bits joined by `|` (unknown bits as hex), or `none`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        let mut rest = self.0;
        let mut first = true;
        for (bit, name) in Faults::NAMES {
            if self.contains(bit) {
                if !first {
                    f.write_str("|")?;
                }
                f.write_str(name)?;
                first = false;
                rest &= !bit.0;
            }
        }
        if rest != 0 {
            if !first {
                f.write_str("|")?;
            }
            write!(f, "{rest:#x}")?;
        }
        Ok(())
    }
}

/// What a backend reports after a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Lifecycle state.
    pub state: RigState,
    /// Measured piston displacements `v_i` (eq. 6), m.
    pub displacement: Vector6<f64>,
    /// Platform pose from the measured displacements by forward kinematics (warm-started from the
    /// previous pose); `None` if it did not converge or no measurement exists yet.
    pub pose: Option<Pose>,
    /// Latched fault bits.
    pub faults: Faults,
    /// True when this feedback carries a new measurement (always for the simulator; for network
    /// links true when at least one valid response arrived since the previous poll).
    pub fresh: bool,
}

/// One interface for every motion-base backend (in-process simulator, network link, recorder).
///
/// A fixed-rate control loop calls, each tick,
/// ```text
/// rig.send(&setpoint)?;         // queue / transmit this tick's command
/// let fb = rig.poll(dt)?;       // advance (simulator) or collect responses (network), non-blocking
/// ```
/// and uses [`engage`](Actuator::engage), [`park`](Actuator::park) and
/// [`reset`](Actuator::reset) for the lifecycle. Lifecycle requests take effect over the
/// following ticks (ramps of seconds); watch [`Feedback::state`]. While the state is not
/// [`RigState::Engaged`] setpoints are ignored by the base (send neutral then).
///
/// After construction neither `send` nor `poll` allocates.
pub trait Actuator: Send {
    /// Short backend name (`sim`, `moog`, `record`).
    fn name(&self) -> &'static str;

    /// Ask the base to engage: ramp from park to neutral, then follow setpoints.
    /// `Err(InvalidTransition)` when faulted or parking.
    fn engage(&mut self) -> Result<(), RigError>;

    /// Ask the base to ramp down to its park position. Always accepted.
    fn park(&mut self) -> Result<(), RigError>;

    /// Clear latched faults. `Err(InvalidTransition)` when not faulted.
    fn reset(&mut self) -> Result<(), RigError>;

    /// This tick's command. `Err(NonFiniteSetpoint)` or `Err(CommandRange)` for a setpoint the
    /// base must not receive (a real base faults on a range error; so does the simulator).
    fn send(&mut self, setpoint: &Setpoint) -> Result<(), RigError>;

    /// Advance by `dt` seconds (simulator) or collect whatever responses arrived (network, never
    /// blocks) and report. `Err(FeedbackLost)` when a network link timed out.
    fn poll(&mut self, dt: f64) -> Result<Feedback, RigError>;

    /// The last known lifecycle state.
    fn state(&self) -> RigState;

    /// Traffic counters of a network link (`None` for in-process backends).
    fn link_counters(&self) -> Option<LinkCounters> {
        None
    }

    /// Park after a failure, confirmed: request a park, then send `hold` and poll every
    /// `period` (over a link each frame carries the park request again, so a lost PARK datagram
    /// is repeated) until the base reports [`RigState::Parking`] or [`RigState::Parked`] (it
    /// has taken the request; its own ramp completes the park) or [`RigState::Fault`] (a
    /// faulted base parks itself), at most for `limit`. Blocks
    /// for up to `limit`; returns the last state seen. For the end of a drive only, not for the
    /// tick path.
    fn park_confirmed(&mut self, hold: &Setpoint, period: Duration, limit: Duration) -> RigState {
        let start = Instant::now();
        loop {
            if !matches!(self.state(), RigState::Parking | RigState::Parked) {
                let _ = self.park();
            }
            let _ = self.send(hold);
            if let Ok(fb) = self.poll(period.as_secs_f64()) {
                if matches!(
                    fb.state,
                    RigState::Parking | RigState::Parked | RigState::Fault
                ) {
                    return fb.state;
                }
            }
            if start.elapsed() + period > limit {
                return self.state();
            }
            std::thread::sleep(period);
        }
    }
}

impl<A: Actuator + ?Sized> Actuator for Box<A> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn engage(&mut self) -> Result<(), RigError> {
        (**self).engage()
    }
    fn park(&mut self) -> Result<(), RigError> {
        (**self).park()
    }
    fn reset(&mut self) -> Result<(), RigError> {
        (**self).reset()
    }
    fn send(&mut self, setpoint: &Setpoint) -> Result<(), RigError> {
        (**self).send(setpoint)
    }
    fn poll(&mut self, dt: f64) -> Result<Feedback, RigError> {
        (**self).poll(dt)
    }
    fn state(&self) -> RigState {
        (**self).state()
    }
    fn link_counters(&self) -> Option<LinkCounters> {
        (**self).link_counters()
    }
}
