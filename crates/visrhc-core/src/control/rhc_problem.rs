//! The finite-horizon optimal control problem of the stabilizing receding horizon
//! controller (paper Sec. IV, eqs. 17–19) for the visual motion error system (eq. 13),
//! as an [`OcpProblem`] with 12 states and 12 inputs for [`crate::solver::cgmres`].
//!
//! # The prediction state: exponential coordinates, not `e_R`
//!
//! The paper's state `x = [p_ec, e_R(R_ec), p_ee, e_R(R_ee)]` is not a chart of SO(3)
//! at `θ = π/2`: `e_R = sin θ k` folds back there, and the terminal cost's gradient in
//! `e_R`, `∂φ/∂e_R = e_R/√(1 − ‖e_R‖²)`, blows up — exactly where the seed's
//! "previous" run starts (`θ_ec = π/2`). The solver therefore predicts in
//! `z = [p_ec, r_ec, p_ee, r_ee]` with `r = so3_log(R) = θ k` (exponential coordinates,
//! smooth for `θ < 2π`). The problem is the same; only its coordinates differ, and
//! `e_R = (sin θ/θ) r`.
//!
//! # Model, cost and Hamiltonian (per subsystem `i ∈ {c, e}`, `V_wo = 0`)
//!
//! With `ṗ = −ω × p − v`, `Ṙ = −ω^ R` (eq. 13, SPEC.md) and `u_i = [v; ω]`:
//!
//! - `ṗ = p × ω − v`, `ṙ = −J_l⁻¹(r) ω`, with
//!   `J_l⁻¹(r) = I − ½ r^ + β(θ) r^²`, `β(θ) = 1/θ² − cot(θ/2)/(2θ)`;
//! - stage cost (eq. 18) `l = Σ_i q_pi ‖p_i‖² + q_Ri (1 − cos θ_i) + uᵀ R u`, with
//!   `φ(R) = 1 − cos ‖r‖` exactly;
//! - terminal cost (eq. 19) `ρ V`, `V = Σ_i ½‖p_i‖² + (1 − cos θ_i)` (eq. 14), whose
//!   gradient is `ρ [p, (sin θ/θ) r] = ρ x`: the terminal costate is `ρ x`.
//!
//! `H = l + λ_pᵀ ṗ + λ_rᵀ ṙ` gives, with `γ(θ) = β'(θ)/θ`,
//!
//! - `H_p = 2 q_p p + ω × λ_p`
//! - `H_r = q_R (sin θ/θ) r + ½ ω × λ_r − β [(r·ω) λ_r + (r·λ_r) ω − 2 (λ_r·ω) r]
//!   − γ [(r·λ_r)(r·ω) − θ² (λ_r·ω)] r`
//! - `H_v = 2 R_v v − λ_p`
//! - `H_ω = 2 R_ω ω + λ_p × p − J_l⁻ᵀ(r) λ_r`, `J_l⁻ᵀ λ = λ + ½ r × λ + β r × (r × λ)`.
//!
//! The two subsystems are decoupled and identical in form: the hot path computes both at
//! once, each quantity a pair `[c, e]` (two SIMD lanes; see `lanes`), and the forward
//! pass hands `θ², β, γ, sin θ/θ` of every stage to the backward sweep
//! ([`OcpProblem::state_eq_cached`]).
//! At `T = 0` the costate is `ρ x`, and since `J_l⁻ᵀ r = r`, `H_u = 2 R u − ρ x`: the
//! zero-horizon solution is the CLF law `u_k = (ρ/2) R⁻¹ x` of Lemma 1.

use nalgebra::{SVector, Vector3};

use super::CostWeights;
use crate::error_system::{ErrorState, Vector12};
use crate::lie::so3_log;
use crate::solver::{OcpProblem, StageCache, STAGE_CACHE_LEN};

/// `β` and `γ = β'/θ` switch from their Taylor series (in `θ²`) to the closed forms
/// at `θ = 3`: there the series (30 terms; radius of convergence 2π) and the closed
/// forms agree to ~1e-15 relative (checked against 40-digit values with mpmath; the
/// closed form of `γ` loses `~720 ε/θ⁴` to cancellation, so a lower switch point
/// would cost accuracy).
const SERIES_SWITCH_THETA2: f64 = 9.0;

