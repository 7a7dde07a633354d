//! The history of a run: one row per logged control sample, flat `f64` arrays in
//! row-major order so that they cross into numpy without copying shapes around.

use nalgebra::Vector2;

use crate::lie::{Pose, Twist};
use crate::servo::ServoOutput;

/// The logged arrays; `n` rows, `m` features.
#[derive(Debug, Clone, Default)]
pub struct Log {
    pub m: usize,
    /// `t` (n).
    pub t: Vec<f64>,
    /// True features `f` (n × 2m).
    pub f: Vec<f64>,
    /// Estimated features `f̄` (n × 2m).
    pub f_bar: Vec<f64>,
    /// Desired features `f_cd = f(g_cd)` (n × 2m).
    pub f_cd: Vec<f64>,
    /// `g_co`, `ḡ_co`, `g_cd` as 4×4 (n × 16).
    pub g_co: Vec<f64>,
    pub g_co_est: Vec<f64>,
    pub g_cd: Vec<f64>,
    /// `x` and `u` (n × 12).
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    /// `V_wc` and `V_cd` (n × 6).
    pub v_wc: Vec<f64>,
    pub v_cd: Vec<f64>,
    /// `V(x)` (eq. 14) and the stage cost `l(x, u)` (eq. 18) (n).
    pub energy: Vec<f64>,
    pub stage_cost: Vec<f64>,
    /// Solver residual ‖F‖ (NaN without a solver) and fallback flag (n).
    pub residual: Vec<f64>,
    pub fallback: Vec<bool>,
    /// ϕ(f_cd) of the navigation planner (NaN without it) (n).
    pub phi: Vec<f64>,
}

fn push_pose(v: &mut Vec<f64>, g: &Pose) {
    let m = g.to_matrix();
    for r in 0..4 {
        for c in 0..4 {
            v.push(m[(r, c)]);
        }
    }
}

fn push_features(v: &mut Vec<f64>, f: &[Vector2<f64>]) {
    for p in f {
        v.push(p.x);
        v.push(p.y);
    }
}

/// One logged sample.
pub struct Sample<'a> {
    pub t: f64,
    pub f: &'a [Vector2<f64>],
    pub f_bar: &'a [Vector2<f64>],
    pub f_cd: &'a [Vector2<f64>],
    pub g_co: &'a Pose,
    pub g_co_est: &'a Pose,
    pub out: &'a ServoOutput,
    pub energy: f64,
    pub stage_cost: f64,
    pub phi: f64,
}

impl Log {
    pub fn with_capacity(m: usize, n: usize) -> Self {
        let v = |k: usize| Vec::with_capacity(n * k);
        Self {
            m,
            t: v(1),
            f: v(2 * m),
            f_bar: v(2 * m),
            f_cd: v(2 * m),
            g_co: v(16),
            g_co_est: v(16),
            g_cd: v(16),
            x: v(12),
            u: v(12),
            v_wc: v(6),
            v_cd: v(6),
            energy: v(1),
            stage_cost: v(1),
            residual: v(1),
            fallback: Vec::with_capacity(n),
            phi: v(1),
        }
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    pub fn push(&mut self, s: &Sample) {
        self.t.push(s.t);
        push_features(&mut self.f, s.f);
        push_features(&mut self.f_bar, s.f_bar);
        push_features(&mut self.f_cd, s.f_cd);
        push_pose(&mut self.g_co, s.g_co);
        push_pose(&mut self.g_co_est, s.g_co_est);
        push_pose(&mut self.g_cd, &s.out.g_cd);
        self.x.extend_from_slice(s.out.error.x.as_slice());
        self.u.extend_from_slice(s.out.control.u.as_slice());
        self.v_wc.extend_from_slice(s.out.v_wc.as_slice());
        let v_cd: &Twist = &s.out.v_cd;
        self.v_cd.extend_from_slice(v_cd.as_slice());
        self.energy.push(s.energy);
        self.stage_cost.push(s.stage_cost);
        self.residual.push(s.out.control.residual);
        self.fallback.push(s.out.control.fallback);
        self.phi.push(s.phi);
    }
}
