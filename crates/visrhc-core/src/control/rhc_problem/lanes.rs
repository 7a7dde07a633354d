//! The two subsystems (`c`, `e`) side by side: every quantity is a pair `[c, e]`
//! ([`L2`]), so each arithmetic operation serves both subsystems at once and
//! compiles to one packed SSE2 instruction (the baseline of x86-64; elsewhere plain
//! scalar code). Same formulas as the per-subsystem reference (`Sub::hx_hu`, tested
//! equal); the only difference is that both lanes use the series length of the larger
//! angle (more terms of a convergent series: same accuracy).

use super::{
    beta_gamma, exp_coefficients, sinc, Vector12, BETA_SERIES, GAMMA_SERIES, SERIES_SWITCH_THETA2,
    SINC_SERIES,
};
use crate::lie::Twist;
use crate::solver::{Stage, StageCache};
use std::ops::{Add, Mul, Neg, Sub};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct L2(pub [f64; 2]);

impl L2 {
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Self([v, v])
    }
    #[inline(always)]
    fn max(self) -> f64 {
        self.0[0].max(self.0[1])
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for L2 {
            type Output = L2;
            #[inline(always)]
            fn $f(self, o: L2) -> L2 {
                L2([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl Neg for L2 {
    type Output = L2;
    #[inline(always)]
    fn neg(self) -> L2 {
        L2([-self.0[0], -self.0[1]])
    }
}

/// A 3-vector of each subsystem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3 {
    pub x: L2,
    pub y: L2,
    pub z: L2,
}

impl V3 {
    /// Entries `o..o+3` (subsystem c) and `o+6..o+9` (subsystem e) of `v`.
    #[inline(always)]
    pub fn load(v: &Vector12, o: usize) -> Self {
        Self {
            x: L2([v[o], v[o + 6]]),
            y: L2([v[o + 1], v[o + 7]]),
            z: L2([v[o + 2], v[o + 8]]),
        }
    }
    #[inline(always)]
    pub fn store(&self, v: &mut Vector12, o: usize) {
        v[o] = self.x.0[0];
        v[o + 1] = self.y.0[0];
        v[o + 2] = self.z.0[0];
        v[o + 6] = self.x.0[1];
        v[o + 7] = self.y.0[1];
        v[o + 8] = self.z.0[1];
    }
    #[inline(always)]
    fn dot(&self, o: &V3) -> L2 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    fn cross(&self, o: &V3) -> V3 {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    #[inline(always)]
    fn scale(&self, s: L2) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    fn mul(&self, o: &V3) -> V3 {
        V3 {
            x: self.x * o.x,
            y: self.y * o.y,
            z: self.z * o.z,
        }
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

/// The weights of both subsystems, as lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// `2 q_p`, `q_R`, `2 diag(R)` for `v` and for `ω`.
    pub q_p2: L2,
    pub q_r: L2,
    pub r2_v: V3,
    pub r2_w: V3,
}

/// `θ²`, `β(θ)`, `γ(θ)`, `sin θ/θ` of both subsystems.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Angle {
    pub th2: L2,
    pub b: L2,
    pub g: L2,
    pub s: L2,
}

impl Angle {
    #[inline(always)]
    pub fn from_cache(c: &StageCache) -> Self {
        Self {
            th2: L2([c[0], c[1]]),
            b: L2([c[2], c[3]]),
            g: L2([c[4], c[5]]),
            s: L2([c[6], c[7]]),
        }
    }
    #[inline(always)]
    fn to_cache(self, c: &mut StageCache) {
        c[..8].copy_from_slice(&[
            self.th2.0[0],
            self.th2.0[1],
            self.b.0[0],
            self.b.0[1],
            self.g.0[0],
            self.g.0[1],
            self.s.0[0],
            self.s.0[1],
        ]);
    }
}

/// Horner over the first `N` coefficients of `β` and `γ` in both lanes.
#[inline(always)]
fn series2<const N: usize>(z: L2) -> (L2, L2) {
    let mut b = L2::splat(BETA_SERIES[N - 1]);
    let mut g = L2::splat(GAMMA_SERIES[N - 1]);
    for k in (0..N - 1).rev() {
        b = b * z + L2::splat(BETA_SERIES[k]);
        g = g * z + L2::splat(GAMMA_SERIES[k]);
    }
    (b, g)
}

/// [`super::beta_gamma`] and [`super::sinc`] of both lanes; the series length is
/// chosen by the larger `θ²` (the brackets of `beta_gamma`).
#[inline(always)]
pub fn angle_terms(r: &V3) -> Angle {
    let th2 = r.dot(r);
    let m = th2.max();
    let (b, g) = if m < 0.25 {
        series2::<8>(th2)
    } else if m < 2.25 {
        series2::<14>(th2)
    } else if m < 5.0625 {
        series2::<19>(th2)
    } else if m < SERIES_SWITCH_THETA2 {
        series2::<30>(th2)
    } else {
        let (bc, gc) = beta_gamma(th2.0[0]);
        let (be, ge) = beta_gamma(th2.0[1]);
        (L2([bc, be]), L2([gc, ge]))
    };
    let s = if m < 0.25 {
        // The series of `sinc`, in the same order.
        SINC_SERIES
            .iter()
            .rev()
            .fold(L2::splat(0.0), |acc, c| acc * th2 + L2::splat(*c))
    } else {
        L2([sinc(th2.0[0]), sinc(th2.0[1])])
    };
    Angle { th2, b, g, s }
}

/// `ż` of both subsystems; leaves their [`Angle`] in `cache[..8]`.
#[inline(always)]
pub fn state_eq(z: &Vector12, u: &Vector12, out: &mut Vector12, cache: &mut StageCache) {
    let (p, r) = (V3::load(z, 0), V3::load(z, 3));
    let (v, w) = (V3::load(u, 0), V3::load(u, 3));
    let a = angle_terms(&r);
    a.to_cache(cache);
    let rw = r.cross(&w);
    (p.cross(&w) - v).store(out, 0);
    (-(w - rw.scale(L2::splat(0.5)) + r.cross(&rw).scale(a.b))).store(out, 3);
}

/// `H_x`, `H_u` of both subsystems (module doc of [`super`]).
#[inline(always)]
pub fn hx_hu(k: &Weights, s: &Stage<12, 12>, a: Angle, hx: &mut Vector12, hu: &mut Vector12) {
    hx_hu_with(k, s, V3::load(s.u, 3), a, hx, hu);
}

/// [`hx_hu`] with the angular velocity of the dynamics, `w_dyn`, apart from the input's
/// (they differ by the feed-forward when the target moves).
#[inline(always)]
fn hx_hu_with(
    k: &Weights,
    s: &Stage<12, 12>,
    w_dyn: V3,
    a: Angle,
    hx: &mut Vector12,
    hu: &mut Vector12,
) {
    let (p, r) = (V3::load(s.x, 0), V3::load(s.x, 3));
    let (v, w_in) = (V3::load(s.u, 0), V3::load(s.u, 3));
    let w = w_dyn;
    let (lp, lr) = (V3::load(s.lambda, 0), V3::load(s.lambda, 3));
    let Angle { th2, b, g, s: sc } = a;
    let half = L2::splat(0.5);
    let r_w = r.dot(&w);
    let r_l = r.dot(&lr);
    let l_w = lr.dot(&w);
    let wxl = w.cross(&lr);
    (p.scale(k.q_p2) + w.cross(&lp)).store(hx, 0);
    let coef = k.q_r * sc + L2::splat(2.0) * b * l_w - g * (r_l * r_w - th2 * l_w);
    (r.scale(coef) + wxl.scale(half) - (lr.scale(r_w) + w.scale(r_l)).scale(b)).store(hx, 3);
    (k.r2_v.mul(&v) - lp).store(hu, 0);
    let rxl = r.cross(&lr);
    let jt_l = lr + rxl.scale(half) + r.cross(&rxl).scale(b);
    (k.r2_w.mul(&w_in) + lp.cross(&p) - jt_l).store(hu, 3);
}

/// The held target motion of [`super::HeldTarget`] as lanes: the feed-forward `a` of
/// each subsystem and the target twist `b` (the same in both).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    a_v: V3,
    a_w: V3,
    b_v: V3,
    b_w: V3,
}

impl Target {
    pub fn new(v_wo: &Twist, feedforward: &Vector12) -> Self {
        let splat = |o: usize| V3 {
            x: L2::splat(v_wo[o]),
            y: L2::splat(v_wo[o + 1]),
            z: L2::splat(v_wo[o + 2]),
        };
        Self {
            a_v: V3::load(feedforward, 0),
            a_w: V3::load(feedforward, 3),
            b_v: splat(0),
            b_w: splat(3),
        }
    }
}

/// `(c₂, c₃)` of [`super::exp_coefficients`] in both lanes.
#[inline(always)]
fn exp_terms(th2: L2) -> (L2, L2) {
    let (c2c, c3c) = exp_coefficients(th2.0[0]);
    let (c2e, c3e) = exp_coefficients(th2.0[1]);
    (L2([c2c, c2e]), L2([c3c, c3e]))
}

/// `ż` of both subsystems with the held target (module doc of [`super`]):
/// `ṗ = p × (ω + a_ω) − (v + a_v) + R(r) b_v`, `ṙ = −J_l⁻¹(r)(ω + a_ω) + J_r⁻¹(r) b_ω`.
#[inline(always)]
pub fn state_eq_moving(
    m: &Target,
    z: &Vector12,
    u: &Vector12,
    out: &mut Vector12,
    cache: &mut StageCache,
) {
    let (p, r) = (V3::load(z, 0), V3::load(z, 3));
    let v = V3::load(u, 0) + m.a_v;
    let w = V3::load(u, 3) + m.a_w;
    let a = angle_terms(&r);
    a.to_cache(cache);
    let (c2, _) = exp_terms(a.th2);
    let half = L2::splat(0.5);
    let rw = r.cross(&w);
    let rbv = r.cross(&m.b_v);
    let r_bv = m.b_v + rbv.scale(a.s) + r.cross(&rbv).scale(c2);
    (p.cross(&w) - v + r_bv).store(out, 0);
    let rbw = r.cross(&m.b_w);
    let jr_inv_bw = m.b_w + rbw.scale(half) + r.cross(&rbw).scale(a.b);
    (-(w - rw.scale(half) + r.cross(&rw).scale(a.b)) + jr_inv_bw).store(out, 3);
}

/// `H_x`, `H_u` of both subsystems with the held target (module doc of [`super`]).
#[inline(always)]
pub fn hx_hu_moving(
    k: &Weights,
    m: &Target,
    s: &Stage<12, 12>,
    a: Angle,
    hx: &mut Vector12,
    hu: &mut Vector12,
) {
    hx_hu_with(k, s, V3::load(s.u, 3) + m.a_w, a, hx, hu);
    let r = V3::load(s.x, 3);
    let (lp, lr) = (V3::load(s.lambda, 0), V3::load(s.lambda, 3));
    let Angle { th2, b, g, s: sc } = a;
    let (c2, c3) = exp_terms(th2);
    let half = L2::splat(0.5);
    // λ_pᵀ R(r) b_v: J_l(r) (b_v × Rᵀ λ_p).
    let rxlp = r.cross(&lp);
    let rt_lp = lp - rxlp.scale(sc) + r.cross(&rxlp).scale(c2);
    let y = m.b_v.cross(&rt_lp);
    let rxy = r.cross(&y);
    let from_p = y + rxy.scale(c2) + r.cross(&rxy).scale(c3);
    // λ_rᵀ J_r⁻¹(r) b_ω.
    let bw = m.b_w;
    let r_b = r.dot(&bw);
    let r_l = r.dot(&lr);
    let l_b = lr.dot(&bw);
    let coef = g * (r_l * r_b - th2 * l_b) - L2::splat(2.0) * b * l_b;
    let from_r =
        bw.cross(&lr).scale(half) + (lr.scale(r_b) + bw.scale(r_l)).scale(b) + r.scale(coef);
    (V3::load(hx, 3) + from_p + from_r).store(hx, 3);
}
