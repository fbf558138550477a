//! The rotational channels' guard: every commanded body rate inside the false-rotation band.
//!
//! The rotational channel `k HP(s)/s` returns the platform to neutral after the vehicle's rate
//! changes, and that return turns against the vehicle: after a yaw rate that stepped from 1.2 to
//! 0.2 rad/s, a yaw gain of 0.1 commands -0.1 rad/s (5.7 deg/s) of yaw while the vehicle still
//! turns the other way, a false rotation well above the 3 deg/s threshold. So each tick the
//! command's body rates are checked against the false-rotation band of the vehicle's rates and
//! the tolerated false rate `r` (the tilt-rate threshold):
//!
//! * The body rates `w_b = E_b(roll, pitch) (roll', pitch', yaw')`
//!   ([`Pose::body_rate_matrix`](washout_kinematics::Pose::body_rate_matrix)) are
//!   `w_x = roll' - sin(pitch) yaw'` and `(w_y, w_z)` = the rotation by `roll` of
//!   `(pitch', cos(pitch) yaw')`. The tilt's rates of the tick are already fixed and the
//!   rotational channels' rates are free, so the body rates the design asks for are clamped into
//!   the band axis by axis and mapped back ([`clamp_body_rates`]): inside the band nothing
//!   changes, outside it every body rate lands on the band's edge, whatever the tilt.
//! * Each channel's angle then follows its design through a [`BandFollower`]: while its rate is
//!   the design's the command *is* the design (angle, rate and acceleration unchanged, bit for
//!   bit); otherwise the angle integrates the commanded rate and its slope, and the channel asks for the
//!   design's rate plus a catch-up `(design angle - angle) / TAU` (at most `r` away from the
//!   design's rate) until it is back on the design. The band always contains `[-r, r]`, so the
//!   angle washes out like the design, only slower.

use washout_perception::false_rotation::{false_rotation_band, project_tilt_rates};

use super::chain::RotationOut;

/// Time constant of the catch-up with the design, s.
const TAU: f64 = 0.2;
/// Angle error below which a follower is back on its design, rad.
const RESYNC: f64 = 1e-9;

/// A rotational channel's angle, following the design except where the band clamps its rate.
#[derive(Debug, Clone)]
pub(crate) struct BandFollower {
    dt: f64,
    /// Tolerated false rate, rad/s: the most the catch-up rate differs from the design's.
    r: f64,
    /// The command's angle when not synced, rad.
    theta: f64,
    /// The last commanded rate, rad/s.
    rate: f64,
    /// The command is the design (angle and rate).
    synced: bool,
}

impl BandFollower {
    pub(crate) fn new(dt: f64, r: f64) -> Self {
        Self {
            dt,
            r,
            theta: 0.0,
            rate: 0.0,
            synced: true,
        }
    }

    /// Start synced with a design whose next output has this angle and rate.
    pub(crate) fn reset(&mut self, angle: f64, rate: f64) {
        self.theta = angle;
        self.rate = rate;
        self.synced = true;
    }

    /// The command's angle this tick, given the design's output `d` of this tick.
    pub(crate) fn angle(&self, d: &RotationOut) -> f64 {
        if self.synced {
            d.angle
        } else {
            self.theta
        }
    }

    /// The rate this channel asks for this tick: the design's, plus the catch-up when it is off
    /// the design.
    pub(crate) fn wanted_rate(&self, d: &RotationOut) -> f64 {
        if self.synced {
            d.rate
        } else {
            let catch_up = ((d.angle - self.theta) / TAU).clamp(-self.r, self.r);
            d.rate + catch_up
        }
    }

    /// Whether the command equals the design.
    #[cfg(test)]
    pub(crate) fn synced(&self) -> bool {
        self.synced
    }

