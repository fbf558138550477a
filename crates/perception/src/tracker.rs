//! Vehicle and simulator perception side by side.

use nalgebra::{Vector3, Vector6};
use washout_kinematics::Pose;

use crate::cab::{felt_in_cab, Felt};
use crate::{Perceived, PerceptionError, VestibularConfig, VestibularModel};

/// One tick of [`PerceptionTracker::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackedPerception {
    /// What the driver would perceive in the vehicle.
    pub vehicle: Perceived,
    /// The motion felt at the head in the simulator cab ([`felt_in_cab`]).
    pub felt: Felt,
    /// What the driver perceives in the simulator.
    pub simulator: Perceived,
}

impl TrackedPerception {
    /// Perceived specific-force error `simulator − vehicle`, m/s².
    pub fn f_error(&self) -> Vector3<f64> {
        self.simulator.f - self.vehicle.f
    }

    /// Perceived angular-velocity error `simulator − vehicle`, rad/s.
    pub fn w_error(&self) -> Vector3<f64> {
        self.simulator.w - self.vehicle.w
    }
}

/// Two identical vestibular models, one on the vehicle's motion and one on the motion felt at the
/// head in the simulator cab. Allocation-free per tick.
#[derive(Debug, Clone)]
pub struct PerceptionTracker {
    head: Vector3<f64>,
    vehicle: VestibularModel,
    simulator: VestibularModel,
}

impl PerceptionTracker {
    /// Build for sample time `dt` (s) with the head point `head` in the upper frame O2 (e.g.
    /// `Platform::head`). Both models start at zero state; see [`PerceptionTracker::reset_steady`].
    pub fn new(
        cfg: &VestibularConfig,
        dt: f64,
        head: Vector3<f64>,
    ) -> Result<Self, PerceptionError> {
        if !head.iter().all(|v| v.is_finite()) {
            return Err(PerceptionError::NonFiniteInput {
                input: "head",
                axis: head.iter().position(|v| !v.is_finite()).unwrap_or(0),
                value: head
                    .iter()
                    .copied()
                    .find(|v| !v.is_finite())
                    .unwrap_or(f64::NAN),
            });
        }
        let vehicle = VestibularModel::new(cfg, dt)?;
        let simulator = vehicle.clone();
        Ok(Self {
            head,
            vehicle,
            simulator,
        })
    }

    /// The vehicle-side model.
    pub fn vehicle_model(&self) -> &VestibularModel {
        &self.vehicle
    }

    /// The simulator-side model.
    pub fn simulator_model(&self) -> &VestibularModel {
        &self.simulator
    }

    /// Start both models in steady state: the vehicle one for its constant motion `(f, w)`, the
    /// simulator one for the motion felt with the platform held at `pose` (at rest).
    pub fn reset_steady(
        &mut self,
        f: Vector3<f64>,
        w: Vector3<f64>,
        pose: &Pose,
    ) -> Result<(), PerceptionError> {
        let felt = felt_in_cab(&self.head, pose, &Vector6::zeros(), &Vector6::zeros());
        self.vehicle.reset_steady(f, w)?;
        self.simulator.reset_steady(felt.f, felt.w)
    }

    /// One tick: vehicle specific force `f` and angular velocity `w` (vehicle frame), platform
    /// pose with its first and second time derivatives.
    pub fn step(
        &mut self,
        f: Vector3<f64>,
        w: Vector3<f64>,
        pose: &Pose,
        vel: &Vector6<f64>,
        acc: &Vector6<f64>,
    ) -> TrackedPerception {
        let felt = felt_in_cab(&self.head, pose, vel, acc);
        TrackedPerception {
            vehicle: self.vehicle.step(f, w),
            felt,
            simulator: self.simulator.step(felt.f, felt.w),
        }
    }
}
