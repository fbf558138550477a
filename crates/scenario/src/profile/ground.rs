//! Uneven ground: `kind = "rough_ground"` (band-limited random road) and `kind = "bump"`.
//!
//! The hull is modelled by its vertical displacement at the front and rear axle (track
//! contact) lines and on the left and right side. With wheelbase `L`, track width `W` and speed
//! `v`, the rear sees the front's input `d = L / v` later; heave is the mean, pitch
//! `theta = (z_rear - z_front) / L` (rear up = nose down = positive) and roll
//! `phi = (z_left - z_right) / W` (left up = right side lowered = positive). Accelerations and
//! rates are the exact time derivatives of these displacements.
//!
//! # `rough_ground`
//! * `rms` (m/s^2): RMS of the heave acceleration over the full-amplitude part of the window.
//! * `band_hz = [lo, hi]` (default `[1, 5]`), `tones` (default 64), `seed` (default 1): the
//!   common (left-right mean) road input is a sum of `tones` sines in acceleration with equal
//!   amplitudes, one frequency drawn uniformly in each of `tones` equal sub-bands of the band and
//!   uniformly random phases (SplitMix64 generator seeded by `seed`: deterministic). The
//!   displacement of a tone `sin(w t + p)` is `-sin(w t + p) / w^2`.
//! * `start_s` (default 0), `end_s` (default: the scenario end), `fade_s` (default 1): the
//!   stretch of rough ground, the displacement faded in and out by a smoothstep.
//! * Optional `wheelbase` (m) with `speed` (m/s) or `speed_kmh`: front/rear input and pitch.
//! * Optional `track_width` (m) and `roll_ratio` (default 0.3): an independent left-right
//!   differential input (same construction, its own random draws) whose acceleration RMS is
//!   `roll_ratio` times the common one, giving roll.
//!
//! The whole component is scaled so that the heave acceleration RMS equals `rms` exactly.
//!
//! # `bump`
//! A single bump (positive `height`, m) or pothole (negative) passed by the front at `at_s`
//! over `duration_s`: `z(tau) = height sin^4(pi tau / duration_s)` for `0 <= tau <= duration_s`
//! (displacement, velocity and acceleration continuous; peak acceleration
//! `4 pi^2 |height| / duration_s^2`). Optional `wheelbase` with `speed`/`speed_kmh` as above adds
//! the rear's passage and pitch.

use std::f64::consts::PI;

use serde::Deserialize;

use super::{in_range, non_negative, positive_up_to, resolve_speed, Axis, Window};
use crate::error::ParamError;
use crate::trace::VehicleTrace;

/// SplitMix64 (Steele, Lea, Flood 2014): a small, fast, seedable generator; enough for phases.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Generator with the given seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// Next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// `kind = "rough_ground"`, see the module docs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoughGround {
    /// Heave acceleration RMS, m/s^2.
    pub rms: f64,
    /// Frequency band, Hz.
    #[serde(default = "default_band")]
    pub band_hz: [f64; 2],
    /// Number of sines.
    #[serde(default = "default_tones")]
    pub tones: usize,
    /// Random seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Start of the rough stretch, s.
    #[serde(default)]
    pub start_s: f64,
    /// End of the rough stretch, s (default: the scenario end).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// Fade time, s.
    #[serde(default = "default_fade")]
    pub fade_s: f64,
    /// Front-to-rear distance, m.
    #[serde(default)]
    pub wheelbase: Option<f64>,
    /// Speed for the front/rear delay, m/s.
    #[serde(default)]
    pub speed: Option<f64>,
    /// Speed for the front/rear delay, km/h.
    #[serde(default)]
    pub speed_kmh: Option<f64>,
    /// Left-to-right distance, m.
    #[serde(default)]
    pub track_width: Option<f64>,
    /// RMS of the left-right differential input relative to the common one.
    #[serde(default = "default_roll_ratio")]
    pub roll_ratio: f64,
}

fn default_band() -> [f64; 2] {
    [1.0, 5.0]
}
fn default_tones() -> usize {
    64
}
fn default_seed() -> u64 {
    1
}
fn default_fade() -> f64 {
    1.0
}
fn default_roll_ratio() -> f64 {
    0.3
}

/// Sum of sines in acceleration, with displacement and velocity.
struct ToneSet {
    omega: Vec<f64>,
    phase: Vec<f64>,
    gain: f64,
}

impl ToneSet {
    fn draw(rng: &mut SplitMix64, n: usize, lo: f64, hi: f64, gain: f64) -> Self {
        let width = (hi - lo) / n as f64;
        let mut omega = Vec::with_capacity(n);
        let mut phase = Vec::with_capacity(n);
        for i in 0..n {
            let f = lo + (i as f64 + rng.next_f64()) * width;
            omega.push(2.0 * PI * f);
            phase.push(2.0 * PI * rng.next_f64());
        }
        ToneSet { omega, phase, gain }
    }