    /// This tick's command for the design output `d` with the rate `q`: the wanted rate, or
    /// (`clamped`) the band's clamp of it.
    pub(crate) fn commit(&mut self, d: &RotationOut, q: f64, clamped: bool) -> RotationOut {
        if self.synced {
            if q == d.rate {
                self.rate = q;
                return *d;
            }
            self.theta = d.angle;
        }
        let dt = self.dt;
        // The rate's slope over the tick: none on the band's edge (it moves with the vehicle's
        // rate, unknown ahead); catching up, the design's plus that of the catch-up
        // `(angle error) / TAU`, whose error shrinks at the catch-up rate (none when the catch-up
        // is saturated at `r`).
        let catch_up = q - d.rate;
        let acc = if clamped {
            0.0
        } else if catch_up.abs() < self.r {
            d.acc - catch_up / TAU
        } else {
            d.acc
        };
        let out = RotationOut {
            angle: self.theta,
            rate: q,
            acc,
        };
        self.theta += (q + 0.5 * acc * dt) * dt;
        self.rate = q;
        // Back on the design when the next angle meets the design's next angle (to second order
        // in the tick).
        let next = d.angle + d.rate * dt + 0.5 * d.acc * dt * dt;
        self.synced = (next - self.theta).abs() < RESYNC;
        out
    }
}