// Taylor coefficients of β(θ) = Σ b_k θ^{2k} and γ(θ) = β'(θ)/θ = Σ g_k θ^{2k}
// (sympy, exact rationals rounded to f64).
const BETA_SERIES: [f64; 30] = [
    0.08333333333333333,
    0.001388888888888889,
    3.306878306878307e-05,
    8.267195767195768e-07,
    2.08767569878681e-08,
    5.284190138687493e-10,
    1.3382536530684679e-11,
    3.3896802963225827e-13,
    8.586062056277845e-15,
    2.174868698558062e-16,
    5.5090028283602295e-18,
    1.3954464685812522e-19,
    3.534707039629467e-21,
    8.953517427037546e-23,
    2.267952452337683e-24,
    5.744790668872202e-26,
    1.455172475614865e-27,
    3.6859949406653103e-29,
    9.336734257095045e-31,
    2.36502241570063e-32,
    5.990671762482134e-34,
    1.5174548844682903e-35,
    3.843758125454189e-37,
    9.736353072646691e-39,
    2.466247044200681e-40,
    6.247076741820743e-42,
    1.5824030244644914e-43,
    4.008273685948936e-45,
    1.0153075855569557e-46,
    2.5718041582418717e-48,
];
const GAMMA_SERIES: [f64; 30] = [
    0.002777777777777778,
    0.00013227513227513228,
    4.96031746031746e-06,
    1.670140559029448e-07,
    5.2841901386874934e-09,
    1.6059043836821613e-10,
    4.745552414851616e-12,
    1.3737699290044552e-13,
    3.914763657404511e-15,
    1.1018005656720459e-16,
    3.069982230878755e-18,
    8.483296895110721e-20,
    2.327914531029762e-21,
    6.350266866545513e-23,
    1.7234372006616606e-24,
    4.656551921967568e-26,
    1.2532382798262054e-27,
    3.3612243325542163e-29,
    8.987085179662393e-31,
    2.3962687049928537e-32,
    6.373310514766819e-34,
    1.6912535751998429e-35,
    4.478722413417478e-37,
    1.183798581216327e-38,
    3.1235383709103717e-40,
    8.228495727215355e-42,
    2.1644677904124254e-43,
    5.685722479118952e-45,
    1.4916464117802855e-46,
    3.908673621140289e-48,
];

/// Horner in `z = θ²` over the first `N` coefficients of both series at once
/// (fixed `N`: unrolled, two independent chains).
#[inline(always)]
fn series2<const N: usize>(z: f64) -> (f64, f64) {
    let mut b = BETA_SERIES[N - 1];
    let mut g = GAMMA_SERIES[N - 1];
    for k in (0..N - 1).rev() {
        b = b * z + BETA_SERIES[k];
        g = g * z + GAMMA_SERIES[k];
    }
    (b, g)
}

/// `β(θ) = 1/θ² − cot(θ/2)/(2θ)`, the `r^²` coefficient of `J_l⁻¹(r)`, from `θ²`.
#[inline]
pub fn beta(theta2: f64) -> f64 {
    beta_gamma(theta2).0
}

/// `(β(θ), β'(θ)/θ)` from `θ²`. Closed forms for `θ ≥ 3`:
/// `β = 1/θ² − cot(θ/2)/(2θ)`, `β'/θ = (¼ − 3β)/θ² + β²`.
#[inline(always)]
pub fn beta_gamma(theta2: f64) -> (f64, f64) {
    if theta2 < SERIES_SWITCH_THETA2 {
        // Terms for 1e-16 relative accuracy on each bracket (checked with mpmath).
        if theta2 < 0.25 {
            series2::<8>(theta2)
        } else if theta2 < 2.25 {
            series2::<14>(theta2)
        } else if theta2 < 5.0625 {
            series2::<19>(theta2)
        } else {
            series2::<30>(theta2)
        }
    } else {
        let theta = theta2.sqrt();
        let b = 1.0 / theta2 - 1.0 / (2.0 * theta * (0.5 * theta).tan());
        (b, (0.25 - 3.0 * b) / theta2 + b * b)
    }
}