    /// `(z, z', z'')` at time `tau`.
    fn eval(&self, tau: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (w, p) in self.omega.iter().zip(&self.phase) {
            let (s, c) = (w * tau + p).sin_cos();
            out[0] -= s / (w * w);
            out[1] -= c / w;
            out[2] += s;
        }
        out.map(|v| v * self.gain)
    }
}

/// Windowed displacement `E(t) z(t)` and its two derivatives (product rule).
fn windowed(w: &Window, tones: &ToneSet, t: f64) -> [f64; 3] {
    let [e, e1, e2] = w.eval(t);
    if e == 0.0 && e1 == 0.0 && e2 == 0.0 {
        return [0.0; 3];
    }
    let [z, z1, z2] = tones.eval(t - w.start);
    [e * z, e1 * z + e * z1, e2 * z + 2.0 * e1 * z1 + e * z2]
}

fn delay(
    field: &str,
    wheelbase: Option<f64>,
    mps: Option<f64>,
    kmh: Option<f64>,
) -> Result<Option<(f64, f64)>, ParamError> {
    let v = resolve_speed(&format!("{field}.speed"), mps, kmh)?;
    match (wheelbase, v) {
        (None, None) => Ok(None),
        (Some(l), Some(v)) => {
            in_range(&format!("{field}.wheelbase"), l, 0.5, 20.0)?;
            if v <= 0.1 {
                return Err(ParamError::new(
                    format!("{field}.speed"),
                    v,
                    "must exceed 0.1 m/s for a front/rear delay",
                ));
            }
            Ok(Some((l, l / v)))
        }
        (Some(l), None) => Err(ParamError::new(
            format!("{field}.wheelbase"),
            l,
            "needs `speed` or `speed_kmh` for the front/rear delay",
        )),
        (None, Some(v)) => Err(ParamError::new(
            format!("{field}.speed"),
            v,
            "only used with `wheelbase`; give both or neither",
        )),
    }
}

impl RoughGround {
    pub(crate) fn add_to(
        &self,
        trace: &mut VehicleTrace,
        field: &str,
        t_end: f64,
    ) -> Result<(), ParamError> {
        positive_up_to(&format!("{field}.rms"), self.rms, 20.0)?;
        let [lo, hi] = self.band_hz;
        in_range(&format!("{field}.band_hz[0]"), lo, 0.01, 50.0)?;
        if !(hi.is_finite() && hi > lo && hi <= 50.0) {
            return Err(ParamError::new(
                format!("{field}.band_hz[1]"),
                hi,
                format!("must be above band_hz[0] = {lo} and at most 50 Hz"),
            ));
        }
        if !(1..=4096).contains(&self.tones) {
            return Err(ParamError::new(
                format!("{field}.tones"),
                self.tones,
                "must be in [1, 4096]",
            ));
        }
        in_range(&format!("{field}.roll_ratio"), self.roll_ratio, 0.0, 2.0)?;
        let window = Window::new(
            field,
            self.start_s,
            self.end_s.unwrap_or(t_end),
            self.fade_s,
        )?;
        let axle = delay(field, self.wheelbase, self.speed, self.speed_kmh)?;
        let track = match self.track_width {
            Some(w) => {
                in_range(&format!("{field}.track_width"), w, 0.5, 10.0)?;
                Some(w)
            }
            None => None,
        };
        let mut rng = SplitMix64::new(self.seed);
        let common = ToneSet::draw(&mut rng, self.tones, lo, hi, 1.0);
        let diff = ToneSet::draw(&mut rng, self.tones, lo, hi, self.roll_ratio);
        let n = trace.len();
        let (mut heave, mut pitch, mut roll) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut sum_sq = 0.0;
        let mut count = 0usize;
        for k in 0..n {
            let t = trace.t[k];
            let front = windowed(&window, &common, t);
            let (rear, d) = match axle {
                Some((_, d)) => (windowed(&window, &common, t - d), d),
                None => (front, 0.0),
            };
            heave[k] = 0.5 * (front[2] + rear[2]);
            if let Some((l, _)) = axle {
                pitch[k] = (rear[1] - front[1]) / l;
            }
            if let Some(w) = track {
                let df = windowed(&window, &diff, t);
                let dr = if axle.is_some() {
                    windowed(&window, &diff, t - d)
                } else {
                    df
                };
                // Left = common + diff, right = common - diff, averaged over the axles.
                roll[k] = (df[1] + dr[1]) / w;
            }
            if window.eval(t)[0] == 1.0 && window.eval(t - d)[0] == 1.0 {
                sum_sq += heave[k] * heave[k];
                count += 1;
            }
        }
        if count == 0 {
            return Err(ParamError::new(
                format!("{field}.end_s"),
                window.end,
                "the rough stretch has no tick at full amplitude (window shorter than its fades and the front/rear delay)",
            ));
        }
        let measured = (sum_sq / count as f64).sqrt();
        let scale = self.rms / measured;
        for k in 0..n {
            trace.add(Axis::Az, k, scale * heave[k]);
            trace.add(Axis::Wy, k, scale * pitch[k]);
            trace.add(Axis::Wx, k, scale * roll[k]);
        }
        Ok(())
    }
}

