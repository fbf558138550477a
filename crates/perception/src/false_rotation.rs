//! False rotation: the part of the platform's rotation rate that the vehicle does not have.
//!
//! A platform rotating about an axis with the vehicle, in the same direction and no faster, gives
//! no false cue: the driver feels less rotation than the vehicle makes, never a wrong one. So on
//! each axis the platform's body rate `w_sim` is free of false rotation while it lies between 0
//! and the vehicle's own rate `w` about the same axis, the interval `[min(0, w), max(0, w)]`, and
//! a tolerated false rate `r` (the tilt-rate perception threshold, 3 deg/s by default) widens it
//! to the **false-rotation band**
//!
//! `[min(0, w) - r, max(0, w) + r]`.
//!
//! Roll and pitch count together: their false rotations form a vector whose magnitude (the
//! distance of the platform's `(w_x, w_y)` from the rectangle of the vehicle's rates) must stay
//! within `r` ([`false_rotation_rate`], [`project_tilt_rates`]); yaw on its own.
//!
//! This is the one definition of the band: the metric of `washout run`
//! (`max_false_rotation_rate_deg_s`, [`false_rotation_rate`]), the MPC's hard constraint and its
//! fallback, and the rate interval of the clairvoyant bound all call these functions, so the
//! metric and the constraints cannot drift apart. Rates in rad/s (any consistent unit works).

/// The false-rotation band `[min(0, w) - r, max(0, w) + r]` of one axis, as `(lo, hi)`: the
/// platform rates about that axis that stay within the tolerated false rate `r` (≥ 0) of the
/// interval between 0 and the vehicle's rate `w_vehicle`.
pub fn false_rotation_band(w_vehicle: f64, r: f64) -> (f64, f64) {
    (w_vehicle.min(0.0) - r, w_vehicle.max(0.0) + r)
}

/// The false rotation of one axis: how far the platform's rate `w_sim` lies outside the interval
/// `[min(0, w), max(0, w)]` (the band with `r = 0`), ≥ 0. It is 0 for a platform rotating with
/// the vehicle, no faster, and equals `|w_sim|` for a platform rotating while the vehicle does
/// not.
pub fn false_rotation_excess(w_sim: f64, w_vehicle: f64) -> f64 {
    let (lo, hi) = false_rotation_band(w_vehicle, 0.0);
    (w_sim - hi).max(lo - w_sim).max(0.0)
}

/// The false rotation rate of a motion, with `w_sim` the platform's body rates and `w_vehicle`
/// the vehicle's: the larger of the **combined** roll/pitch false rotation
/// `hypot(e_roll, e_pitch)` and the yaw one `e_yaw` (each `e` a [`false_rotation_excess`]).
/// The canals sense the angular velocity as a vector, so a tilt about a diagonal axis is felt
/// by its magnitude, not axis by axis: 3 deg/s of roll and 3 deg/s of pitch together are
/// 4.24 deg/s. The roll/pitch pair is the distance of `(w_x, w_y)` from the rectangle
/// `[min(0, w_x), max(0, w_x)] x [min(0, w_y), max(0, w_y)]` of the vehicle's rates. The metric
/// of `washout run` (`false_rate_deg_s`, `max_false_rotation_rate_deg_s`).
pub fn false_rotation_rate(w_sim: &[f64; 3], w_vehicle: &[f64; 3]) -> f64 {
    let e: [f64; 3] = std::array::from_fn(|a| false_rotation_excess(w_sim[a], w_vehicle[a]));
    e[0].hypot(e[1]).max(e[2])
}