/// Taylor coefficients of `sin θ / θ = 1 − z/3! + z²/5! − …` in `z = θ²`, 8 terms:
/// < 1e-17 at z = 0.25 (the series bracket of [`sinc`]).
const SINC_SERIES: [f64; 8] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362880.0,
    -1.0 / 39916800.0,
    1.0 / 6227020800.0,
    -1.0 / 1307674368000.0,
];

/// `sin θ / θ` from `θ²` (series below `θ = 0.5`).
#[inline]
pub fn sinc(theta2: f64) -> f64 {
    if theta2 < 0.25 {
        SINC_SERIES
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * theta2 + c)
    } else {
        let theta = theta2.sqrt();
        theta.sin() / theta
    }
}

/// The prediction state `z = [p_ec, r_ec, p_ee, r_ee]` of an error state
/// (`r = so3_log(R)`).
pub fn prediction_state(s: &ErrorState) -> Vector12 {
    let rc = so3_log(&s.g_ec.rot);
    let re = so3_log(&s.g_ee.rot);
    let (pc, pe) = (s.g_ec.pos, s.g_ee.pos);
    Vector12::from_column_slice(&[
        pc.x, pc.y, pc.z, rc.x, rc.y, rc.z, pe.x, pe.y, pe.z, re.x, re.y, re.z,
    ])
}

/// The paper's `x = [p_ec, e_R(R_ec), p_ee, e_R(R_ee)]` of a prediction state `z`
/// (`e_R = (sin θ/θ) r`).
pub fn error_vector_of(z: &Vector12) -> Vector12 {
    let mut x = *z;
    for o in [3, 9] {
        let r = z.fixed_rows::<3>(o);
        let s = sinc(r.norm_squared());
        x.fixed_rows_mut::<3>(o).copy_from(&(r * s));
    }
    x
}

/// The weights of one subsystem (scalar reference of [`lanes`]).
#[cfg(test)]
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sub {
    q_p: f64,
    q_r: f64,
    /// `2 diag(R)` for `v` and for `ω`.
    r2_v: Vector3<f64>,
    r2_w: Vector3<f64>,
}

#[inline(always)]
fn v3(z: &SVector<f64, 12>, o: usize) -> Vector3<f64> {
    Vector3::new(z[o], z[o + 1], z[o + 2])
}

#[cfg(test)]
fn put3(z: &mut SVector<f64, 12>, o: usize, v: &Vector3<f64>) {
    z[o] = v.x;
    z[o + 1] = v.y;
    z[o + 2] = v.z;
}

/// `(ṗ, ṙ)` of one subsystem, given `β(θ)` (scalar reference of [`lanes`]).
#[cfg(test)]
fn sub_f(
    p: &Vector3<f64>,
    r: &Vector3<f64>,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    b: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let rw = r.cross(w);
    (p.cross(w) - v, -(w - rw * 0.5 + r.cross(&rw) * b))
}

/// What `H_x`, `H_u` of one subsystem need of its rotation besides `r`:
/// `[θ², β(θ), γ(θ), sin θ/θ]`. The forward pass computes it for `ṙ` (which needs `β`)
/// and hands it to the backward sweep in the stage cache.
#[cfg(test)]
fn angle_terms(r: &Vector3<f64>) -> [f64; 4] {
    let th2 = r.norm_squared();
    let (b, g) = beta_gamma(th2);
    [th2, b, g, sinc(th2)]
}

