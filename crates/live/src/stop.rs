//! The controlled stop: a pose-space return to neutral that the occupant does not feel as a
//! swing.
//!
//! A stop (the end of a drive, `quit`, `park`, a signal) starts wherever the cue left the
//! platform, often tilted by tilt coordination and offset in translation. Washing the legs
//! straight to neutral at the pistons' limits removes several degrees of tilt in a fraction of a
//! second, a rotation far above the tilt-rate perception threshold. [`StopRamp`] instead moves the
//! pose itself back to neutral:
//!
//! * **tilt** (roll and pitch as one vector `θ`): towards zero along a straight line in the
//!   (roll, pitch) plane at a rate of at most `rate` (rad/s), the magnitude of the combined
//!   rate, with an angular acceleration of at most `angular_accel` (rad/s²), braking so that it
//!   arrives at rest without overshoot;
//! * **yaw**: the same on its own axis;
//! * **translation** (x, y, z): each axis towards zero at speed at most `speed` (m/s) and
//!   acceleration at most `accel` (m/s²), the same braking profile.
//!
//! After each step the body rates of the ramp's Euler rates are checked against `rate`: if the
//! combined roll/pitch body rate exceeds it (yaw coupling at a tilted pose), all three angular
//! rates are scaled down together. The ramp starts from the platform's current pose and pose
//! velocity, so it continues the motion without a step; a start rate above `rate` is brought
//! into the limit by the acceleration limit (the rate's magnitude never grows while it is above
//! it). The braking profile is the supervisor's exact discrete-time one
//! ([`washout_rig::supervisor::braking_speed`]), so every axis reaches zero exactly.
//! Nothing allocates.
use nalgebra::{Vector2, Vector3, Vector6};
use washout_kinematics::Pose;
use washout_rig::supervisor::braking_speed;

/// Limits of a [`StopRamp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopLimits {
    /// Largest combined roll/pitch body rate, and largest yaw rate, rad/s.
    pub rate: f64,
    /// Largest angular acceleration, rad/s².
    pub angular_accel: f64,
    /// Largest translational speed per axis, m/s.
    pub speed: f64,
    /// Largest translational acceleration per axis, m/s².
    pub accel: f64,
}

impl StopLimits {
    /// Limits for a tolerated false rotation rate `false_rate` (rad/s, the tilt-rate perception
    /// threshold): 90 % of it as the rate, 3 deg/s² of angular acceleration, 0.1 m/s and
    /// 0.1 m/s² in translation (below the 0.17 m/s² specific-force threshold of the
    /// otoliths).
    pub fn for_false_rate(false_rate: f64) -> StopLimits {
        StopLimits {
            rate: 0.9 * false_rate,
            angular_accel: 3f64.to_radians(),
            speed: 0.1,
            accel: 0.1,
        }
    }
}

/// The pose-space return to neutral (see the module documentation).
#[derive(Debug, Clone)]
pub struct StopRamp {
    limits: StopLimits,
    dt: f64,
    pose: Vector6<f64>,
    rate: Vector6<f64>,
}

/// Below these the ramp snaps to neutral and at rest (rad or m, rad/s or m/s).
const SNAP_POSITION: f64 = 1e-9;
const SNAP_RATE: f64 = 1e-9;

/// One axis towards 0 from `x` at rate `v`: the braking profile's wanted rate, limited by `vmax`
/// and by the acceleration `a` over the tick.
fn axis_step(x: f64, v: f64, vmax: f64, a: f64, dt: f64) -> f64 {
    let want = -x.signum() * braking_speed(x.abs(), a, dt).min(vmax);
    v + (want - v).clamp(-a * dt, a * dt)
}

impl StopRamp {
    /// A ramp with `limits` at tick `dt` (s), at neutral and at rest.
    pub fn new(limits: StopLimits, dt: f64) -> StopRamp {
        StopRamp {
            limits,
            dt,
            pose: Vector6::zeros(),
            rate: Vector6::zeros(),
        }
    }

    /// The limits.
    pub fn limits(&self) -> StopLimits {
        self.limits
    }