/// The roll/pitch body rates nearest to `(w_x, w_y)` whose combined false rotation
/// ([`false_rotation_rate`]'s roll/pitch part) is at most `r` against the vehicle's rates
/// `(v_x, v_y)`: the Euclidean projection onto the rectangle of the vehicle's rates widened by a
/// disc of radius `r`. Rates already inside are returned unchanged (bit for bit).
pub fn project_tilt_rates(w: [f64; 2], v: [f64; 2], r: f64) -> [f64; 2] {
    let p: [f64; 2] = std::array::from_fn(|a| {
        let (lo, hi) = false_rotation_band(v[a], 0.0);
        w[a].clamp(lo, hi)
    });
    let e = [w[0] - p[0], w[1] - p[1]];
    let d = e[0].hypot(e[1]);
    if d <= r {
        return w;
    }
    let s = r / d;
    [p[0] + e[0] * s, p[1] + e[1] * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_by_hand() {
        // Vehicle at rest: symmetric ±r.
        assert_eq!(false_rotation_band(0.0, 0.05), (-0.05, 0.05));
        // Vehicle rolling at +0.2: from -r up to w + r.
        assert_eq!(false_rotation_band(0.2, 0.05), (-0.05, 0.25));
        // Negative rate: from w - r up to +r.
        assert_eq!(false_rotation_band(-0.2, 0.05), (-0.25, 0.05));
        // No tolerance: the interval between 0 and w.
        assert_eq!(false_rotation_band(0.3, 0.0), (0.0, 0.3));
    }

    #[test]
    fn excess_by_hand() {
        // Inside [0, w]: no false rotation.
        assert_eq!(false_rotation_excess(0.1, 0.2), 0.0);
        assert_eq!(false_rotation_excess(0.2, 0.2), 0.0);
        assert_eq!(false_rotation_excess(0.0, 0.2), 0.0);
        // Faster than the vehicle: the excess over w.
        assert!((false_rotation_excess(0.5, 0.2) - 0.3).abs() < 1e-15);
        // Opposite direction: the whole rate.
        assert_eq!(false_rotation_excess(-0.1, 0.2), 0.1);
        // Vehicle still: |w_sim|.
        assert_eq!(false_rotation_excess(-0.07, 0.0), 0.07);
        assert_eq!(false_rotation_excess(0.07, 0.0), 0.07);
        // Negative vehicle rate: [w, 0].
        assert_eq!(false_rotation_excess(-0.1, -0.2), 0.0);
        assert!((false_rotation_excess(-0.3, -0.2) - 0.1).abs() < 1e-15);
        assert_eq!(false_rotation_excess(0.04, -0.2), 0.04);
    }

    #[test]
    fn band_and_excess_agree() {
        // A rate is inside the band of tolerance r exactly when its excess is at most r.
        let r = 0.05;
        for w in [-0.3, -0.01, 0.0, 0.02, 0.4] {
            let (lo, hi) = false_rotation_band(w, r);
            for k in -100..=100 {
                let ws = k as f64 * 0.007;
                let inside = lo <= ws && ws <= hi;
                assert_eq!(
                    inside,
                    false_rotation_excess(ws, w) <= r,
                    "w {w}, w_sim {ws}"
                );
            }
        }
    }

    #[test]
    fn rate_is_the_combined_tilt_or_the_yaw() {
        let ws = [0.1, -0.3, 0.02];
        let wv = [0.2, -0.1, 0.0];
        // roll 0 (inside [0, 0.2]), pitch 0.2 (beyond -0.1), yaw 0.02 (vehicle still).
        assert!((false_rotation_rate(&ws, &wv) - 0.2).abs() < 1e-15);
        assert_eq!(false_rotation_rate(&[0.0; 3], &wv), 0.0);
        // A diagonal tilt with the vehicle still: 3 and 4 make 5 (not the larger axis, 4).
        assert!((false_rotation_rate(&[0.03, -0.04, 0.0], &[0.0; 3]) - 0.05).abs() < 1e-15);
        // Yaw wins when it is the larger.
        assert!((false_rotation_rate(&[0.03, 0.04, 0.06], &[0.0; 3]) - 0.06).abs() < 1e-15);
        // Roll beyond the vehicle's 0.2 by 0.06, pitch opposite to the vehicle's by 0.08: 0.1.
        let r = false_rotation_rate(&[0.26, 0.08, 0.0], &[0.2, -0.1, 0.0]);
        assert!((r - 0.1).abs() < 1e-15, "{r}");
    }

    #[test]
    fn projected_tilt_rates_by_hand() {
        // Inside: unchanged.
        assert_eq!(
            project_tilt_rates([0.01, 0.02], [0.0, 0.0], 0.05),
            [0.01, 0.02]
        );
        // Vehicle still, (0.06, 0.08) has magnitude 0.1: scaled to r = 0.05 along itself.
        let p = project_tilt_rates([0.06, 0.08], [0.0, 0.0], 0.05);
        assert!(
            (p[0] - 0.03).abs() < 1e-15 && (p[1] - 0.04).abs() < 1e-15,
            "{p:?}"
        );
        // Vehicle rolling at 0.2: the roll rate up to 0.2 is free, only the excess is scaled.
        // (0.26, 0.08): rectangle point (0.2, 0), excess (0.06, 0.08), scaled to (0.03, 0.04).
        let p = project_tilt_rates([0.26, 0.08], [0.2, 0.0], 0.05);
        assert!(
            (p[0] - 0.23).abs() < 1e-15 && (p[1] - 0.04).abs() < 1e-15,
            "{p:?}"
        );
        // The result lies on the boundary: its combined false rotation is r.
        let fr = false_rotation_rate(&[p[0], p[1], 0.0], &[0.2, 0.0, 0.0]);
        assert!((fr - 0.05).abs() < 1e-15, "{fr}");
    }
}