#[cfg(test)]
impl Sub {
    /// `(H_p, H_r, H_v, H_ω)` of one subsystem (module doc; scalar reference of [`lanes`]).
    #[allow(clippy::too_many_arguments)]
    fn hx_hu(
        &self,
        p: &Vector3<f64>,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        lp: &Vector3<f64>,
        lr: &Vector3<f64>,
        [th2, b, g, s]: [f64; 4],
    ) -> [Vector3<f64>; 4] {
        let r_w = r.dot(w);
        let r_l = r.dot(lr);
        let l_w = lr.dot(w);
        let wxl = w.cross(lr);
        let hp = p * (2.0 * self.q_p) + w.cross(lp);
        let hr = r * (self.q_r * s + 2.0 * b * l_w - g * (r_l * r_w - th2 * l_w)) + wxl * 0.5
            - (lr * r_w + w * r_l) * b;
        let hv = self.r2_v.component_mul(v) - lp;
        let rxl = r.cross(lr);
        let jt_l = lr + rxl * 0.5 + r.cross(&rxl) * b;
        let hw = self.r2_w.component_mul(w) + lp.cross(p) - jt_l;
        [hp, hr, hv, hw]
    }
}

/// The FHOCP of eqs. 17–19 in the prediction state `z` (module doc): 12 states,
/// 12 inputs `u = [v_c, ω_c, v_e, ω_e]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RhcProblem {
    weights: CostWeights,
    #[cfg(test)]
    c: Sub,
    #[cfg(test)]
    e: Sub,
    lanes: lanes::Weights,
}

impl RhcProblem {
    pub fn new(weights: CostWeights) -> Self {
        let r2 = weights.r * 2.0;
        #[cfg(test)]
        let sub = |q_p, q_r, o: usize| Sub {
            q_p,
            q_r,
            r2_v: Vector3::new(r2[o], r2[o + 1], r2[o + 2]),
            r2_w: Vector3::new(r2[o + 3], r2[o + 4], r2[o + 5]),
        };
        let w = &weights;
        Self {
            weights,
            #[cfg(test)]
            c: sub(weights.q_pc, weights.q_rc, 0),
            #[cfg(test)]
            e: sub(weights.q_pe, weights.q_re, 6),
            lanes: lanes::Weights {
                q_p2: lanes::L2([2.0 * w.q_pc, 2.0 * w.q_pe]),
                q_r: lanes::L2([w.q_rc, w.q_re]),
                r2_v: lanes::V3::load(&r2, 0),
                r2_w: lanes::V3::load(&r2, 3),
            },
        }
    }

    pub fn weights(&self) -> &CostWeights {
        &self.weights
    }

    /// The stage cost `l(z, u)` of eq. 18 in the prediction state.
    pub fn stage_cost(&self, z: &Vector12, u: &Vector12) -> f64 {
        let w = &self.weights;
        let phi = |o: usize| 1.0 - v3(z, o).norm().cos();
        w.q_pc * v3(z, 0).norm_squared()
            + w.q_rc * phi(3)
            + w.q_pe * v3(z, 6).norm_squared()
            + w.q_re * phi(9)
            + u.component_mul(&w.r).dot(u)
    }

    /// The terminal cost `ρ V` of eq. 19 in the prediction state.
    pub fn terminal_cost(&self, z: &Vector12) -> f64 {
        let phi = |o: usize| 1.0 - v3(z, o).norm().cos();
        self.weights.rho
            * (0.5 * v3(z, 0).norm_squared() + phi(3) + 0.5 * v3(z, 6).norm_squared() + phi(9))
    }
}

impl OcpProblem<12, 12> for RhcProblem {
    #[inline]
    fn state_eq(&self, _t: f64, z: &Vector12, u: &Vector12, out: &mut Vector12) {
        let mut cache = [0.0; STAGE_CACHE_LEN];
        lanes::state_eq(z, u, out, &mut cache);
    }

    #[inline]
    fn terminal_grad(&self, _t: f64, z: &Vector12, out: &mut Vector12) {
        *out = error_vector_of(z) * self.weights.rho;
    }

    fn hx(&self, t: f64, z: &Vector12, u: &Vector12, lambda: &Vector12, out: &mut Vector12) {
        let mut hu = Vector12::zeros();
        self.hx_hu(t, z, u, lambda, out, &mut hu);
    }

    fn hu(&self, t: f64, z: &Vector12, u: &Vector12, lambda: &Vector12, out: &mut Vector12) {
        let mut hx = Vector12::zeros();
        self.hx_hu(t, z, u, lambda, &mut hx, out);
    }

