use std::fmt;

use crate::{Platform, Pose, LEGS};

/// What a [`Violation`] concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViolationKind {
    /// Piston displacement of leg `0..6` (reported 1-based) outside the stroke.
    Leg(usize),
    /// Pose coordinate `0..6` (x, y, z, roll, pitch, yaw) outside its limit.
    Axis(usize),
}

/// One limit exceeded by a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Leg or axis.
    pub kind: ViolationKind,
    /// The value reached (m, or rad for angles).
    pub value: f64,
    /// The limit crossed (m or rad).
    pub limit: f64,
    /// How far beyond it (positive, m or rad).
    pub excess: f64,
}

const AXES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let side = if self.value.is_nan() {
            "not a number, so outside"
        } else if self.value > self.limit {
            "above"
        } else {
            "below"
        };
        match self.kind {
            ViolationKind::Leg(i) => write!(
                f,
                "leg {} displacement {:.4} m is {side} the stroke limit {:.4} m by {:.4} m",
                i + 1,
                self.value,
                self.limit,
                self.excess
            ),
            ViolationKind::Axis(k) if k >= 3 => write!(
                f,
                "{} {:.3} deg is {side} its limit {:.3} deg by {:.3} deg",
                AXES[k],
                self.value.to_degrees(),
                self.limit.to_degrees(),
                self.excess.to_degrees()
            ),
            ViolationKind::Axis(k) => write!(
                f,
                "{} {:.4} m is {side} its limit {:.4} m by {:.4} m",
                AXES[k], self.value, self.limit, self.excess
            ),
        }
    }
}

/// Which limits a pose breaks. Allocation-free: at most 6 leg and 6 axis violations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceReport {
    violations: [Option<Violation>; 2 * LEGS],
    /// Piston displacements of the pose (eq. 6), m.
    pub displacements: nalgebra::Vector6<f64>,
}

impl WorkspaceReport {
    /// True when no limit is exceeded.
    pub fn is_ok(&self) -> bool {
        self.violations.iter().all(Option::is_none)
    }

    /// The exceeded limits, legs first.
    pub fn violations(&self) -> impl Iterator<Item = &Violation> {
        self.violations.iter().flatten()
    }

    /// Legs outside their stroke.
    pub fn leg_violations(&self) -> impl Iterator<Item = &Violation> {
        self.violations()
            .filter(|v| matches!(v.kind, ViolationKind::Leg(_)))
    }
}

impl fmt::Display for WorkspaceReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_ok() {
            return write!(f, "inside the workspace");
        }
        for (n, v) in self.violations().enumerate() {
            if n > 0 {
                write!(f, "; ")?;
            }
            write!(f, "{v}")?;
        }
        Ok(())
    }
}

fn check(kind: ViolationKind, value: f64, lo: f64, hi: f64) -> Option<Violation> {
    if value > hi {
        Some(Violation {
            kind,
            value,
            limit: hi,
            excess: value - hi,
        })
    } else if value < lo {
        Some(Violation {
            kind,
            value,
            limit: lo,
            excess: lo - value,
        })
    } else if value.is_nan() {
        Some(Violation {
            kind,
            value,
            limit: hi,
            excess: f64::NAN,
        })
    } else {
        None
    }
}

impl Platform {
    /// Check a pose against the stroke limits (by the true inverse kinematics) and the per-axis
    /// pose limits.
    pub fn check_workspace(&self, pose: &Pose) -> WorkspaceReport {
        let d = self.displacements(pose);
        let mut violations = [None; 2 * LEGS];
        for i in 0..LEGS {
            violations[i] = check(
                ViolationKind::Leg(i),
                d[i],
                self.stroke_min,
                self.stroke_max,
            );
        }
        let q = pose.to_array();
        let lo = self.pose_limits.min.to_array();
        let hi = self.pose_limits.max.to_array();
        for k in 0..6 {
            violations[LEGS + k] = check(ViolationKind::Axis(k), q[k], lo[k], hi[k]);
        }
        WorkspaceReport {
            violations,
            displacements: d,
        }
    }
}
