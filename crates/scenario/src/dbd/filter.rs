//! Resampling onto the uniform output grid and the zero-phase low-pass.

/// Linear interpolation of the samples `(t, v)` (strictly increasing `t`) at `t_k = k dt`,
/// `k = 0 .. n`. Before the first sample the first value is held, after the last sample the
/// last one: `x(t_k) = v_i + (v_{i+1} - v_i) (t_k - t_i) / (t_{i+1} - t_i)` for
/// `t_i <= t_k <= t_{i+1}`.
pub fn resample_uniform(t: &[f64], v: &[[f64; 3]], dt: f64, n: usize) -> Vec<[f64; 3]> {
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
        out.push([
            (1.0 - s) * a[0] + s * b[0],
            (1.0 - s) * a[1] + s * b[1],
            (1.0 - s) * a[2] + s * b[2],
        ]);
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