    #[inline]
    fn hx_hu(
        &self,
        _t: f64,
        z: &Vector12,
        u: &Vector12,
        lambda: &Vector12,
        hx: &mut Vector12,
        hu: &mut Vector12,
    ) {
        let a = lanes::angle_terms(&lanes::V3::load(z, 3));
        lanes::hx_hu(&self.lanes, z, u, lambda, a, hx, hu);
    }

    /// Caches `[θ², β, γ, sin θ/θ]` of both subsystems (the private `lanes` module).
    #[inline]
    fn state_eq_cached(
        &self,
        _t: f64,
        z: &Vector12,
        u: &Vector12,
        out: &mut Vector12,
        cache: &mut StageCache,
    ) {
        lanes::state_eq(z, u, out, cache);
    }

    #[inline]
    fn hx_hu_cached(
        &self,
        _t: f64,
        z: &Vector12,
        u: &Vector12,
        lambda: &Vector12,
        hx: &mut Vector12,
        hu: &mut Vector12,
        cache: &StageCache,
    ) {
        lanes::hx_hu(
            &self.lanes,
            z,
            u,
            lambda,
            lanes::Angle::from_cache(cache),
            hx,
            hu,
        );
    }
}

/// The two subsystems (`c`, `e`) side by side: every quantity is a pair `[c, e]`
/// ([`lanes::L2`]), so each arithmetic operation serves both subsystems at once and
/// compiles to one packed SSE2 instruction (the baseline of x86-64; elsewhere plain
/// scalar code). Same formulas as the per-subsystem reference (`Sub::hx_hu`, tested
/// equal); the only difference is that both lanes use the series length of the larger
/// angle (more terms of a convergent series: same accuracy).
mod lanes {
    use super::{
        beta_gamma, sinc, Vector12, BETA_SERIES, GAMMA_SERIES, SERIES_SWITCH_THETA2, SINC_SERIES,
    };
    use crate::solver::StageCache;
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
    pub fn hx_hu(
        k: &Weights,
        z: &Vector12,
        u: &Vector12,
        lambda: &Vector12,
        a: Angle,
        hx: &mut Vector12,
        hu: &mut Vector12,
    ) {
        let (p, r) = (V3::load(z, 0), V3::load(z, 3));
        let (v, w) = (V3::load(u, 0), V3::load(u, 3));
        let (lp, lr) = (V3::load(lambda, 0), V3::load(lambda, 3));
        let Angle { th2, b, g, s } = a;
        let half = L2::splat(0.5);
        let r_w = r.dot(&w);
        let r_l = r.dot(&lr);
        let l_w = lr.dot(&w);
        let wxl = w.cross(&lr);
        (p.scale(k.q_p2) + w.cross(&lp)).store(hx, 0);
        let coef = k.q_r * s + L2::splat(2.0) * b * l_w - g * (r_l * r_w - th2 * l_w);
        (r.scale(coef) + wxl.scale(half) - (lr.scale(r_w) + w.scale(r_l)).scale(b)).store(hx, 3);
        (k.r2_v.mul(&v) - lp).store(hu, 0);
        let rxl = r.cross(&lr);
        let jt_l = lr + rxl.scale(half) + r.cross(&rxl).scale(b);
        (k.r2_w.mul(&w) + lp.cross(&p) - jt_l).store(hu, 3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lie::{so3_exp, Pose, Twist};
    use crate::solver::cgmres::{Cgmres, CgmresSettings};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn weights() -> CostWeights {
        CostWeights {
            q_pc: 10.0,
            q_rc: 7.0,
            q_pe: 4.0,
            q_re: 12.0,
            r: Vector12::from_column_slice(&[
                1.0, 0.5, 2.0, 1.5, 0.8, 1.2, 0.9, 1.1, 3.0, 0.7, 1.3, 2.5,
            ]),
            rho: 7.5,
        }
    }

    fn unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let n = v.norm();
            if n > 0.1 && n < 1.0 {
                return v / n;
            }
        }
    }

    fn vec12(rng: &mut ChaCha8Rng, scale: f64) -> Vector12 {
        Vector12::from_fn(|_, _| rng.random_range(-scale..scale))
    }

