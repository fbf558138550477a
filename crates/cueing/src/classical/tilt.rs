//! Second-order rate and acceleration limiter for the tilt coordination.

/// Moves an angle toward a target with its rate never above `rate_max` and its acceleration never
/// above `accel_max`, without overshooting a fixed target.
///
/// Each tick of length `dt` applies a constant acceleration `alpha` (`|alpha| <= accel_max`), so
/// the rate is piecewise linear and the angle piecewise quadratic:
/// `omega+ = omega + alpha dt`, `theta+ = theta + (omega + omega+) dt / 2`.
///
/// The next rate is the largest (toward the target) that keeps the braking-distance rule: from
/// `omega+`, braking at full deceleration `h = accel_max dt` per tick must still stop at or
/// before the target. With `e` the remaining angle and all quantities taken in the target's
/// direction, the displacement of braking from `u > 0`, `u` in `(m h, (m + 1) h]`, is exactly
/// `D(u) = dt ((m + 1/2) u - h m (m + 1) / 2)` (the discrete form of `u^2 / (2 accel_max)`), and
/// `omega+` solves `(omega + omega+) dt / 2 + D(omega+) = e`, clamped to
/// `[max(omega - h, -rate_max), min(omega + h, rate_max)]`. A fixed target is reached exactly,
/// with zero rate, and never passed; if the target jumps so close that stopping is impossible,
/// the limiter brakes at full deceleration.
///
/// ```
/// use washout_cueing::classical::TiltLimiter;
/// let deg = std::f64::consts::PI / 180.0;
/// let mut lim = TiltLimiter::new(3.0 * deg, 5.0 * deg, 0.01).unwrap();
/// for _ in 0..400 {
///     let s = lim.step(5.0 * deg);
///     assert!(s.rate.abs() <= 3.0 * deg);
/// }
/// assert!((lim.angle() - 5.0 * deg).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct TiltLimiter {
    /// The configured rate limit.
    nominal_rate_max: f64,
    /// The rate limit of the next tick (at most the configured one, see [`TiltLimiter::set_rate_max`]).
    rate_max: f64,
    accel_max: f64,
    dt: f64,
    theta: f64,
    omega: f64,
}

/// The limiter's output at one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TiltSample {
    /// Angle at the start of the tick, rad.
    pub angle: f64,
    /// Rate at the start of the tick, rad/s.
    pub rate: f64,
    /// Acceleration held during the tick, rad/s^2.
    pub accel: f64,
}

impl TiltLimiter {
    /// A limiter at rest at zero. Returns `None` unless `rate_max`, `accel_max` and `dt` are
    /// positive and finite.
    pub fn new(rate_max: f64, accel_max: f64, dt: f64) -> Option<Self> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        (ok(rate_max) && ok(accel_max) && ok(dt)).then_some(Self {
            nominal_rate_max: rate_max,
            rate_max,
            accel_max,
            dt,
            theta: 0.0,
            omega: 0.0,
        })
    }

    /// Current angle, rad.
    pub fn angle(&self) -> f64 {
        self.theta
    }

    /// Current rate, rad/s.
    pub fn rate(&self) -> f64 {
        self.omega
    }

    /// Lower the rate limit of the following ticks to `rate_max` (clamped to between half and all
    /// of the configured limit; the configured limit again with `f64::INFINITY`). When the rate
    /// is above the new limit it is brought to it at once, faster than the acceleration limit if
    /// need be: the rate limit is the one that is never exceeded.
    pub fn set_rate_max(&mut self, rate_max: f64) {
        let nominal = self.nominal_rate_max;
        self.rate_max = if rate_max.is_nan() {
            nominal
        } else {
            rate_max.clamp(0.5 * nominal, nominal)
        };
    }

    /// Restart at `angle` with `rate` (clamped to the rate limit, which is never exceeded).
    pub fn reset(&mut self, angle: f64, rate: f64) {
        self.theta = angle;
        self.omega = rate.clamp(-self.rate_max, self.rate_max);
    }

    /// One tick toward `target`: returns the angle and rate now and the acceleration chosen for
    /// this tick, then advances. No allocation.
    pub fn step(&mut self, target: f64) -> TiltSample {
        let next = self.next_rate(target);
        self.advance(next)
    }

    /// The rate [`TiltLimiter::step`] would choose for the next tick toward `target`, without
    /// advancing.
    pub fn next_rate(&self, target: f64) -> f64 {
        let dt = self.dt;
        let h = self.accel_max * dt;
        let e_signed = target - self.theta;
        let s = if e_signed < 0.0 { -1.0 } else { 1.0 };
        let e = s * e_signed;
        let w = s * self.omega;
        let hi = (w + h).min(self.rate_max);
        let lo = (w - h).max(-self.rate_max).min(hi);
        let u = braking_rate(e, w, dt, h).clamp(lo, hi);
        (s * u).clamp(-self.rate_max, self.rate_max)
    }

    /// The largest rate change of one tick, `accel_max dt`, rad/s.
    pub fn rate_step(&self) -> f64 {
        self.accel_max * self.dt
    }

    /// Advance one tick to the rate `next` (clamped to the rate limit; the caller keeps it
    /// within [`TiltLimiter::rate_step`] of the current rate); returns the angle and rate now
    /// and the acceleration of the tick. A rate below [`TiltLimiter::next_rate`]'s (toward the
    /// target) never overshoots a fixed target: it only brakes earlier.
    pub fn advance(&mut self, next: f64) -> TiltSample {
        let dt = self.dt;
        let next = next.clamp(-self.rate_max, self.rate_max);
        let out = TiltSample {
            angle: self.theta,
            rate: self.omega,
            accel: (next - self.omega) / dt,
        };
        self.theta += 0.5 * (self.omega + next) * dt;
        self.omega = next;
        out
    }
}