/// The Euler rates `(roll', pitch', yaw')` nearest to `wanted` (at the platform's `roll` and
/// `pitch`, rad) whose body rates lie inside the false-rotation band of the vehicle's rates `w`
/// with the tolerated false rate `r`: roll and pitch **combined** (the body rates `(w_x, w_y)`
/// projected onto the vehicle's rectangle widened by a disc of radius `r`,
/// [`project_tilt_rates`]), yaw on its own axis, then mapped back. Exact inverse of the
/// body-rate matrix (pitch inside ±90 degrees); body rates already inside are returned
/// unchanged up to rounding, so the caller keeps its own values where nothing was clamped.
pub(crate) fn clamp_body_rates(
    roll: f64,
    pitch: f64,
    wanted: [f64; 3],
    w_vehicle: &[f64; 3],
    r: f64,
) -> ([f64; 3], [bool; 3]) {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let [rd, pd, yd] = wanted;
    let w = [
        rd - sp * yd,
        cr * pd + sr * cp * yd,
        -sr * pd + cr * cp * yd,
    ];
    let tilt = project_tilt_rates([w[0], w[1]], [w_vehicle[0], w_vehicle[1]], r);
    let (ylo, yhi) = false_rotation_band(w_vehicle[2], r);
    let c = [tilt[0], tilt[1], w[2].clamp(ylo, yhi)];
    let clamped: [bool; 3] = std::array::from_fn(|i| c[i] != w[i]);
    if !clamped.iter().any(|&b| b) {
        return (wanted, clamped);
    }
    // (pitch', cos(pitch) yaw') = rotation by -roll of (w_y, w_z); roll' = w_x + sin(pitch) yaw'.
    let pitch_rate = cr * c[1] - sr * c[2];
    let yaw_rate = (sr * c[1] + cr * c[2]) / cp;
    let roll_rate = c[0] + sp * yaw_rate;
    ([roll_rate, pitch_rate, yaw_rate], clamped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use washout_kinematics::{Matrix3, Pose, Vector3};

    fn design(angle: f64, rate: f64, acc: f64) -> RotationOut {
        RotationOut { angle, rate, acc }
    }

    /// Without a clamp the command is the design, bit for bit.
    #[test]
    fn an_unclamped_design_passes_unchanged() {
        let mut f = BandFollower::new(0.01, 0.05);
        let d = design(0.1, 0.02, -0.3);
        let q = f.wanted_rate(&d).clamp(-0.05, 0.05);
        let o = f.commit(&d, q, false);
        assert_eq!((o.angle, o.rate, o.acc), (0.1, 0.02, -0.3));
        assert!(f.synced());
    }

    /// A design that returns at 0.2 rad/s against a band of ±0.05 (hand-worked): the command
    /// returns at 0.05 rad/s and its angle integrates that; once the design stops, at 0.08 rad,
    /// the command (at 0.095 rad) catches up at the band's 0.05 rad/s while the error is beyond
    /// `r TAU` = 0.01 rad, then exponentially with `TAU`, and follows the design again.
    #[test]
    fn a_fast_return_is_clamped_integrated_and_caught_up() {
        let dt = 0.01;
        let mut f = BandFollower::new(dt, 0.05);
        let mut a = 0.1;
        for k in 0..10 {
            let d = design(a, -0.2, 0.0);
            let o = f.commit(&d, f.wanted_rate(&d).clamp(-0.05, 0.05), true);
            assert!(!f.synced());
            assert!((o.rate + 0.05).abs() < 1e-15, "tick {k}: {}", o.rate);
            assert!((o.angle - (0.1 - 0.05 * dt * k as f64)).abs() < 1e-15);
            a -= 0.2 * dt;
        }
        let d = design(a, 0.0, 0.0);
        let mut ticks = 0;
        let mut err = f.angle(&d) - a;
        assert!((err - 0.015).abs() < 1e-12, "{err}");
        while !f.synced() {
            let o = f.commit(&d, f.wanted_rate(&d).clamp(-0.05, 0.05), false);
            let e = o.angle - a;
            // Linear while the catch-up is clamped, then a geometric decay by (1 - dt / TAU).
            let expect = if err > 0.05 * TAU { -0.05 } else { -err / TAU };
            assert!(
                (o.rate - expect).abs() < 1e-12,
                "tick {ticks}: {} vs {expect}",
                o.rate
            );
            err = e + (o.rate + 0.5 * o.acc * dt) * dt;
            ticks += 1;
            assert!(ticks < 1000);
        }
        // 10 linear ticks to 0.01 rad, then a decay by 1 - dt/TAU + (dt/TAU)^2/2 per tick (the
        // angle integrates the rate and its slope): ln(0.01 / 1e-9) / (dt/TAU) = 322 more.
        assert!((330..=336).contains(&ticks), "{ticks}");
        let o = f.commit(&d, f.wanted_rate(&d), false);
        assert_eq!((o.angle, o.rate), (a, 0.0));
    }

    fn body(roll: f64, pitch: f64, e: [f64; 3]) -> Vector3<f64> {
        let m: Matrix3<f64> = Pose {
            roll,
            pitch,
            ..Pose::default()
        }
        .body_rate_matrix();
        m * Vector3::new(e[0], e[1], e[2])
    }

    /// Against the pose's body-rate matrix: inside the band nothing changes; outside, the
    /// roll/pitch body rates land on the combined band's edge (their false rotation, the
    /// distance from the vehicle's rectangle, equals `r`) and yaw on its band's edge.
    #[test]
    fn clamped_body_rates_land_on_the_band() {
        let r = 0.05;
        let wv = [0.0, 0.25, -0.2];
        let (roll, pitch) = (0.2, -0.15);
        let inside = [0.01, 0.02, -0.03];
        assert_eq!(clamp_body_rates(roll, pitch, inside, &wv, r).0, inside);
        for wanted in [
            [0.2, 0.0, 0.0],
            [0.0, -0.4, 0.1],
            [0.03, 0.1, -0.9],
            [-1.0, 1.0, 1.0],
            [0.04, -0.04, 0.0],
        ] {
            let w0 = body(roll, pitch, wanted);
            let (e, clamped) = clamp_body_rates(roll, pitch, wanted, &wv, r);
            let w = body(roll, pitch, e);
            // Independent expectation: the excess over the rectangle, per axis.
            let ex = |a: usize, x: f64| {
                let (lo, hi) = (wv[a].min(0.0), wv[a].max(0.0));
                (x - hi).max(lo - x).max(0.0)
            };
            let before = ex(0, w0[0]).hypot(ex(1, w0[1]));
            let after = ex(0, w[0]).hypot(ex(1, w[1]));
            if before > r {
                assert!((after - r).abs() < 1e-12, "{wanted:?}: {after}");
                assert!(clamped[0] || clamped[1]);
            } else {
                assert!((w[0] - w0[0]).abs() < 1e-12 && (w[1] - w0[1]).abs() < 1e-12);
            }
            let yaw = w0[2].clamp(wv[2].min(0.0) - r, wv[2].max(0.0) + r);
            assert!(
                (w[2] - yaw).abs() < 1e-12,
                "{wanted:?}: yaw {} vs {yaw}",
                w[2]
            );
            assert_eq!(clamped[2], w0[2] != yaw);
        }
        // The diagonal case by hand: (0.04, -0.04) against a still vehicle has magnitude 0.0566,
        // more than r: it is scaled along itself to r, each axis 0.0354 (per axis it was inside).
        let w = body(
            0.0,
            0.0,
            clamp_body_rates(0.0, 0.0, [0.04, -0.04, 0.0], &[0.0; 3], r).0,
        );
        let k = r / 2f64.sqrt();
        assert!(
            (w[0] - k).abs() < 1e-12 && (w[1] + k).abs() < 1e-12,
            "{w:?}"
        );
    }
}