    /// Random prediction states with rotation angles `θ_c`, `θ_e` as given.
    fn state(rng: &mut ChaCha8Rng, th_c: f64, th_e: f64) -> Vector12 {
        let mut z = vec12(rng, 0.5);
        z.fixed_rows_mut::<3>(3).copy_from(&(unit(rng) * th_c));
        z.fixed_rows_mut::<3>(9).copy_from(&(unit(rng) * th_e));
        z
    }

    fn angles(rng: &mut ChaCha8Rng) -> Vec<(f64, f64)> {
        let mut a = vec![
            (0.0, 0.0),
            (1e-6, 0.0),
            (0.0, 1e-6),
            (3.0, 1e-6),
            (1e-6, 2.9),
        ];
        for _ in 0..40 {
            a.push((rng.random_range(0.0..3.0), rng.random_range(0.0..3.0)));
        }
        a
    }

    /// 40-digit values of β and β'/θ (mpmath).
    #[allow(clippy::excessive_precision)] // the reference digits as mpmath printed them
    const REFERENCE: [(f64, f64, f64); 10] = [
        (1e-3, 0.083333334722222255291, 0.0027777779100529150132),
        (0.3, 0.08345860179452761332, 0.0027897228403548615213),
        (0.7, 0.084021927185052769425, 0.002843803523077435572),
        (1.4, 0.086189141587410434913, 0.0030574330448036090979),
        (2.0, 0.089476846016417324248, 0.003398471460732663601),
        (2.9, 0.097977215958399913769, 0.0043757955038911890368),
        (3.0, 0.099291970394002369646, 0.004539349697833764318),
        (3.1, 0.1007035427355657541, 0.0047186615625014871242),
        (4.0, 0.11970719429503572047, 0.0075097134356702349533),
        (5.5, 0.25322048435221478312, 0.04727230119782994276),
    ];

    #[test]
    fn beta_and_its_derivative_match_high_precision_values() {
        for (th, b, g) in REFERENCE {
            let (bb, gg) = beta_gamma(th * th);
            assert!(((bb - b) / b).abs() < 2e-15, "β({th}) = {bb}, want {b}");
            assert!(((gg - g) / g).abs() < 3e-15, "γ({th}) = {gg}, want {g}");
        }
        // Both branches at the switch point θ = 3.
        let (bs, gs) = series2::<30>(SERIES_SWITCH_THETA2);
        let (bc, gc) = beta_gamma(SERIES_SWITCH_THETA2);
        assert!(((bs - bc) / bc).abs() < 1e-15, "{bs} vs {bc}");
        assert!(((gs - gc) / gc).abs() < 2e-15, "{gs} vs {gc}");
        // γ is β'/θ: central differences of β in θ.
        for th in [0.1, 1.0, 2.5, 2.999, 3.001, 4.5] {
            let e = 1e-5;
            let d = (beta((th + e) * (th + e)) - beta((th - e) * (th - e))) / (2.0 * e);
            assert!((d / th - beta_gamma(th * th).1).abs() < 1e-9, "θ = {th}");
        }
        assert_eq!(beta_gamma(0.0), (1.0 / 12.0, 1.0 / 360.0));
        assert_eq!(sinc(0.0), 1.0);
        assert!((sinc(0.2499) - 0.2499f64.sqrt().sin() / 0.2499f64.sqrt()).abs() < 1e-16);
    }

