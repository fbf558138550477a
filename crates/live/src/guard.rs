//! The pose guard: an infeasible or failed command is answered by the nearest feasible pose,
//! reached at band-respecting rates, never by a jump towards neutral.
//!
//! The supervisor limits each leg on its own; handed a pose whose legs lie beyond the stroke it
//! would clamp some legs and move others, a rotation the command never asked for. So before the
//! supervisor, the live pipeline passes every command through a [`PoseGuard`]:
//!
//! * a finite command whose legs (true inverse kinematics) lie inside the stroke, while the
//!   guard is not catching up, passes **unchanged** (bit for bit): the cueing algorithms keep the
//!   false-rotation band themselves;
//! * otherwise the target is the command if it is feasible, else the feasible point nearest to
//!   it on the straight line from the last guarded pose `g` (bisection on the fraction, 30
//!   steps); a non-finite command or a failed step holds `g`;
//! * the step from `g` towards the target is limited so that the combined roll/pitch body rate
//!   and the yaw rate stay at most `rate` (rad/s) and the translation at most `speed` (m/s) per
//!   axis; the step is shortened further (bisection) if its end would leave the stroke;
//! * the guard keeps catching up until a step reaches the command itself; from then on commands
//!   pass unchanged again.
//!
//! Nothing allocates.
use nalgebra::Vector6;
use washout_kinematics::{Platform, Pose};

/// Bisection steps for the feasible fraction of a step.
const BISECTIONS: usize = 30;

/// What the guard did with one command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guarded {
    /// The command passed unchanged.
    Passed,
    /// The command was limited (infeasible, non-finite, or caught up with at limited rates).
    Limited,
}

/// The pose guard (see the module documentation).
#[derive(Debug, Clone)]
pub struct PoseGuard {
    platform: Platform,
    dt: f64,
    lo: f64,
    hi: f64,
    rate: f64,
    speed: f64,
    pose: Vector6<f64>,
    catching_up: bool,
    limited_ticks: u64,
}

impl PoseGuard {
    /// A guard for `platform` at tick `dt`, the legs kept inside `[lo, hi]` (m), catching up at
    /// most at `rate` (rad/s, combined roll/pitch and yaw) and `speed` (m/s per axis).
    pub fn new(platform: &Platform, dt: f64, lo: f64, hi: f64, rate: f64, speed: f64) -> Self {
        PoseGuard {
            platform: platform.clone(),
            dt,
            lo,
            hi,
            rate,
            speed,
            pose: Vector6::zeros(),
            catching_up: false,
            limited_ticks: 0,
        }
    }

    /// Restart at `pose` (passing commands unchanged from there).
    pub fn reset(&mut self, pose: &Pose) {
        self.pose = pose.to_vector();
        self.catching_up = false;
    }

    /// The last guarded pose.
    pub fn pose(&self) -> Pose {
        Pose::from_vector(&self.pose)
    }

    /// Ticks on which a command was limited.
    pub fn limited_ticks(&self) -> u64 {
        self.limited_ticks
    }

    /// True while the guard is catching up with the command.
    pub fn catching_up(&self) -> bool {
        self.catching_up
    }

    /// True when every leg of `q` lies inside the stroke.
    fn feasible(&self, q: &Vector6<f64>) -> bool {
        let d = self.platform.displacements(&Pose::from_vector(q));
        d.iter().all(|&x| x >= self.lo && x <= self.hi)
    }

