use nalgebra::Vector6;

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
}

impl Platform {
    /// Forward kinematics: the pose whose piston displacements (eq. 6) equal `v`, by Newton
    /// iteration on `v(pose) - v = 0` with the analytic [`Platform::jacobian_pose`], started from
    /// `guess` (use the previous pose in a loop).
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
        let mut residual = f64::INFINITY;
        for it in 0..=opts.max_iterations {
            let pose = Pose::from_vector(&q);
            let r = self.displacements(&pose) - v;
            residual = r.amax();
            if !residual.is_finite() {
                return Err(FkError::NonFinite);
            }
            if residual <= opts.tolerance {
                return Ok(FkSolution { pose, iterations: it, residual });
            }
            if it == opts.max_iterations {
                break;
            }
            let j = self.jacobian_pose(&pose);
            let Some(step) = j.lu().solve(&r) else {
                return Err(FkError::Singular { iterations: it, residual });
            };
            q -= step;
        }
        Err(FkError::NoConvergence {
            iterations: opts.max_iterations,
            residual,
            tolerance: opts.tolerance,
        })
    }
}