    /// The model against the exact flow `g ← exp(−u^ dt) g` read back through `so3_log`.
    #[test]
    fn model_matches_the_exact_error_flow() {
        let p = RhcProblem::new(weights());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (tc, te) in angles(&mut rng) {
            let (tc, te) = (tc.min(2.6), te.min(2.6));
            let z = state(&mut rng, tc, te);
            let u = vec12(&mut rng, 1.0);
            let mut f = Vector12::zeros();
            p.state_eq(0.0, &z, &u, &mut f);
            let dt = 1e-5;
            for o in [0, 6] {
                let g = Pose::new(so3_exp(&v3(&z, o + 3)), v3(&z, o));
                let ui = Twist::from_column_slice(&u.as_slice()[o..o + 6]);
                let ahead = Pose::exp(&(ui * -dt)).compose(&g);
                let back = Pose::exp(&(ui * dt)).compose(&g);
                let dp = (ahead.pos - back.pos) / (2.0 * dt);
                let dr = (so3_log(&ahead.rot) - so3_log(&back.rot)) / (2.0 * dt);
                assert!((dp - v3(&f, o)).norm() < 1e-8, "ṗ at θ = {tc}, {te}");
                assert!(
                    (dr - v3(&f, o + 3)).norm() < 1e-7,
                    "ṙ at θ = {tc}, {te}: {dr} vs {}",
                    v3(&f, o + 3)
                );
            }
        }
    }

    #[test]
    fn hamiltonian_derivatives_match_central_differences() {
        let p = RhcProblem::new(weights());
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let ham = |z: &Vector12, u: &Vector12, l: &Vector12| {
            let mut f = Vector12::zeros();
            p.state_eq(0.0, z, u, &mut f);
            p.stage_cost(z, u) + l.dot(&f)
        };
        for (tc, te) in angles(&mut rng) {
            let z = state(&mut rng, tc, te);
            let u = vec12(&mut rng, 2.0);
            let l = vec12(&mut rng, 5.0);
            let (mut hx, mut hu) = (Vector12::zeros(), Vector12::zeros());
            p.hx_hu(0.0, &z, &u, &l, &mut hx, &mut hu);
            let (mut hx2, mut hu2) = (Vector12::zeros(), Vector12::zeros());
            p.hx(0.0, &z, &u, &l, &mut hx2);
            p.hu(0.0, &z, &u, &l, &mut hu2);
            assert_eq!((hx, hu), (hx2, hu2));
            // The forward pass's cache gives exactly the same derivatives.
            let (mut f, mut f2, mut cache) = (Vector12::zeros(), Vector12::zeros(), [0.0; 16]);
            p.state_eq(0.0, &z, &u, &mut f);
            p.state_eq_cached(0.0, &z, &u, &mut f2, &mut cache);
            assert_eq!(f, f2);
            p.hx_hu_cached(0.0, &z, &u, &l, &mut hx2, &mut hu2, &cache);
            assert_eq!((hx, hu), (hx2, hu2));
            let e = 1e-5;
            for k in 0..12 {
                let d = Vector12::from_fn(|i, _| if i == k { e } else { 0.0 });
                let fx = (ham(&(z + d), &u, &l) - ham(&(z - d), &u, &l)) / (2.0 * e);
                let fu = (ham(&z, &(u + d), &l) - ham(&z, &(u - d), &l)) / (2.0 * e);
                assert!(
                    (fx - hx[k]).abs() < 1e-7 * (1.0 + fx.abs()),
                    "H_x[{k}] θ = ({tc}, {te}): {} vs fd {fx}",
                    hx[k]
                );
                assert!(
                    (fu - hu[k]).abs() < 1e-7 * (1.0 + fu.abs()),
                    "H_u[{k}] θ = ({tc}, {te}): {} vs fd {fu}",
                    hu[k]
                );
            }
        }
    }