/// The rate `u` after this tick such that the displacement of this tick plus the full-braking
/// distance from `u` equals the remaining angle `e >= 0` (current rate `w`, all toward the
/// target): `Phi(u) = (w + u) dt / 2 + D(u) = e`, `Phi` increasing.
fn braking_rate(e: f64, w: f64, dt: f64, h: f64) -> f64 {
    // For u <= 0 there is no braking distance: (w + u) dt / 2 = e.
    let r = 2.0 * e / dt - w;
    if r <= 0.0 {
        return r;
    }
    // Phi(j h) = dt/2 (w + h j (j + 1)): the smallest j >= 1 with Phi(j h) >= e bounds the segment
    // (m h, (m + 1) h], m = j - 1, on which Phi is linear.
    let j_est = ((-1.0 + (1.0 + 4.0 * r / h).sqrt()) / 2.0).ceil().max(1.0);
    let mut m = j_est - 1.0;
    // Guard against rounding at the segment ends.
    for _ in 0..4 {
        if m > 0.0 && h * m * (m + 1.0) >= r {
            m -= 1.0;
        } else if h * (m + 1.0) * (m + 2.0) < r {
            m += 1.0;
        } else {
            break;
        }
    }
    0.5 * r / (m + 1.0) + 0.5 * h * m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The braking distance from u by simulation of full braking (independent of the formula).
    fn braking_distance(u: f64, dt: f64, h: f64) -> f64 {
        let mut v = u;
        let mut d = 0.0;
        while v > 0.0 {
            let n = (v - h).max(0.0);
            d += 0.5 * (v + n) * dt;
            v = n;
        }
        d
    }

    #[test]
    fn braking_rate_solves_phi() {
        let dt = 0.01;
        let h = 0.087 * dt;
        for &(e, w) in &[
            (0.1, 0.0),
            (0.01, 0.02),
            (1e-4, 0.0),
            (0.05, -0.03),
            (0.3, 0.05),
        ] {
            let u = braking_rate(e, w, dt, h);
            let phi = 0.5 * (w + u) * dt + braking_distance(u, dt, h);
            assert!((phi - e).abs() < 1e-12, "e {e} w {w} u {u} phi {phi}");
        }
    }

    #[test]
    fn reaches_fixed_target_exactly_without_overshoot() {
        let deg = std::f64::consts::PI / 180.0;
        let mut lim = TiltLimiter::new(3.0 * deg, 5.0 * deg, 0.01).unwrap();
        let target = 5.0 * deg;
        let mut prev = 0.0;
        for _ in 0..500 {
            lim.step(target);
            assert!(lim.angle() <= target + 1e-12);
            assert!(lim.angle() >= prev - 1e-15, "monotone");
            prev = lim.angle();
        }
        assert!((lim.angle() - target).abs() < 1e-12);
        assert!(lim.rate().abs() < 1e-12);
    }
}
