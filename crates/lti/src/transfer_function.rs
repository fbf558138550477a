use nalgebra::{Complex, DMatrix};

use crate::{LtiError, StateSpace};

/// A SISO transfer function `num(s) / den(s)`, coefficients in descending powers of `s`.
///
/// ```
/// use washout_lti::TransferFunction;
/// // first-order low-pass 1 / (s + 1)
/// let tf = TransferFunction::new(vec![1.0], vec![1.0, 1.0]).unwrap();
/// assert!((tf.dc_gain() - 1.0).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    num: Vec<f64>,
    den: Vec<f64>,
}

fn trim_leading_zeros(p: &[f64]) -> Vec<f64> {
    let first = p.iter().position(|c| *c != 0.0).unwrap_or(p.len());
    if first == p.len() {
        vec![0.0]
    } else {
        p[first..].to_vec()
    }
}

/// Product of two polynomials in descending powers.
pub(crate) fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn poly_add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (i, x) in a.iter().rev().enumerate() {
        out[n - 1 - i] += x;
    }
    for (i, x) in b.iter().rev().enumerate() {
        out[n - 1 - i] += x;
    }
    out
}

fn poly_eval(p: &[f64], s: Complex<f64>) -> Complex<f64> {
    p.iter().fold(Complex::new(0.0, 0.0), |acc, c| {
        acc * s + Complex::new(*c, 0.0)
    })
}

impl TransferFunction {
    /// Build `num(s)/den(s)` from coefficients in descending powers of `s`.
    ///
    /// Leading zeros are dropped. Errors on an empty or zero denominator, on an improper ratio and
    /// on non-finite coefficients.
    pub fn new(num: Vec<f64>, den: Vec<f64>) -> Result<Self, LtiError> {
        if num.iter().chain(den.iter()).any(|c| !c.is_finite()) {
            return Err(LtiError::NonFinite("transfer function"));
        }
        let den_t = trim_leading_zeros(&den);
        if den_t == [0.0] {
            return Err(LtiError::BadDenominator(den));
        }
        let num_t = if num.is_empty() {
            vec![0.0]
        } else {
            trim_leading_zeros(&num)
        };
        if num_t.len() > den_t.len() {
            return Err(LtiError::Improper {
                num: num_t.len() - 1,
                den: den_t.len() - 1,
            });
        }
        Ok(Self {
            num: num_t,
            den: den_t,
        })
    }

    /// A pure gain `k`.
    pub fn gain(k: f64) -> Self {
        Self {
            num: vec![k],
            den: vec![1.0],
        }
    }

    /// Numerator coefficients (descending powers).
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator coefficients (descending powers).
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Order of the system (denominator degree).
    pub fn order(&self) -> usize {
        self.den.len() - 1
    }

    /// Series connection `self * other`.
    pub fn series(&self, other: &TransferFunction) -> TransferFunction {
        TransferFunction {
            num: poly_mul(&self.num, &other.num),
            den: poly_mul(&self.den, &other.den),
        }
    }

    /// Parallel connection `self + other`.
    pub fn parallel(&self, other: &TransferFunction) -> TransferFunction {
        let num = poly_add(
            &poly_mul(&self.num, &other.den),
            &poly_mul(&other.num, &self.den),
        );
        TransferFunction {
            num: trim_leading_zeros(&num),
            den: poly_mul(&self.den, &other.den),
        }
    }

    /// Scale by a constant gain.
    pub fn scaled(&self, k: f64) -> TransferFunction {
        TransferFunction {
            num: self.num.iter().map(|c| c * k).collect(),
            den: self.den.clone(),
        }
    }

    /// Evaluate `G(s)` at a complex frequency.
    pub fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        poly_eval(&self.num, s) / poly_eval(&self.den, s)
    }

    /// Frequency response `G(j w)` at `w` rad/s.
    pub fn freq_response(&self, w_rad_s: f64) -> Complex<f64> {
        self.eval(Complex::new(0.0, w_rad_s))
    }

    /// Steady-state gain `G(0)`; infinite when the system has a pole at the origin.
    pub fn dc_gain(&self) -> f64 {
        let n = *self.num.last().unwrap_or(&0.0);
        let d = *self.den.last().unwrap_or(&0.0);
        n / d
    }

    /// Controllable canonical state-space realisation.
    ///
    /// With `den = s^n + a1 s^(n-1) + ... + an` (normalised) and the strictly proper remainder
    /// `b1 s^(n-1) + ... + bn`, the realisation is `A` companion (last row `-an .. -a1`),
    /// `B = e_n`, `C = [bn .. b1]`, `D` = the direct feed-through.
    pub fn to_state_space(&self) -> StateSpace {
        let n = self.order();
        let lead = self.den[0];
        let den: Vec<f64> = self.den.iter().map(|c| c / lead).collect();
        let mut num = vec![0.0; n + 1 - self.num.len()];
        num.extend(self.num.iter().map(|c| c / lead));
        // num has length n + 1 now; split off the feed-through.
        let d = num[0];
        let rem: Vec<f64> = (1..=n).map(|i| num[i] - d * den[i]).collect();
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n.saturating_sub(1) {
            a[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            a[(n - 1, j)] = -den[n - j];
        }
        let mut b = DMatrix::zeros(n, 1);
        if n > 0 {
            b[(n - 1, 0)] = 1.0;
        }
        let mut c = DMatrix::zeros(1, n);
        for j in 0..n {
            c[(0, j)] = rem[n - 1 - j];
        }
        let dm = DMatrix::from_element(1, 1, d);
        StateSpace::new(a, b, c, dm).expect("canonical realisation has consistent dimensions")
    }
}