    /// The two-lane implementation against the per-subsystem scalar reference.
    #[test]
    fn two_lane_stage_functions_match_the_per_subsystem_reference() {
        let p = RhcProblem::new(weights());
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let mut list = angles(&mut rng);
        list.extend([(3.5, 0.1), (0.2, 4.0), (3.1, 3.1), (0.4, 0.6)]);
        for (tc, te) in list {
            let z = state(&mut rng, tc, te);
            let u = vec12(&mut rng, 2.0);
            let l = vec12(&mut rng, 5.0);
            let (mut f, mut hx, mut hu) = (Vector12::zeros(), Vector12::zeros(), Vector12::zeros());
            p.state_eq(0.0, &z, &u, &mut f);
            p.hx_hu(0.0, &z, &u, &l, &mut hx, &mut hu);
            let (mut f2, mut hx2, mut hu2) =
                (Vector12::zeros(), Vector12::zeros(), Vector12::zeros());
            for (sub, o) in [(&p.c, 0), (&p.e, 6)] {
                let r = v3(&z, o + 3);
                let a = angle_terms(&r);
                let (pd, rd) = sub_f(&v3(&z, o), &r, &v3(&u, o), &v3(&u, o + 3), a[1]);
                put3(&mut f2, o, &pd);
                put3(&mut f2, o + 3, &rd);
                let [hp, hr, hv, hw] = sub.hx_hu(
                    &v3(&z, o),
                    &r,
                    &v3(&u, o),
                    &v3(&u, o + 3),
                    &v3(&l, o),
                    &v3(&l, o + 3),
                    a,
                );
                put3(&mut hx2, o, &hp);
                put3(&mut hx2, o + 3, &hr);
                put3(&mut hu2, o, &hv);
                put3(&mut hu2, o + 3, &hw);
            }
            for (a, b) in [(f, f2), (hx, hx2), (hu, hu2)] {
                let d = (a - b).norm();
                assert!(d < 1e-14 * (1.0 + b.norm()), "θ = ({tc}, {te}): {d:e}");
            }
        }
    }

    #[test]
    fn terminal_gradient_is_rho_times_the_error_vector() {
        let p = RhcProblem::new(weights());
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (tc, te) in angles(&mut rng) {
            let z = state(&mut rng, tc, te);
            let mut g = Vector12::zeros();
            p.terminal_grad(0.0, &z, &mut g);
            let e = 1e-6;
            for k in 0..12 {
                let d = Vector12::from_fn(|i, _| if i == k { e } else { 0.0 });
                let fd = (p.terminal_cost(&(z + d)) - p.terminal_cost(&(z - d))) / (2.0 * e);
                assert!((fd - g[k]).abs() < 1e-8 * (1.0 + fd.abs()), "k = {k}");
            }
            // ρx with x = [p, e_R] from the rotation matrices themselves.
            let pose = |o: usize| Pose::new(so3_exp(&v3(&z, o + 3)), v3(&z, o));
            let s = ErrorState::from_poses(pose(0), pose(6));
            assert!((g - s.x * weights().rho).norm() < 1e-13);
            assert!((prediction_state(&s) - z).norm() < 1e-12 * (1.0 + z.norm()));
        }
    }

    /// Lemma 1: at `T = 0` the optimum is the CLF law `u_k = (ρ/2) R⁻¹ x`.
    #[test]
    fn zero_horizon_solution_is_the_clf_law() {
        let w = weights();
        let mut c = Cgmres::new(RhcProblem::new(w), CgmresSettings::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for (tc, te) in angles(&mut rng) {
            let z = state(&mut rng, tc.min(std::f64::consts::FRAC_PI_2), te.min(1.5));
            let rep = c.init(0.0, &z);
            let uk = w.clf_law(&error_vector_of(&z));
            for ui in c.inputs().chunks_exact(12) {
                let d = (Vector12::from_column_slice(ui) - uk).norm();
                assert!(d < 1e-12 * (1.0 + uk.norm()), "θ = ({tc}, {te}): {d:e}");
            }
            assert!(
                rep.zero_horizon_residual < 1e-12 && rep.residual < 1e-12,
                "{rep:?}"
            );
        }
    }

    /// Eq. 16: `V̇ = −xᵀu` along the model.
    #[test]
    fn energy_rate_along_the_model_is_minus_x_dot_u() {
        let p = RhcProblem::new(weights());
        let rho = weights().rho;
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for (tc, te) in angles(&mut rng) {
            let z = state(&mut rng, tc, te);
            let u = vec12(&mut rng, 1.0);
            let mut f = Vector12::zeros();
            p.state_eq(0.0, &z, &u, &mut f);
            let e = 1e-6;
            let vdot =
                (p.terminal_cost(&(z + f * e)) - p.terminal_cost(&(z - f * e))) / (2.0 * e * rho);
            let want = -error_vector_of(&z).dot(&u);
            assert!(
                (vdot - want).abs() < 1e-7,
                "θ = ({tc}, {te}): {vdot} vs {want}"
            );
        }
    }
}
