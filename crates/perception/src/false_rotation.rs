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

/// The false rotation rate of a motion: the largest [`false_rotation_excess`] of the three axes
/// (roll, pitch, yaw), with `w_sim` the platform's body rates and `w_vehicle` the vehicle's. The
/// metric of `washout run` (`false_rate_deg_s`, `max_false_rotation_rate_deg_s`).
pub fn false_rotation_rate(w_sim: &[f64; 3], w_vehicle: &[f64; 3]) -> f64 {
    (0..3)
        .map(|a| false_rotation_excess(w_sim[a], w_vehicle[a]))
        .fold(0.0, f64::max)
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
    fn rate_is_the_largest_axis() {
        let ws = [0.1, -0.3, 0.02];
        let wv = [0.2, -0.1, 0.0];
        // roll 0 (inside [0, 0.2]), pitch 0.2 (beyond -0.1), yaw 0.02 (vehicle still).
        assert!((false_rotation_rate(&ws, &wv) - 0.2).abs() < 1e-15);
        assert_eq!(false_rotation_rate(&[0.0; 3], &wv), 0.0);
    }
}
