//! Resampling onto a uniform output grid and the zero-phase low-pass, shared by the real-drive
//! converters ([`crate::dbd`], [`crate::kitti`]).

/// Linear interpolation of the samples `(t, v)` (strictly increasing `t`, `N` channels each) at
/// `t_k = k dt`, `k = 0 .. n`. Before the first sample the first value is held, after the last
/// sample the last one: `x(t_k) = v_i + (v_{i+1} - v_i) (t_k - t_i) / (t_{i+1} - t_i)` for
/// `t_i <= t_k <= t_{i+1}`.
pub fn resample_uniform<const N: usize>(
    t: &[f64],
    v: &[[f64; N]],
    dt: f64,
    n: usize,
) -> Vec<[f64; N]> {
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    for k in 0..n {
        let tk = k as f64 * dt;
        while i + 2 < t.len() && t[i + 1] < tk {
            i += 1;
        }
        let s = if t.len() < 2 {
            0.0
        } else {
            ((tk - t[i]) / (t[i + 1] - t[i])).clamp(0.0, 1.0)
        };
        let a = v[i];
        let b = v[(i + 1).min(v.len() - 1)];
        out.push(std::array::from_fn(|c| (1.0 - s) * a[c] + s * b[c]));
    }
    out
}

/// Second-order Butterworth low-pass designed by the bilinear transform with the cut-off
/// prewarped: with `K = tan(pi fc / fs)`,
/// `H(z) = K^2 (1 + z^-1)^2 / ((1 + sqrt2 K + K^2) + 2 (K^2 - 1) z^-1 + (1 - sqrt2 K + K^2) z^-2)`,
/// so `|H(f)|^2 = 1 / (1 + (tan(pi f / fs) / K)^4)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2 {
    b: [f64; 3],
    a: [f64; 2],
}

impl Butterworth2 {
    /// The low-pass with cut-off `cutoff_hz` (`0 < cutoff_hz < rate_hz / 2`, checked by the
    /// caller) at the sample rate `rate_hz`.
    pub fn low_pass(cutoff_hz: f64, rate_hz: f64) -> Self {
        let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
        let s2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + s2 * k + k * k);
        let b0 = k * k * norm;
        Butterworth2 {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - s2 * k + k * k) * norm],
        }
    }

    /// Squared magnitude of one pass at `f_hz`: `1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^4)`,
    /// the gain of [`Butterworth2::filtfilt`].
    pub fn power_gain(cutoff_hz: f64, rate_hz: f64, f_hz: f64) -> f64 {
        let pi = std::f64::consts::PI;
        let r = (pi * f_hz / rate_hz).tan() / (pi * cutoff_hz / rate_hz).tan();
        1.0 / (1.0 + r.powi(4))
    }

    /// One causal pass over `x` in place, started in the steady state of a constant input
    /// equal to `x[0]` (no start transient for a signal at rest).
    fn pass(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let (mut x1, mut x2, mut y1, mut y2) = (x0, x0, x0, x0);
        for v in x.iter_mut() {
            let x_now = *v;
            let y = self.b[0] * x_now + self.b[1] * x1 + self.b[2] * x2
                - self.a[0] * y1
                - self.a[1] * y2;
            x2 = x1;
            x1 = x_now;
            y2 = y1;
            y1 = y;
            *v = y;
        }
    }

    /// Zero-phase filtering: the causal pass forward, then again backward (each started at
    /// rest at its first sample). Gain `|H(f)|^2` ([`Butterworth2::power_gain`], -6 dB at the
    /// cut-off, -24 dB per octave beyond), phase zero.
    pub fn filtfilt(&self, x: &mut [f64]) {
        self.pass(x);
        x.reverse();
        self.pass(x);
        x.reverse();
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;

    #[test]
    fn resampling_reproduces_a_linear_signal_from_jittered_samples() {
        // Jittered times (steps 12-28 ms), a linear function: linear interpolation is exact.
        let mut t = vec![0.013];
        for k in 1..400 {
            let step = 0.02 + 0.008 * ((k * 7919) % 13) as f64 / 6.0 - 0.008;
            t.push(t[k - 1] + step);
        }
        let f = |t: f64| [1.5 * t - 0.2, -0.7 * t, 3.0];
        let v: Vec<[f64; 3]> = t.iter().map(|&t| f(t)).collect();
        let dt = 0.02;
        let n = (t[t.len() - 1] / dt).floor() as usize + 1;
        let out = resample_uniform(&t, &v, dt, n);
        assert_eq!(out.len(), n);
        for (k, o) in out.iter().enumerate() {
            let tk = k as f64 * dt;
            // Before the first sample the first value is held.
            let want = f(tk.max(t[0]));
            for c in 0..3 {
                assert!(
                    (o[c] - want[c]).abs() < 1e-12,
                    "k {k} c {c}: {} vs {}",
                    o[c],
                    want[c]
                );
            }
        }
    }

    #[test]
    fn zero_phase_low_pass_has_the_closed_form_gain_and_no_delay() {
        let (fs, fc) = (50.0, 3.0);
        let lp = Butterworth2::low_pass(fc, fs);
        // A constant passes exactly (steady-state start, DC gain 1).
        let mut x = vec![2.5; 500];
        lp.filtfilt(&mut x);
        assert!(x.iter().all(|v| (v - 2.5).abs() < 1e-12));
        for f in [0.5, 1.0, 3.0, 6.0] {
            let n = 5000;
            let mut x: Vec<f64> = (0..n)
                .map(|k| (2.0 * PI * f * k as f64 / fs + 0.3).sin())
                .collect();
            let orig = x.clone();
            lp.filtfilt(&mut x);
            let g = Butterworth2::power_gain(fc, fs, f);
            // Away from the ends (transients) the output is g times the input, in phase.
            let mid = n / 4..3 * n / 4;
            let err = mid
                .clone()
                .map(|k| (x[k] - g * orig[k]).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-6, "f {f}: gain {g}, max error {err}");
        }
        // -6 dB at the cut-off, the Butterworth shape around it.
        assert!((Butterworth2::power_gain(fc, fs, fc) - 0.5).abs() < 1e-12);
        assert!(Butterworth2::power_gain(fc, fs, 2.0 * fc) < 1.0 / 16.0);
    }
}
