//! The car's heading in the phone's earth frame: yaw-rate bias, integrated yaw, the global
//! offset from the yaw-rate/lateral-acceleration correlation, and the slowly varying local
//! correction (method and figures in the [module docs](super)).

/// Earth-frame horizontal vector `(east, north)` in the vehicle frame of heading `psi` (the
/// angle of the car's x axis from east, counter-clockwise seen from above, so that
/// `d psi / dt` is the yaw rate about z up): `x = cos psi e + sin psi n`,
/// `y = -sin psi e + cos psi n`.
pub fn to_vehicle(east: f64, north: f64, psi: f64) -> [f64; 2] {
    let (s, c) = psi.sin_cos();
    [c * east + s * north, -s * east + c * north]
}

/// Robust yaw-rate bias of a car that drives mostly straight: starting from the median of
/// `wz`, the mean of the samples within `band` of the current estimate, repeated until it
/// moves by less than 1e-9 rad/s (at most 100 times). Turns lie outside the band and do not
/// pull the estimate (a plain mean or median would: trip 17's five U-turns, all to the left,
/// move the median by 7e-3 rad/s, 3 rad of heading over the trip).
pub fn yaw_rate_bias(wz: &[f64], band: f64) -> f64 {
    if wz.is_empty() {
        return 0.0;
    }
    let mut sorted = wz.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut b = sorted[sorted.len() / 2];
    for _ in 0..100 {
        let (mut sum, mut count) = (0.0, 0usize);
        for &w in wz {
            if (w - b).abs() <= band {
                sum += w;
                count += 1;
            }
        }
        if count == 0 {
            break;
        }
        let next = sum / count as f64;
        let done = (next - b).abs() < 1e-9;
        b = next;
        if done {
            break;
        }
    }
    b
}

/// Trapezoidal integral of `wz - bias` sampled every `dt`, starting at 0: the heading change
/// since the first sample, rad.
pub fn integrate(wz: &[f64], bias: f64, dt: f64) -> Vec<f64> {
    let mut theta = Vec::with_capacity(wz.len());
    let mut acc = 0.0;
    for k in 0..wz.len() {
        if k > 0 {
            acc += 0.5 * (wz[k - 1] + wz[k] - 2.0 * bias) * dt;
        }
        theta.push(acc);
    }
    theta
}

/// The heading offset `psi0` (heading at the first sample) that makes the lateral
/// acceleration correlate best with the (high-passed) yaw rate: with
/// `A_k = (e_k + i n_k) exp(-i theta_k)` the horizontal acceleration in the frame of the
/// integrated heading, the lateral component for an offset `psi0` is
/// `Im(A_k exp(-i psi0))`, and `sum_k w_k Im(A_k exp(-i psi0))` is largest at
/// `psi0 = arg(sum_k w_k A_k) - pi/2`. `None` when the sum vanishes (no yaw motion).
/// Samples with `weight[k] = 0` do not count.
pub fn global_offset(
    east_north: &[[f64; 2]],
    theta: &[f64],
    w: &[f64],
    weight: &[f64],
) -> Option<f64> {
    let (mut re, mut im) = (0.0, 0.0);
    for k in 0..theta.len() {
        let [x, y] = to_vehicle(east_north[k][0], east_north[k][1], theta[k]);
        re += weight[k] * w[k] * x;
        im += weight[k] * w[k] * y;
    }
    let norm = re.hypot(im);
    if !(norm > 0.0 && norm.is_finite()) {
        return None;
    }
    Some(im.atan2(re) - std::f64::consts::FRAC_PI_2)
}

/// Settings of [`local_correction`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalSettings {
    /// Half width of the windows, s.
    pub half_window_s: f64,
    /// Spacing of the window centres, s (the correction is linear in between).
    pub step_s: f64,
    /// Random-walk intensity of the heading error, rad/sqrt(s): the error's standard
    /// deviation grows as `drift sqrt(t)` without information.
    pub drift: f64,
    /// Standard deviation of the lateral acceleration of straight driving that is not a
    /// heading error (noise, road), m/s^2.
    pub noise: f64,
}

/// Grid of the heading correction: 1 deg over the full circle.
const GRID: usize = 360;

/// Largest change of the correction between two window centres, grid steps (deg).
const MAX_JUMP: usize = 30;

