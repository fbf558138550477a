use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Rotation3, Vector6};

use crate::{Platform, Pose};

/// Limits of the forward-kinematics Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkOptions {
    /// Largest number of Newton steps.
    pub max_iterations: usize,
    /// Converged when the largest leg-displacement residual is below this, m.
    pub tolerance: f64,
}

impl Default for FkOptions {
    fn default() -> Self {
        FkOptions {
            max_iterations: 30,
            tolerance: 1e-12,
        }
    }
}

/// A converged forward-kinematics solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkSolution {
    /// The pose whose displacements match the target.
    pub pose: Pose,
    /// Newton steps taken.
    pub iterations: usize,
    /// Largest leg residual at the end, m.
    pub residual: f64,
}

/// Forward kinematics did not find a pose.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FkError {
    /// The displacements or the guess contain NaN or infinity.
    #[error("forward kinematics: non-finite input (displacements or initial guess)")]
    NonFinite,
    /// The iteration limit was reached before the residual fell below the tolerance.
    #[error("forward kinematics did not converge in {iterations} iterations: residual {residual:.3e} m > tolerance {tolerance:.1e} m")]
    NoConvergence {
        /// Steps taken.
        iterations: usize,
        /// Largest leg residual reached, m.
        residual: f64,
        /// The tolerance asked for, m.
        tolerance: f64,
    },
    /// The leg Jacobian became singular along the iteration.
    #[error("forward kinematics: singular leg Jacobian after {iterations} iterations (residual {residual:.3e} m)")]
    Singular {
        /// Steps taken.
        iterations: usize,
        /// Largest leg residual reached, m.
        residual: f64,
    },
    /// The iteration converged to the mirror assembly mode: the upper joint plane's centre at or
    /// below the lower joint plane, which the cylinders cannot reach.
    #[error("forward kinematics converged to a mirror solution below the base: upper frame origin at height {height:.4} m (must be above 0 m)")]
    BelowBase {
        /// Height `z0 + ΔZ` of O2 above O1 in the solution, m.
        height: f64,
    },
}

/// Largest number of step halvings in the backtracking line search of one Newton step.
const MAX_HALVINGS: usize = 10;

/// The same rotation with canonical angles: roll, yaw in `[-π, π]`, pitch in `[-π/2, π/2]`.
/// Poses already in that range are returned unchanged (bit for bit).
fn canonical(pose: Pose) -> Pose {
    if pose.roll.abs() <= PI && pose.pitch.abs() <= FRAC_PI_2 && pose.yaw.abs() <= PI {
        return pose;
    }
    let (roll, pitch, yaw) =
        Rotation3::from_euler_angles(pose.roll, pose.pitch, pose.yaw).euler_angles();
    Pose {
        roll,
        pitch,
        yaw,
        ..pose
    }
}

impl Platform {
    /// Forward kinematics: the pose whose piston displacements (eq. 6) equal `v`.
    ///
    /// Damped Newton iteration on `r(q) = v(q) - v = 0` with the analytic
    /// [`Platform::jacobian_pose`]: the step `δ = J(q)⁻¹ r(q)` is applied as `q ← q - t δ` with
    /// `t = 1, 1/2, 1/4, …` (at most 10 halvings), the first `t` that lowers `|r|₂`. Started from
    /// `guess` (use the previous tick's pose in a loop: then one or two full steps suffice).
    /// Converged when `max_i |r_i| <= opts.tolerance`; the returned angles are canonical
    /// (roll, yaw in `[-π, π]`, pitch in `[-π/2, π/2]`). Allocation-free.
    ///
    /// # Errors
    /// [`FkError::NonFinite`] for NaN/infinite input, [`FkError::NoConvergence`] when
    /// `opts.max_iterations` steps do not reach the tolerance (unreachable displacements, a far
    /// guess), [`FkError::Singular`] when the Jacobian cannot be solved, and
    /// [`FkError::BelowBase`] for the non-physical mirror solution.
    pub fn forward_kinematics(
        &self,
        v: &Vector6<f64>,
        guess: &Pose,
        opts: &FkOptions,
    ) -> Result<FkSolution, FkError> {
        if !v.iter().all(|x| x.is_finite()) || !guess.is_finite() {
            return Err(FkError::NonFinite);
        }
        let mut q = guess.to_vector();
        let mut pose = Pose::from_vector(&q);
        let mut r = self.displacements(&pose) - v;
        let mut residual = r.amax();
        for it in 0..=opts.max_iterations {
            if !residual.is_finite() {
                return Err(FkError::Singular {
                    iterations: it,
                    residual,
                });
            }
            if residual <= opts.tolerance {
                let pose = canonical(pose);
                let height = self.z0 + pose.z;
                if height <= 0.0 {
                    return Err(FkError::BelowBase { height });
                }
                return Ok(FkSolution {
                    pose,
                    iterations: it,
                    residual,
                });
            }
            if it == opts.max_iterations {
                break;
            }
            let j = self.jacobian_pose(&pose);
            let step = match j.lu().solve(&r) {
                Some(s) if s.iter().all(|x| x.is_finite()) => s,
                _ => {
                    return Err(FkError::Singular {
                        iterations: it,
                        residual,
                    })
                }
            };
            // Backtracking: take the first t = 2^-k that lowers the residual's 2-norm; if none
            // does (rounding near the solution), take the smallest trial step.
            let norm0 = r.norm();
            let mut t = 1.0;
            for halving in 0..=MAX_HALVINGS {
                let q_trial = q - step * t;
                let pose_trial = Pose::from_vector(&q_trial);
                let r_trial = self.displacements(&pose_trial) - v;
                let n = r_trial.norm();
                if n < norm0 || halving == MAX_HALVINGS {
                    q = q_trial;
                    pose = pose_trial;
                    r = r_trial;
                    break;
                }
                t *= 0.5;
            }
            residual = r.amax();
        }
        Err(FkError::NoConvergence {
            iterations: opts.max_iterations,
            residual,
            tolerance: opts.tolerance,
        })
    }
}
