//! The last accepted plan: its node poses and step inputs, kept for two uses. The next tick
//! linearises the leg and rate constraints about it (node j at its time in the old plan), and a
//! fallback tick follows its inputs (the plan ends at rest inside the limits) until it is used
//! up.
use washout_kinematics::Pose;

use super::qp::Qp;

/// A plan made at some tick, and how many ticks ago.
pub struct Plan {
    /// Node times from the tick the plan was made, s (t_1 .. t_N).
    node_t: Vec<f64>,
    /// Node poses, t = 0 first (N + 1).
    q: Vec<[f64; 6]>,
    /// Step inputs (N).
    u: Vec<[f64; 6]>,
    valid: bool,
    /// Ticks since the plan was made (0: made this tick).
    age: usize,
}

impl Plan {
    /// An empty plan for the grid step lengths `h` (s).
    pub fn new(h: &[f64]) -> Self {
        let mut node_t = Vec::with_capacity(h.len());
        let mut acc = 0.0;
        for hk in h {
            acc += hk;
            node_t.push(acc);
        }
        Plan {
            node_t,
            q: vec![[0.0; 6]; h.len() + 1],
            u: vec![[0.0; 6]; h.len()],
            valid: false,
            age: 0,
        }
    }

    /// True while a plan is held.
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// Drop the plan.
    pub fn invalidate(&mut self) {
        self.valid = false;
        self.age = 0;
    }

    /// Store the plan of this tick: node 0 at the pose `q0`, the rest from Clarabel's solution
    /// `x` laid out as in `qp`.
    pub fn store(&mut self, q0: &[f64], x: &[f64], qp: &Qp) {
        self.q[0].copy_from_slice(&q0[..6]);
        for k in 0..qp.n_steps() {
            let xc = qp.x_col(k + 1);
            let uc = qp.u_col(k);
            self.q[k + 1].copy_from_slice(&x[xc..xc + 6]);
            self.u[k].copy_from_slice(&x[uc..uc + 6]);
        }
        self.valid = true;
        self.age = 0;
    }

    /// Linearisation pose of node j (1-based) of the next tick: the plan, linearly interpolated,
    /// at the node's time (one tick later than when it was made, plus its age), or `now` when
    /// there is no plan.
    pub fn linearisation_pose(&self, j: usize, now: Pose, dt: f64) -> Pose {
        if !self.valid {
            return now;
        }
        // Plan node times relative to when it was made: 0, t_1, ..., t_N.
        let t = self.node_t[j - 1] + (self.age as f64 + 1.0) * dt;
        let n = self.node_t.len();
        if t >= self.node_t[n - 1] {
            return Pose::from_array(self.q[n]);
        }
        let mut lo_t = 0.0;
        for k in 0..n {
            let hi_t = self.node_t[k];
            if t <= hi_t {
                let s = (t - lo_t) / (hi_t - lo_t);
                let a = self.q[k];
                let b = self.q[k + 1];
                return Pose::from_array(std::array::from_fn(|c| a[c] + s * (b[c] - a[c])));
            }
            lo_t = hi_t;
        }
        now
    }

    /// One fallback tick along the plan: its input at the elapsed time, or `None` (and the plan
    /// dropped) once it is used up.
    pub fn next_input(&mut self, dt: f64) -> Option<[f64; 6]> {
        if !self.valid {
            return None;
        }
        self.age += 1;
        let t = self.age as f64 * dt;
        let n = self.node_t.len();
        if t < self.node_t[n - 1] - 1e-12 {
            let k = self
                .node_t
                .iter()
                .position(|nt| t < *nt - 1e-12)
                .unwrap_or(n - 1);
            return Some(self.u[k]);
        }
        self.valid = false;
        None
    }
}