/// Slowly varying heading correction `phi(t)` on top of a heading estimate, tracked over the
/// whole drive as a random walk observed through the car's kinematics: on a straight road the
/// car accelerates only along its x axis, and in turns and lane changes the lateral
/// acceleration has the sign of the yaw rate.
///
/// In the window around centre j, with `u_k` the horizontal acceleration in the vehicle frame
/// of the current estimate, `g_k` the straight-driving weight (1 when driving straight, 0 in
/// turns, lane changes and held-out samples), `w_k` the (high-passed) yaw rate and
/// `n(phi) = (-sin phi, cos phi)` the lateral axis turned by `phi`, the data cost is
/// `D_j(phi) = sum_k g_k (n . u_k)^2 - max(0, sum_k h_k w_k (n . u_k))^2 / sum_k h_k w_k^2`
/// (`h_k` = 1 unless held out): the lateral energy of straight driving, minus the lateral
/// energy explained by the yaw rate times a speed `kappa >= 0`. The first term fixes the axis
/// (modulo 180 deg), the second its sign. The path of `phi_j` over the centres minimises
/// `sum_j D_j(phi_j) c / (2 noise^2) + sum_j (phi_j - phi_{j-1})^2 / (2 drift^2 step_s)`,
/// `c = step_s / (2 half_window_s)` (each sample lies in `1 / c` windows), by dynamic
/// programming on a 1 deg grid over the full circle with steps of at most 30 deg; the path is
/// unwrapped and interpolated linearly between the centres. Returns `phi` per sample (add it
/// to the heading).
pub fn local_correction(
    body: &[[f64; 2]],
    straight: &[f64],
    yaw: &[f64],
    held: &[f64],
    dt: f64,
    s: &LocalSettings,
) -> Vec<f64> {
    let n = body.len();
    let cum = cumulative_sums(body, straight, yaw, held);
    let half = ((s.half_window_s / dt).round() as usize).max(1);
    let step = ((s.step_s / dt).round() as usize).max(1);
    let centres: Vec<usize> = (0..n).step_by(step).collect();
    let data_scale = (step as f64 / (2.0 * half as f64)) / (2.0 * s.noise * s.noise);
    let jump_scale = 1.0 / (2.0 * s.drift * s.drift * s.step_s);
    let windows = centres.iter().map(|&c| {
        let lo = c.saturating_sub(half);
        let hi = (c + half + 1).min(n);
        window_sum(&cum, lo, hi)
    });
    let (cost, from) = forward_pass(windows, data_scale, &jump_costs(jump_scale));
    let path = backtrack(&cost, &from);
    let phi_c = unwrap_path(&path);
    interpolate(&phi_c, &centres, step, n)
}

/// Running sums `S_k` (k = 0..=n, `S_0 = 0`) of `g x^2, g x y, g y^2, h w x, h w y, h w^2`
/// over the samples before k: a window's sums are the difference of two of them.
fn cumulative_sums(
    body: &[[f64; 2]],
    straight: &[f64],
    yaw: &[f64],
    held: &[f64],
) -> Vec<[f64; 6]> {
    let n = body.len();
    let mut cum = vec![[0.0f64; 6]; n + 1];
    for k in 0..n {
        let [x, y] = body[k];
        let (g, h, w) = (straight[k], held[k], yaw[k]);
        let c = cum[k];
        cum[k + 1] = [
            c[0] + g * x * x,
            c[1] + g * x * y,
            c[2] + g * y * y,
            c[3] + h * w * x,
            c[4] + h * w * y,
            c[5] + h * w * w,
        ];
    }
    cum
}

/// The six sums over the samples `lo..hi` from the running sums of [`cumulative_sums`].
fn window_sum(cum: &[[f64; 6]], lo: usize, hi: usize) -> [f64; 6] {
    let mut sum = [0.0; 6];
    for (i, v) in sum.iter_mut().enumerate() {
        *v = cum[hi][i] - cum[lo][i];
    }
    sum
}

/// The lateral axis `n(phi) = (-sin phi, cos phi)` at each grid value `phi` (1 deg steps).
fn lateral_axes() -> Vec<(f64, f64)> {
    (0..GRID)
        .map(|i| {
            let phi = (i as f64).to_radians();
            let (sp, cp) = phi.sin_cos();
            (-sp, cp)
        })
        .collect()
}

/// Cost of a change of `d` grid steps between two centres, `d = 0..=MAX_JUMP`:
/// `(d in rad)^2 jump_scale`.
fn jump_costs(jump_scale: f64) -> Vec<f64> {
    (0..=MAX_JUMP)
        .map(|d| {
            let a = (d as f64).to_radians();
            a * a * jump_scale
        })
        .collect()
}