    /// Start from `pose` moving at `velocity` (d pose / dt: m/s and Euler rates, rad/s);
    /// non-finite values are taken as 0.
    pub fn start(&mut self, pose: &Pose, velocity: &Vector6<f64>) {
        let p = pose.to_vector();
        for i in 0..6 {
            self.pose[i] = if p[i].is_finite() { p[i] } else { 0.0 };
            self.rate[i] = if velocity[i].is_finite() {
                velocity[i]
            } else {
                0.0
            };
        }
    }

    /// The current pose.
    pub fn pose(&self) -> Pose {
        Pose::from_vector(&self.pose)
    }

    /// The current pose velocity (m/s, Euler rates rad/s).
    pub fn velocity(&self) -> Vector6<f64> {
        self.rate
    }

    /// True at neutral and at rest.
    pub fn done(&self) -> bool {
        self.pose.iter().chain(self.rate.iter()).all(|&x| x == 0.0)
    }

    /// Advance one tick; returns the new pose.
    pub fn step(&mut self) -> Pose {
        let (dt, l) = (self.dt, self.limits);
        for i in 0..3 {
            self.rate[i] = axis_step(self.pose[i], self.rate[i], l.speed, l.accel, dt);
        }
        // Tilt: the (roll, pitch) vector straight towards zero.
        let theta = Vector2::new(self.pose[3], self.pose[4]);
        let omega = Vector2::new(self.rate[3], self.rate[4]);
        let d = theta.norm();
        let want = if d > 0.0 {
            -theta * (braking_speed(d, l.angular_accel, dt).min(l.rate) / d)
        } else {
            Vector2::zeros()
        };
        let mut delta = want - omega;
        let dmax = l.angular_accel * dt;
        if delta.norm() > dmax {
            delta *= dmax / delta.norm();
        }
        let omega = omega + delta;
        self.rate[3] = omega.x;
        self.rate[4] = omega.y;
        self.rate[5] = axis_step(self.pose[5], self.rate[5], l.rate, l.angular_accel, dt);
        // The combined roll/pitch body rate, yaw coupling included.
        let at = Pose::from_vector(&self.pose);
        let euler = Vector3::new(self.rate[3], self.rate[4], self.rate[5]);
        let body = at.body_rate_matrix() * euler;
        let w = body.x.hypot(body.y);
        let before = omega.norm().max(l.rate);
        if w > before && w > 0.0 {
            let s = before / w;
            for i in 3..6 {
                self.rate[i] *= s;
            }
        }
        for i in 0..6 {
            self.pose[i] += self.rate[i] * dt;
        }
        let small = self.pose.iter().all(|x| x.abs() <= SNAP_POSITION)
            && self.rate.iter().all(|x| x.abs() <= SNAP_RATE);
        if small {
            self.pose = Vector6::zeros();
            self.rate = Vector6::zeros();
        }
        Pose::from_vector(&self.pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> StopLimits {
        StopLimits::for_false_rate(3f64.to_radians())
    }

    /// Body rates of the step from `a` to `b` over `dt`, from the rotation matrices
    /// (`R_a^T R_b = exp(ω dt)`), independent of the ramp's Euler-rate arithmetic.
    fn body_rate(a: &Pose, b: &Pose, dt: f64) -> Vector3<f64> {
        let r = a.rotation().transpose() * b.rotation();
        let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
        rot.scaled_axis() / dt
    }

    /// Run to neutral; the largest combined roll/pitch rate, the largest yaw rate, the largest
    /// translational speed and the ticks taken.
    fn run(start: Pose, v: Vector6<f64>) -> (f64, f64, f64, usize) {
        let dt = 0.01;
        let mut ramp = StopRamp::new(limits(), dt);
        ramp.start(&start, &v);
        let mut prev = start;
        let (mut tilt, mut yaw, mut speed) = (0.0f64, 0.0f64, 0.0f64);
        for k in 1..=20_000 {
            let p = ramp.step();
            let w = body_rate(&prev, &p, dt);
            tilt = tilt.max(w.x.hypot(w.y));
            yaw = yaw.max(w.z.abs());
            let dx = (p.offset() - prev.offset()) / dt;
            speed = speed.max(dx.amax());
            prev = p;
            if ramp.done() {
                return (tilt, yaw, speed, k);
            }
        }
        panic!("the ramp did not reach neutral");
    }

    /// A diagonal tilt of 10 deg roll and 10 deg pitch at rest: the combined rate (not each
    /// axis) stays at 2.7 deg/s, so the time is about the distance over the rate,
    /// 14.14 deg / 2.7 deg/s = 5.24 s, plus the acceleration and braking (0.9 s each, half of
    /// it lost each): about 6.1 s.
    #[test]
    fn a_diagonal_tilt_returns_inside_the_combined_rate() {
        let d = 10f64.to_radians();
        let start = Pose {
            roll: d,
            pitch: d,
            ..Pose::default()
        };
        let (tilt, yaw, _, ticks) = run(start, Vector6::zeros());
        assert!(
            tilt <= 2.7f64.to_radians() * (1.0 + 1e-6),
            "{}",
            tilt.to_degrees()
        );
        assert!(tilt >= 2.69f64.to_radians(), "{}", tilt.to_degrees());
        // The body yaw rate of a roll and pitch together, `-sin(roll) pitch'` (no Euler yaw):
        // at most sin(10 deg) 2.7 / √2 = 0.33 deg/s.
        assert!(yaw.to_degrees() < 0.34, "{}", yaw.to_degrees());
        let t = ticks as f64 * 0.01;
        assert!((5.9..=6.4).contains(&t), "{t} s");
    }

    /// Started while tilting away from neutral at 3 deg/s (a cue at its tilt-rate limit): the
    /// rate first turns round within the acceleration limit, never above its start value.
    #[test]
    fn a_moving_start_turns_round_without_a_step() {
        let start = Pose {
            pitch: 15f64.to_radians(),
            x: 0.2,
            yaw: 0.05,
            ..Pose::default()
        };
        let mut v = Vector6::zeros();
        v[4] = 3f64.to_radians();
        v[0] = 0.1;
        let (tilt, yaw, speed, _) = run(start, v);
        assert!(
            tilt <= 3f64.to_radians() * (1.0 + 1e-6),
            "{}",
            tilt.to_degrees()
        );
        assert!(
            yaw <= 2.7f64.to_radians() * (1.0 + 1e-3),
            "{}",
            yaw.to_degrees()
        );
        assert!(speed <= 0.1 + 1e-9, "{speed}");
    }

    /// Yaw coupling at a tilted pose: with roll, pitch and yaw all moving back, the combined
    /// roll/pitch body rate still stays within the limit.
    #[test]
    fn yaw_coupling_is_inside_the_limit() {
        let start = Pose {
            roll: 0.3,
            pitch: -0.3,
            yaw: 0.4,
            ..Pose::default()
        };
        let (tilt, _, _, _) = run(start, Vector6::zeros());
        assert!(tilt <= 2.7f64.to_radians() * 1.001, "{}", tilt.to_degrees());
    }

    /// A pure translation: per-axis speed at most 0.1 m/s; 0.25 m takes 0.25/0.1 + 1 s = 3.5 s.
    #[test]
    fn translation_returns_at_its_speed() {
        let start = Pose {
            y: -0.25,
            ..Pose::default()
        };
        let (tilt, _, speed, ticks) = run(start, Vector6::zeros());
        assert!(tilt < 1e-12);
        assert!(speed <= 0.1 + 1e-9);
        let t = ticks as f64 * 0.01;
        assert!((3.4..=3.6).contains(&t), "{t} s");
    }

    /// Non-finite start values are taken as neutral, never propagated.
    #[test]
    fn a_non_finite_start_is_neutral() {
        let mut ramp = StopRamp::new(limits(), 0.01);
        let start = Pose {
            x: f64::NAN,
            ..Pose::default()
        };
        ramp.start(&start, &Vector6::repeat(f64::INFINITY));
        let p = ramp.step();
        assert!(p.is_finite());
    }
}
