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
use std::ops::{Add, Index, IndexMut, Mul, Neg, Sub};
use wide::f64x2;

/// A pair `[c, e]`, one lane per subsystem: one SSE2 register (`wide::f64x2`), so every
/// operation is one packed instruction and none is left to the auto-vectorizer (which
/// split about half of them into two scalar ones). The same IEEE operations lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct L2(f64x2);

impl L2 {
    #[inline(always)]
    pub fn new(lanes: [f64; 2]) -> Self {
        Self(f64x2::new(lanes))
    }
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Self(f64x2::splat(v))
    }
    /// `[c, e]`.
    #[inline(always)]
    pub fn lanes(self) -> [f64; 2] {
        self.0.to_array()
    }
    #[inline(always)]
    fn max(self) -> f64 {
        let [c, e] = self.lanes();
        c.max(e)
    }
    /// `f` of each lane (a scalar function without a two-lane form).
    #[inline(always)]
    fn map(self, f: fn(f64) -> f64) -> Self {
        let [c, e] = self.lanes();
        Self::new([f(c), f(e)])
    }
    /// Pair `k` of a run of consecutive pairs (entries `2k`, `2k + 1`).
    #[inline(always)]
    fn read(s: &[f64], k: usize) -> Self {
        Self::new([s[2 * k], s[2 * k + 1]])
    }
    /// `pairs` into consecutive entries of `out`.
    #[inline(always)]
    fn write(out: &mut [f64], pairs: &[L2]) {
        for (o, l) in out.chunks_exact_mut(2).zip(pairs) {
            o.copy_from_slice(&l.lanes());
        }
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for L2 {
            type Output = L2;
            #[inline(always)]
            fn $f(self, o: L2) -> L2 {
                L2(self.0 $op o.0)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl Neg for L2 {
    type Output = L2;
    /// IEEE negation, the sign bit flipped. (`wide`'s own `-x` is `0 − x`, which differs
    /// at `x = +0`, so LLVM may not fold it into a fused multiply-subtract: each `a b − c`
    /// of the FMA build took a subtraction from zero besides its FMA.)
    #[inline(always)]
    fn neg(self) -> L2 {
        L2(self.0 ^ f64x2::splat(-0.0))
    }
}

/// How the hot path rounds `a b + c`: twice, as written ([`Plain`], every target), or
/// once ([`Fused`], the FMA instruction, chosen at run time by [`crate::simd`]). The
/// sweep is written once over this choice; with [`Plain`] it is, bit for bit, the
/// arithmetic of the generic stage functions.
pub trait Madd: Copy {
    /// `a b + c`.
    fn madd(a: L2, b: L2, c: L2) -> L2;
    /// `a b − c`.
    #[inline(always)]
    fn msub(a: L2, b: L2, c: L2) -> L2 {
        Self::madd(a, b, -c)
    }
    /// `c − a b`.
    #[inline(always)]
    fn nmadd(a: L2, b: L2, c: L2) -> L2 {
        Self::madd(-a, b, c)
    }
}

/// Products and sums rounded separately (the written arithmetic).
#[derive(Clone, Copy, Debug)]
pub struct Plain;

impl Madd for Plain {
    #[inline(always)]
    fn madd(a: L2, b: L2, c: L2) -> L2 {
        a * b + c
    }
    // The written forms (the same numbers as `madd` of a negation: a sign flip is exact).
    #[inline(always)]
    fn msub(a: L2, b: L2, c: L2) -> L2 {
        a * b - c
    }
    #[inline(always)]
    fn nmadd(a: L2, b: L2, c: L2) -> L2 {
        c - a * b
    }
}

/// Fused multiply-add, one rounding: private to this module, used only by
/// [`residual_fma`], which is compiled with FMA and called only where the CPU has it.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
struct Fused;

#[cfg(target_arch = "x86_64")]
impl Madd for Fused {
    #[inline(always)]
    fn madd(a: L2, b: L2, c: L2) -> L2 {
        use std::arch::x86_64::{__m128d, _mm_fmadd_pd};
        let m = |x: L2| -> __m128d { bytemuck::cast(x.0) };
        // SAFETY: `Fused` is private and used only inside `residual_fma`, which carries
        // `#[target_feature(enable = "avx2,fma")]` and runs only where `crate::simd`
        // detected both.
        L2(bytemuck::cast(unsafe { _mm_fmadd_pd(m(a), m(b), m(c)) }))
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
    /// Entries `o..o+3` (subsystem c) and `o+6..o+9` (subsystem e) of `v` (a
    /// [`Vector12`] or one step's 12 entries of a flat sequence).
    #[inline(always)]
    pub fn load<S: Index<usize, Output = f64> + ?Sized>(v: &S, o: usize) -> Self {
        Self {
            x: L2::new([v[o], v[o + 6]]),
            y: L2::new([v[o + 1], v[o + 7]]),
            z: L2::new([v[o + 2], v[o + 8]]),
        }
    }
    #[inline(always)]
    pub fn store<S: IndexMut<usize, Output = f64> + ?Sized>(&self, v: &mut S, o: usize) {
        let ([xc, xe], [yc, ye], [zc, ze]) = (self.x.lanes(), self.y.lanes(), self.z.lanes());
        v[o] = xc;
        v[o + 1] = yc;
        v[o + 2] = zc;
        v[o + 6] = xe;
        v[o + 7] = ye;
        v[o + 8] = ze;
    }
    #[inline(always)]
    fn dot(&self, o: &V3) -> L2 {
        self.dot_m::<Plain>(o)
    }
    /// `x₁x₂ + y₁y₂ + z₁z₂`, summed left to right.
    #[inline(always)]
    fn dot_m<M: Madd>(&self, o: &V3) -> L2 {
        M::madd(self.z, o.z, M::madd(self.y, o.y, self.x * o.x))
    }
    #[inline(always)]
    fn cross(&self, o: &V3) -> V3 {
        self.cross_m::<Plain>(o)
    }
    #[inline(always)]
    fn cross_m<M: Madd>(&self, o: &V3) -> V3 {
        V3 {
            x: M::msub(self.y, o.z, self.z * o.y),
            y: M::msub(self.z, o.x, self.x * o.z),
            z: M::msub(self.x, o.y, self.y * o.x),
        }
    }
    /// `self s + c`.
    #[inline(always)]
    fn scale_add<M: Madd>(&self, s: L2, c: &V3) -> V3 {
        V3 {
            x: M::madd(self.x, s, c.x),
            y: M::madd(self.y, s, c.y),
            z: M::madd(self.z, s, c.z),
        }
    }
    /// `c − self s`.
    #[inline(always)]
    fn scale_sub_from<M: Madd>(&self, s: L2, c: &V3) -> V3 {
        V3 {
            x: M::nmadd(self.x, s, c.x),
            y: M::nmadd(self.y, s, c.y),
            z: M::nmadd(self.z, s, c.z),
        }
    }
    /// `self ∘ o + c` (entrywise product).
    #[inline(always)]
    fn mul_add<M: Madd>(&self, o: &V3, c: &V3) -> V3 {
        V3 {
            x: M::madd(self.x, o.x, c.x),
            y: M::madd(self.y, o.y, c.y),
            z: M::madd(self.z, o.z, c.z),
        }
    }
    /// `self ∘ o − c`.
    #[inline(always)]
    fn mul_sub<M: Madd>(&self, o: &V3, c: &V3) -> V3 {
        V3 {
            x: M::msub(self.x, o.x, c.x),
            y: M::msub(self.y, o.y, c.y),
            z: M::msub(self.z, o.z, c.z),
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
    /// The angle as the forward pass left it (`cache[..8]`, or a [`Step`]'s last four
    /// pairs).
    #[inline(always)]
    pub fn from_cache(c: &[f64]) -> Self {
        Self {
            th2: L2::read(c, 0),
            b: L2::read(c, 1),
            g: L2::read(c, 2),
            s: L2::read(c, 3),
        }
    }
    #[inline(always)]
    fn to_cache(self, c: &mut [f64]) {
        L2::write(c, &[self.th2, self.b, self.g, self.s]);
    }
}

/// `Σ_{k<N} c_k z^k` in both lanes by Estrin's scheme: pairs `c_{2k} + c_{2k+1} z`,
/// then pairs of those in `z²`, `z⁴`, …: a dependency chain of `⌈log₂ N⌉` steps
/// where Horner's has `N − 1`. The series sits on the forward pass's critical path
/// (`β` of one step feeds the next step's angle), so its latency is the pass's.
/// Same accuracy here (tested against 40-digit values): the coefficients fall by
/// about `4π² ≈ 39.5×` per power of `z`, and `z < 9`.
#[inline(always)]
fn estrin<M: Madd, const N: usize>(c: &[f64], z: L2) -> L2 {
    let mut t = [L2::splat(0.0); N];
    for (t, c) in t.iter_mut().zip(c) {
        *t = L2::splat(*c);
    }
    let mut len = N;
    let mut p = z;
    while len > 1 {
        let half = len / 2;
        for k in 0..half {
            t[k] = M::madd(t[2 * k + 1], p, t[2 * k]);
        }
        if len % 2 == 1 {
            t[half] = t[len - 1];
        }
        len = half + len % 2;
        p = p * p;
    }
    t[0]
}

/// The first `N` terms of the series of `β` and `γ` in both lanes.
#[inline(always)]
fn series2<M: Madd, const N: usize>(z: L2) -> (L2, L2) {
    (
        estrin::<M, N>(&BETA_SERIES, z),
        estrin::<M, N>(&GAMMA_SERIES, z),
    )
}

/// [`super::beta_gamma`] and [`super::sinc`] of both lanes; the series length is
/// chosen by the larger `θ²` (the brackets of `beta_gamma`).
#[inline(always)]
pub fn angle_terms(r: &V3) -> Angle {
    angle_terms_m::<Plain>(r)
}

/// [`angle_terms`] rounded as `M` says.
#[inline(always)]
fn angle_terms_m<M: Madd>(r: &V3) -> Angle {
    let th2 = r.dot_m::<M>(r);
    let m = th2.max();
    let (b, g) = if m < 0.25 {
        series2::<M, 8>(th2)
    } else if m < 2.25 {
        series2::<M, 14>(th2)
    } else if m < 5.0625 {
        series2::<M, 19>(th2)
    } else if m < SERIES_SWITCH_THETA2 {
        series2::<M, 30>(th2)
    } else {
        let (bc, gc) = beta_gamma(th2.lanes()[0]);
        let (be, ge) = beta_gamma(th2.lanes()[1]);
        (L2::new([bc, be]), L2::new([gc, ge]))
    };
    let s = if m < 0.25 {
        estrin::<M, 8>(&SINC_SERIES, th2)
    } else {
        th2.map(sinc)
    };
    Angle { th2, b, g, s }
}

/// `(ṗ, ṙ)` of both subsystems (module doc of [`super`]):
/// `ṗ = p × ω − v`, `ṙ = −J_l⁻¹(r) ω = −(ω − ½ r × ω + β r × (r × ω))`.
#[inline(always)]
fn flow<M: Madd>(p: &V3, r: &V3, v: &V3, w: &V3, b: L2) -> (V3, V3) {
    let rw = r.cross_m::<M>(w);
    let w_half = *w - rw.scale(L2::splat(0.5));
    (
        p.cross_m::<M>(w) - *v,
        -r.cross_m::<M>(&rw).scale_add::<M>(b, &w_half),
    )
}

/// `ż` of both subsystems; leaves their [`Angle`] in `cache[..8]`.
#[inline(always)]
pub fn state_eq(z: &Vector12, u: &Vector12, out: &mut Vector12, cache: &mut StageCache) {
    let (p, r) = (V3::load(z, 0), V3::load(z, 3));
    let (v, w) = (V3::load(u, 0), V3::load(u, 3));
    let a = angle_terms(&r);
    a.to_cache(cache);
    let (pd, rd) = flow::<Plain>(&p, &r, &v, &w, a.b);
    pd.store(out, 0);
    rd.store(out, 3);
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
    let step = Step {
        p: V3::load(s.x, 0),
        r: V3::load(s.x, 3),
        v: V3::load(s.u, 0),
        w: V3::load(s.u, 3),
        a,
    };
    let [hp, hr, hv, hw] =
        step.derivatives::<Plain>(k, w_dyn, &V3::load(s.lambda, 0), &V3::load(s.lambda, 3));
    hp.store(hx, 0);
    hr.store(hx, 3);
    hv.store(hu, 0);
    hw.store(hu, 3);
}

/// One step of the horizon on lanes, as the forward pass leaves it for the backward
/// sweep: the state `(p, r)`, the input `(v, ω)` and the [`Angle`] of `r`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Step {
    p: V3,
    r: V3,
    v: V3,
    w: V3,
    a: Angle,
}

/// `f64`s of sweep scratch per step of [`residual`]: a [`Step`].
pub const STEP_SCRATCH: usize = 32;

impl Step {
    /// `[H_p, H_r, H_v, H_ω]` with the costate `(λ_p, λ_r)`, and `w_dyn` the angular
    /// velocity of the dynamics (module doc of [`super`]).
    #[inline(always)]
    fn derivatives<M: Madd>(&self, k: &Weights, w_dyn: V3, lp: &V3, lr: &V3) -> [V3; 4] {
        let Self {
            p,
            r,
            v,
            w: w_in,
            a,
        } = self;
        let w = w_dyn;
        let Angle { th2, b, g, s: sc } = *a;
        let half = L2::splat(0.5);
        let r_w = r.dot_m::<M>(&w);
        let r_l = r.dot_m::<M>(lr);
        let l_w = lr.dot_m::<M>(&w);
        let wxl = w.cross_m::<M>(lr);
        // q_R s + 2 β (λ·ω) − γ ((r·λ)(r·ω) − θ² (λ·ω)), summed left to right.
        let inner = M::msub(r_l, r_w, th2 * l_w);
        let coef = M::nmadd(g, inner, M::madd(L2::splat(2.0) * b, l_w, k.q_r * sc));
        let rxl = r.cross_m::<M>(lr);
        let jt_l = r
            .cross_m::<M>(&rxl)
            .scale_add::<M>(b, &rxl.scale_add::<M>(half, lr));
        let mixed = lr.scale_add::<M>(r_w, &w.scale(r_l));
        [
            p.scale_add::<M>(k.q_p2, &w.cross_m::<M>(lp)),
            mixed.scale_sub_from::<M>(b, &r.scale_add::<M>(coef, &wxl.scale(half))),
            k.r2_v.mul_sub::<M>(v, lp),
            k.r2_w.mul_add::<M>(w_in, &lp.cross_m::<M>(p)) - jt_l,
        ]
    }

    /// The step as 16 consecutive lane pairs.
    #[inline(always)]
    fn store(&self, out: &mut [f64]) {
        let Self { p, r, v, w, a } = self;
        L2::write(
            out,
            &[p.x, p.y, p.z, r.x, r.y, r.z, v.x, v.y, v.z, w.x, w.y, w.z],
        );
        a.to_cache(&mut out[24..]);
    }

    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        // A function, not a closure: a closure is not inlined into the AVX2/FMA build.
        #[inline(always)]
        fn v3(s: &[f64], k: usize) -> V3 {
            V3 {
                x: L2::read(s, k),
                y: L2::read(s, k + 1),
                z: L2::read(s, k + 2),
            }
        }
        Self {
            p: v3(s, 0),
            r: v3(s, 3),
            v: v3(s, 6),
            w: v3(s, 9),
            a: Angle::from_cache(&s[24..]),
        }
    }
}

/// `F(U, z₀, ·)` of the static-target problem ([`crate::solver::Sweep::generic`] over
/// [`state_eq`], the terminal gradient `ρ [p, (sin θ/θ) r]` and [`hx_hu`]) fused on
/// lanes: the state, costate and [`Step`]s stay in lane pairs, so only `U` and `F`
/// are split into subsystems. With [`Plain`] the same operations in the same order, so
/// the same numbers bit for bit (tested); with `Fused` one rounding per `a b + c`.
/// `scratch` holds [`STEP_SCRATCH`] per step.
#[inline(always)]
pub fn residual<M: Madd>(
    k: &Weights,
    rho: f64,
    scratch: &mut [f64],
    dtau: f64,
    z0: &Vector12,
    u: &[f64],
    out: &mut [f64],
) {
    let dt = L2::splat(dtau);
    let (mut p, mut r) = (V3::load(z0, 0), V3::load(z0, 3));
    for (ui, si) in u
        .chunks_exact(12)
        .zip(scratch.chunks_exact_mut(STEP_SCRATCH))
    {
        let (v, w) = (V3::load(ui, 0), V3::load(ui, 3));
        let a = angle_terms_m::<M>(&r);
        let (pd, rd) = flow::<M>(&p, &r, &v, &w, a.b);
        Step { p, r, v, w, a }.store(si);
        p = pd.scale_add::<M>(dt, &p);
        r = rd.scale_add::<M>(dt, &r);
    }
    let th2 = r.dot_m::<M>(&r);
    let rho = L2::splat(rho);
    let mut lp = p.scale(rho);
    let mut lr = r.scale(th2.map(sinc)).scale(rho);
    for (oi, si) in out
        .chunks_exact_mut(12)
        .zip(scratch.chunks_exact(STEP_SCRATCH))
        .rev()
    {
        let step = Step::load(si);
        let [hp, hr, hv, hw] = step.derivatives::<M>(k, step.w, &lp, &lr);
        hv.store(oi, 0);
        hw.store(oi, 3);
        lp = hp.scale_add::<M>(dt, &lp);
        lr = hr.scale_add::<M>(dt, &lr);
    }
}

/// [`residual`] with fused multiply-adds, compiled for CPUs with AVX2 and FMA (the
/// three-operand encoding spares the register copies of SSE2's two-operand one).
///
/// # Safety
/// Only where the CPU has AVX2 and FMA ([`crate::simd::fused`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn residual_fma(
    k: &Weights,
    rho: f64,
    scratch: &mut [f64],
    dtau: f64,
    z0: &Vector12,
    u: &[f64],
    out: &mut [f64],
) {
    residual::<Fused>(k, rho, scratch, dtau, z0, u, out);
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
    let (c2c, c3c) = exp_coefficients(th2.lanes()[0]);
    let (c2e, c3e) = exp_coefficients(th2.lanes()[1]);
    (L2::new([c2c, c2e]), L2::new([c3c, c3e]))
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