    /// The point `from + s (to - from)` with the largest `s` in [0, 1] found feasible by
    /// bisection (`from` feasible).
    fn feasible_towards(&self, from: &Vector6<f64>, to: &Vector6<f64>) -> Vector6<f64> {
        if self.feasible(to) {
            return *to;
        }
        let (mut ok, mut bad) = (0.0, 1.0);
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (ok + bad);
            if self.feasible(&(from + (to - from) * mid)) {
                ok = mid;
            } else {
                bad = mid;
            }
        }
        from + (to - from) * ok
    }

    /// The fraction of the step `delta` from `at` allowed by the rate limits.
    fn rate_fraction(&self, at: &Vector6<f64>, delta: &Vector6<f64>) -> f64 {
        let dt = self.dt;
        let pose = Pose::from_vector(at);
        let e = nalgebra::Vector3::new(delta[3], delta[4], delta[5]) / dt;
        let w = pose.body_rate_matrix() * e;
        let mut s: f64 = 1.0;
        let tilt = w.x.hypot(w.y);
        if tilt > self.rate {
            s = s.min(self.rate / tilt);
        }
        if w.z.abs() > self.rate {
            s = s.min(self.rate / w.z.abs());
        }
        for i in 0..3 {
            let v = delta[i].abs() / dt;
            if v > self.speed {
                s = s.min(self.speed / v);
            }
        }
        s
    }

    /// Guard one command pose (`None`: the algorithm failed this tick; hold).
    pub fn update(&mut self, command: Option<&Pose>) -> (Pose, Guarded) {
        let c = match command {
            Some(c) if c.is_finite() => c.to_vector(),
            _ => {
                self.catching_up = true;
                self.limited_ticks += 1;
                return (Pose::from_vector(&self.pose), Guarded::Limited);
            }
        };
        let feasible = self.feasible(&c);
        if feasible && !self.catching_up {
            self.pose = c;
            return (Pose::from_vector(&c), Guarded::Passed);
        }
        let g = self.pose;
        let target = if feasible {
            c
        } else {
            self.feasible_towards(&g, &c)
        };
        let delta = target - g;
        let s = self.rate_fraction(&g, &delta);
        let next = if s >= 1.0 {
            target
        } else {
            self.feasible_towards(&g, &(g + delta * s))
        };
        self.pose = next;
        // Caught up once a whole step reached the (feasible) command itself.
        self.catching_up = !(feasible && s >= 1.0);
        self.limited_ticks += 1;
        (Pose::from_vector(&next), Guarded::Limited)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard() -> PoseGuard {
        let p = Platform::default_ifv();
        let (lo, hi) = (p.stroke_min + 0.005, p.stroke_max - 0.005);
        PoseGuard::new(&p, 0.01, lo, hi, 2.7f64.to_radians(), 0.5)
    }

    /// A feasible command passes bit for bit.
    #[test]
    fn a_feasible_command_passes_unchanged() {
        let mut g = guard();
        let c = Pose {
            x: 0.05,
            pitch: 0.04,
            ..Pose::default()
        };
        let (out, how) = g.update(Some(&c));
        assert_eq!(how, Guarded::Passed);
        assert_eq!(out, c);
    }

    /// A command far beyond the stroke (60 deg of pitch) from a feasible 10 deg pose: the output
    /// stays inside the stroke and moves towards the command at no more than the rate limit,
    /// never back towards neutral; once the command is feasible again the guard catches up and
    /// then passes it unchanged.
    #[test]
    fn an_infeasible_command_is_approached_at_the_rate_limit() {
        let mut g = guard();
        let start = Pose {
            pitch: 10f64.to_radians(),
            ..Pose::default()
        };
        assert_eq!(g.update(Some(&start)).1, Guarded::Passed);
        let far = Pose {
            pitch: 60f64.to_radians(),
            ..Pose::default()
        };
        let p = Platform::default_ifv();
        let mut last = start.pitch;
        for _ in 0..2000 {
            let (out, how) = g.update(Some(&far));
            assert_eq!(how, Guarded::Limited);
            let d = p.displacements(&out);
            assert!(d.iter().all(|&x| x >= g.lo - 1e-12 && x <= g.hi + 1e-12));
            let rate = (out.pitch - last) / 0.01;
            assert!(rate >= -1e-12, "moved back towards neutral: {rate}");
            assert!(
                rate <= 2.7f64.to_radians() * (1.0 + 1e-9),
                "{}",
                rate.to_degrees()
            );
            last = out.pitch;
        }
        // At the edge of the stroke, above the start.
        assert!(
            last > start.pitch + 1f64.to_radians(),
            "{}",
            last.to_degrees()
        );
        // The command comes back to the start: caught up at the rate limit, then passed.
        let mut passed_after = None;
        for k in 0..5000 {
            let (out, how) = g.update(Some(&start));
            let rate = (out.pitch - last) / 0.01;
            assert!(rate.abs() <= 2.7f64.to_radians() * (1.0 + 1e-9));
            last = out.pitch;
            if how == Guarded::Passed {
                passed_after = Some(k);
                break;
            }
        }
        let k = passed_after.expect("never caught up");
        assert!(k > 10, "{k}");
    }

    /// A failed step and a NaN command hold the last pose.
    #[test]
    fn failures_hold_the_last_pose() {
        let mut g = guard();
        let c = Pose {
            y: 0.1,
            roll: -0.1,
            ..Pose::default()
        };
        g.update(Some(&c));
        assert_eq!(g.update(None).0, c);
        let nan = Pose {
            x: f64::NAN,
            ..Pose::default()
        };
        assert_eq!(g.update(Some(&nan)).0, c);
        assert!(g.catching_up());
    }
}