/// The data cost `D_j(phi) data_scale` of one window (its six sums) for the lateral axis
/// `(dx, dy)` of `phi`: the straight-driving lateral energy minus the part the yaw rate
/// explains with a non-negative speed.
fn data_cost(sum: &[f64; 6], (dx, dy): (f64, f64), data_scale: f64) -> f64 {
    let q = dx * dx * sum[0] + 2.0 * dx * dy * sum[1] + dy * dy * sum[2];
    let r = dx * sum[3] + dy * sum[4];
    let fit = if r > 0.0 && sum[5] > 0.0 {
        r * r / sum[5]
    } else {
        0.0
    };
    (q - fit) * data_scale
}

/// The cheapest way to reach grid value `i` from the previous centre's `cost`: the smallest
/// `cost[p] + jump_cost[d]` over the values `p = i +- d` (around the circle), and that `p`.
fn best_predecessor(cost: &[f64], i: usize, jump_cost: &[f64]) -> (f64, usize) {
    let mut best = (f64::INFINITY, 0usize);
    for (d, jump) in jump_cost.iter().enumerate() {
        for p in [(i + d) % GRID, (i + GRID - d) % GRID] {
            let v = cost[p] + jump;
            if v < best.0 {
                best = (v, p);
            }
        }
    }
    best
}

/// Forward pass of the dynamic programme over the windows (their six sums, one per centre):
/// the best path cost ending at each grid value after the last centre, and per centre the
/// argmin predecessor of each grid value (0 at the first centre).
fn forward_pass(
    windows: impl Iterator<Item = [f64; 6]>,
    data_scale: f64,
    jump_cost: &[f64],
) -> (Vec<f64>, Vec<Vec<u16>>) {
    let grid = lateral_axes();
    let mut cost = vec![0.0f64; GRID];
    let mut next = vec![0.0f64; GRID];
    let mut from: Vec<Vec<u16>> = Vec::with_capacity(windows.size_hint().0);
    for (j, sum) in windows.enumerate() {
        let mut back = vec![0u16; GRID];
        for (i, &axis) in grid.iter().enumerate() {
            let data = data_cost(&sum, axis, data_scale);
            if j == 0 {
                next[i] = data;
                continue;
            }
            let best = best_predecessor(&cost, i, jump_cost);
            next[i] = best.0 + data;
            back[i] = best.1 as u16;
        }
        std::mem::swap(&mut cost, &mut next);
        from.push(back);
    }
    (cost, from)
}

/// The grid index per centre of the cheapest path: from the best final value back through the
/// predecessors `from`.
fn backtrack(cost: &[f64], from: &[Vec<u16>]) -> Vec<usize> {
    let mut idx = (0..GRID)
        .min_by(|&a, &b| cost[a].total_cmp(&cost[b]))
        .unwrap_or(0);
    let mut path = vec![0usize; from.len()];
    for j in (0..from.len()).rev() {
        path[j] = idx;
        idx = from[j][idx] as usize;
    }
    path
}

/// The path's grid indices (deg) as a continuous angle, rad: the first in (-pi, pi], each
/// next within pi of the one before.
fn unwrap_path(path: &[usize]) -> Vec<f64> {
    let mut phi_c = Vec::with_capacity(path.len());
    let mut prev = 0.0f64;
    for (j, &i) in path.iter().enumerate() {
        let mut a = (i as f64).to_radians();
        if j == 0 {
            if a > std::f64::consts::PI {
                a -= std::f64::consts::TAU;
            }
        } else {
            while a - prev > std::f64::consts::PI {
                a -= std::f64::consts::TAU;
            }
            while a - prev < -std::f64::consts::PI {
                a += std::f64::consts::TAU;
            }
        }
        phi_c.push(a);
        prev = a;
    }
    phi_c
}

/// The correction at each of the `n` samples: linear between the values `phi_c` at the
/// `centres` (every `step` samples), held after the last centre.
fn interpolate(phi_c: &[f64], centres: &[usize], step: usize, n: usize) -> Vec<f64> {
    let mut phi = Vec::with_capacity(n);
    for k in 0..n {
        let j = k / step;
        let f = (k - centres[j]) as f64 / step as f64;
        let next = phi_c.get(j + 1).copied().unwrap_or(phi_c[j]);
        phi.push((1.0 - f) * phi_c[j] + f * next);
    }
    phi
}