/// `kind = "bump"`, see the module docs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bump {
    /// Time the front reaches the bump, s.
    pub at_s: f64,
    /// Height, m (negative for a pothole).
    pub height: f64,
    /// Time the front takes to cross it, s.
    pub duration_s: f64,
    /// Front-to-rear distance, m.
    #[serde(default)]
    pub wheelbase: Option<f64>,
    /// Speed for the front/rear delay, m/s.
    #[serde(default)]
    pub speed: Option<f64>,
    /// Speed for the front/rear delay, km/h.
    #[serde(default)]
    pub speed_kmh: Option<f64>,
}

impl Bump {
    /// `(z, z', z'')` of the bump profile at `tau` after the front reaches it.
    fn shape(&self, tau: f64) -> [f64; 3] {
        let big_t = self.duration_s;
        if !(0.0..=big_t).contains(&tau) {
            return [0.0; 3];
        }
        let k = PI / big_t;
        let (s, c) = (k * tau).sin_cos();
        let h = self.height;
        [
            h * s.powi(4),
            h * 4.0 * k * s.powi(3) * c,
            h * 4.0 * k * k * (3.0 * s * s * c * c - s.powi(4)),
        ]
    }

    pub(crate) fn add_to(&self, trace: &mut VehicleTrace, field: &str) -> Result<(), ParamError> {
        non_negative(&format!("{field}.at_s"), self.at_s)?;
        in_range(&format!("{field}.height"), self.height, -1.0, 1.0)?;
        positive_up_to(&format!("{field}.duration_s"), self.duration_s, 60.0)?;
        let axle = delay(field, self.wheelbase, self.speed, self.speed_kmh)?;
        for k in 0..trace.len() {
            let tau = trace.t[k] - self.at_s;
            let front = self.shape(tau);
            match axle {
                None => trace.add(Axis::Az, k, front[2]),
                Some((l, d)) => {
                    let rear = self.shape(tau - d);
                    trace.add(Axis::Az, k, 0.5 * (front[2] + rear[2]));
                    trace.add(Axis::Wy, k, (rear[1] - front[1]) / l);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diff(f: impl Fn(f64) -> f64, x: f64) -> f64 {
        let h = 1e-6;
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn tone_set_and_bump_derivatives_are_consistent() {
        let mut rng = SplitMix64::new(5);
        let tones = ToneSet::draw(&mut rng, 16, 1.0, 5.0, 0.7);
        let w = Window::new("w", 0.5, 4.0, 1.0).unwrap();
        for i in 0..50 {
            let t = 0.3 + i as f64 * 0.08;
            let z = windowed(&w, &tones, t);
            assert!(
                (z[1] - diff(|x| windowed(&w, &tones, x)[0], t)).abs() < 1e-6,
                "{t}"
            );
            assert!(
                (z[2] - diff(|x| windowed(&w, &tones, x)[1], t)).abs() < 1e-5,
                "{t}"
            );
        }
        let bump = Bump {
            at_s: 0.0,
            height: 0.1,
            duration_s: 0.5,
            wheelbase: None,
            speed: None,
            speed_kmh: None,
        };
        for i in 1..50 {
            let t = i as f64 * 0.01;
            let z = bump.shape(t);
            assert!((z[1] - diff(|x| bump.shape(x)[0], t)).abs() < 1e-6);
            assert!((z[2] - diff(|x| bump.shape(x)[1], t)).abs() < 1e-4);
        }
        assert!((bump.shape(0.25)[0] - 0.1).abs() < 1e-15);
    }

    #[test]
    fn splitmix_is_deterministic_and_uniform_enough() {
        let mut a = SplitMix64::new(42);
        let mut b = SplitMix64::new(42);
        let xs: Vec<f64> = (0..10_000).map(|_| a.next_f64()).collect();
        let ys: Vec<f64> = (0..10_000).map(|_| b.next_f64()).collect();
        assert_eq!(xs, ys);
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        // First output for seed 0 from the published reference implementation.
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
    }
}
