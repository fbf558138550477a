//! The motion-base side of washout: everything between the cueing algorithm's platform command
//! and the hydraulic cylinders.
//!
//! * [`Actuator`] — one trait for every backend: lifecycle (`engage`, `park`, `reset`, `state`)
//!   and, each tick, `send(&Setpoint)` then `poll(dt) -> Feedback`. Setpoints are the piston
//!   displacements `v` of eq. 6 (m) with a velocity feed-forward (m/s); feedback carries the
//!   measured displacements, the pose by forward kinematics, the [`RigState`] and [`Faults`].
//! * [`SimRig`] — an in-process hydraulic rig: servo-valve lag, flow (speed) saturation,
//!   proportional position loop and transport delay per cylinder, exactly discretised; parameters
//!   from the platform file's `[hydraulics]` table ([`HydraulicParams`]). See [`sim_rig`] for the
//!   model and its closed-loop transfer function.
//! * [`protocol`] — a Moog 6DOF2000E-compatible UDP codec (big-endian, length mode).
//! * [`MoogLink`] — a client backend over UDP with the base's engage/park/reset handshake and a
//!   host-side feedback watchdog ([`RigError::FeedbackLost`]).
//! * [`Emulator`] — a stand-alone emulated base (a [`SimRig`] behind the protocol) with the real
//!   base's latched faults (range error, host watchdog) and counters of ignored packets.
//! * [`Recorder`] — writes every setpoint and feedback sample to CSV, wrapping another backend or
//!   standing alone as an ideal rig.
//! * [`TrackingMonitor`] — checks that the base's feedback follows the setpoints sent (a base
//!   moved by anyone else is a fault).
//! * [`Supervisor`] — the safety layer that always sits between cueing and the link: stroke,
//!   speed, acceleration and braking-distance limits, rejection of invalid or stale input with a
//!   smooth wash to neutral.
//!
//! A typical loop:
//! ```
//! use washout_kinematics::{Platform, Pose};
//! use washout_rig::{Actuator, RigState, SimRig, Supervisor, SupervisorConfig};
//! let platform = Platform::default_ifv();
//! let dt = 0.01;
//! let mut rig = SimRig::new(&platform).unwrap();
//! let mut sup = Supervisor::new(&platform, dt, SupervisorConfig::default()).unwrap();
//! rig.engage().unwrap();
//! for _ in 0..1000 {
//!     // Hold neutral until engaged, then follow the cueing's pose.
//!     let sp = if rig.state() == RigState::Engaged {
//!         sup.update_pose(&Pose { z: 0.05, ..Pose::NEUTRAL }).setpoint
//!     } else {
//!         sup.update(&nalgebra::Vector6::zeros()).setpoint
//!     };
//!     rig.send(&sp).unwrap();
//!     let fb = rig.poll(dt).unwrap();
//!     assert!(fb.displacement.iter().all(|v| *v >= platform.stroke_min && *v <= platform.stroke_max));
//! }
//! assert_eq!(rig.state(), RigState::Engaged);
//! ```
#![deny(missing_docs)]

mod actuator;
pub mod emulator;
mod error;
pub mod moog_link;
mod params;
pub mod protocol;
pub mod recorder;
pub mod sim_rig;
pub mod supervisor;
pub mod tracking;

pub use actuator::{Actuator, Faults, Feedback, RigState, Setpoint};
pub use emulator::{Emulator, EmulatorConfig, EmulatorCounters, EmulatorHandle, EmulatorStatus};
pub use error::RigError;
pub use moog_link::{LinkConfig, LinkCounters, MoogLink};
pub use params::{HydraulicParams, RAMP_PEAK_ACCEL, RAMP_PEAK_SPEED};
pub use recorder::Recorder;
pub use sim_rig::SimRig;
pub use supervisor::{
    braking_speed, ClampFlags, Supervised, Supervisor, SupervisorConfig, SupervisorCounters,
};
pub use tracking::{TrackingConfig, TrackingFault, TrackingMonitor};
