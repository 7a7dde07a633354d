//! The vector passes of the solver: the dot products, the modified
//! Gram–Schmidt steps and the scalings of GMRES's Arnoldi process, and the solution's
//! update, in one of two arithmetics chosen with the problem's ([`crate::simd`]):
//!
//! - [`Portable`]: SSE2 pairs, products and sums rounded separately (every x86-64 CPU).
//! - `Fused` (x86-64 only): AVX2 quadruples with fused multiply-adds, half the
//!   instructions per entry. Used only inside functions compiled for AVX2 and FMA, and
//!   only where the CPU has both.
//!
//! Each pass sums in a fixed order that depends only on the length, so either
//! arithmetic is deterministic. Over the 120 unknowns of the seed problem an update runs
//! about 30 of these passes: on the seed's closed loop the fused ones took the
//! instructions of an update outside its evaluations of `F` from 20.6k to 12.3k, and
//! 10.1k once their quadruples were indexed unchecked (callgrind), and its p50 from
//! 4.55 µs to 3.95 µs (README, "Speed").

use wide::f64x2;

/// The vector passes of [`super::gmres::Gmres`] in one arithmetic.
pub trait Kernels: Copy {
    /// `aᵀb` over the common length.
    fn dot(a: &[f64], b: &[f64]) -> f64;

    /// `(wᵀw, wᵀv)` in one pass: the same numbers as two calls of [`Kernels::dot`].
    fn dot2(w: &[f64], v: &[f64]) -> (f64, f64);

    /// `w ← w − α v`, then `wᵀu` of the new `w` (its norm² when `u` is `None`), in one
    /// pass: the same numbers as the update followed by [`Kernels::dot`] (the modified
    /// Gram–Schmidt step and the next projection).
    fn axpy_dot(w: &mut [f64], alpha: f64, v: &[f64], u: Option<&[f64]>) -> f64;

    /// `out ← s a`.
    fn scaled(out: &mut [f64], a: &[f64], s: f64);

    /// `w ← s w`.
    fn scale(w: &mut [f64], s: f64);

    /// `x ← x + Σ_j y_j v_j` over the `y.len()` consecutive vectors `v_j` of `basis`,
    /// each `x.len()` long; per entry the terms are added in the order of `j`.
    fn add_combination(x: &mut [f64], basis: &[f64], y: &[f64]);

    /// `‖a‖`.
    #[inline(always)]
    fn norm(a: &[f64]) -> f64 {
        Self::dot(a, a).sqrt()
    }
}

/// SSE2 pairs, products and sums rounded separately.
#[derive(Clone, Copy, Debug)]
pub struct Portable;

/// Lanes of [`Portable`]'s dot products: independent partial sums, so the reduction is
/// not one long chain of dependent additions (and vectorizes).
const DOT_LANES: usize = 8;

/// The [`DOT_LANES`] partial sums of a dot product, held as four pairs: lane `k` is
/// lane `k mod 2` of pair `k / 2`, one two-wide SIMD register each.
#[derive(Clone, Copy, Default)]
struct DotAcc([f64x2; 4]);

/// Entries `2q`, `2q + 1` of a chunk of [`DOT_LANES`].
#[inline(always)]
fn pair(x: &[f64], q: usize) -> f64x2 {
    f64x2::new([x[2 * q], x[2 * q + 1]])
}

impl DotAcc {
    /// Adds `x[k] y[k]` to lane `k` of one chunk of [`DOT_LANES`].
    #[inline(always)]
    fn add(&mut self, x: &[f64], y: &[f64]) {
        for (q, acc) in self.0.iter_mut().enumerate() {
            *acc += pair(x, q) * pair(y, q);
        }
    }

    /// Adds `x[k] y[k]` of one chunk given as pairs.
    #[inline(always)]
    fn add_pairs(&mut self, x: &[f64x2; 4], y: &[f64x2; 4]) {
        for ((acc, x), y) in self.0.iter_mut().zip(x).zip(y) {
            *acc += *x * *y;
        }
    }

    /// The sum in a fixed order, `((s₀ + s₄) + (s₁ + s₅)) + ((s₂ + s₆) + (s₃ + s₇))`,
    /// plus the products of the remainders `x`, `y` in turn.
    #[inline(always)]
    fn sum(self, x: &[f64], y: &[f64]) -> f64 {
        let [p0, p1, p2, p3] = self.0;
        let a = (p0 + p2).to_array();
        let b = (p1 + p3).to_array();
        let mut s = (a[0] + a[1]) + (b[0] + b[1]);
        for (x, y) in x.iter().zip(y) {
            s += x * y;
        }
        s
    }
}

impl Kernels for Portable {
    /// Summed in eight interleaved partial sums.
    #[inline(always)]
    fn dot(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let (ca, cb) = (a.chunks_exact(DOT_LANES), b.chunks_exact(DOT_LANES));
        let (ra, rb) = (ca.remainder(), cb.remainder());
        let mut acc = DotAcc::default();
        for (x, y) in ca.zip(cb) {
            acc.add(x, y);
        }
        acc.sum(ra, rb)
    }

    #[inline(always)]
    fn dot2(w: &[f64], v: &[f64]) -> (f64, f64) {
        let n = w.len().min(v.len());
        let (w, v) = (&w[..n], &v[..n]);
        let (cw, cv) = (w.chunks_exact(DOT_LANES), v.chunks_exact(DOT_LANES));
        let (rw, rv) = (cw.remainder(), cv.remainder());
        let (mut ww, mut wv) = (DotAcc::default(), DotAcc::default());
        for (x, y) in cw.zip(cv) {
            ww.add(x, x);
            wv.add(x, y);
        }
        (ww.sum(rw, rw), wv.sum(rw, rv))
    }

    #[inline(always)]
    fn axpy_dot(w: &mut [f64], alpha: f64, v: &[f64], u: Option<&[f64]>) -> f64 {
        let n = w.len();
        let v = &v[..n];
        let split = n - n % DOT_LANES;
        let (wh, wr) = w.split_at_mut(split);
        let (vh, vr) = v.split_at(split);
        for (wi, vi) in wr.iter_mut().zip(vr) {
            *wi -= alpha * vi;
        }
        let a = f64x2::splat(alpha);
        let mut acc = DotAcc::default();
        // The chunk `w − α v` as pairs, stored back.
        let step = |wc: &mut [f64], vc: &[f64]| {
            let new: [f64x2; 4] = std::array::from_fn(|q| pair(wc, q) - a * pair(vc, q));
            for (o, p) in wc.chunks_exact_mut(2).zip(&new) {
                o.copy_from_slice(p.as_array_ref());
            }
            new
        };
        let chunks = wh
            .chunks_exact_mut(DOT_LANES)
            .zip(vh.chunks_exact(DOT_LANES));
        match u {
            Some(u) => {
                let (uh, ur) = u[..n].split_at(split);
                for ((wc, vc), uc) in chunks.zip(uh.chunks_exact(DOT_LANES)) {
                    let new = step(wc, vc);
                    acc.add_pairs(&new, &std::array::from_fn(|q| pair(uc, q)));
                }
                acc.sum(wr, ur)
            }
            None => {
                for (wc, vc) in chunks {
                    let new = step(wc, vc);
                    acc.add_pairs(&new, &new);
                }
                acc.sum(wr, wr)
            }
        }
    }

    #[inline(always)]
    fn scaled(out: &mut [f64], a: &[f64], s: f64) {
        for (o, ai) in out.iter_mut().zip(a) {
            *o = ai * s;
        }
    }

    #[inline(always)]
    fn scale(w: &mut [f64], s: f64) {
        for wi in w.iter_mut() {
            *wi *= s;
        }
    }

    #[inline(always)]
    fn add_combination(x: &mut [f64], basis: &[f64], y: &[f64]) {
        let n = x.len();
        for (j, yj) in y.iter().enumerate() {
            for (xi, vi) in x.iter_mut().zip(&basis[j * n..(j + 1) * n]) {
                *xi += yj * vi;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub use fused::Fused;

#[cfg(target_arch = "x86_64")]
mod fused {
    use super::Kernels;
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_fmadd_pd, _mm256_fnmadd_pd, _mm256_loadu_pd, _mm256_mul_pd,
        _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };

    /// AVX2 quadruples with fused multiply-adds. Its functions are `#[inline(always)]`
    /// and must only be inlined into functions compiled with
    /// `#[target_feature(enable = "avx2,fma")]` that run where the CPU has both
    /// (`crate::simd`): [`super::super::cgmres::Cgmres::update`]'s fused build.
    #[derive(Clone, Copy, Debug)]
    pub struct Fused;

    /// A quadruple.
    #[inline(always)]
    fn load(quad: &[f64; 4]) -> __m256d {
        // SAFETY: `quad` is four `f64`s; the unaligned load reads exactly them. Only
        // inlined where AVX is enabled (type doc).
        unsafe { _mm256_loadu_pd(quad.as_ptr()) }
    }

    /// `x` into a quadruple.
    #[inline(always)]
    fn store(quad: &mut [f64; 4], x: __m256d) {
        // SAFETY: as in `load`, for a write of the four entries.
        unsafe { _mm256_storeu_pd(quad.as_mut_ptr(), x) }
    }

    /// `a b + c`, one rounding.
    #[inline(always)]
    fn fmadd(a: __m256d, b: __m256d, c: __m256d) -> __m256d {
        // SAFETY: register arithmetic, only inlined where FMA is enabled (type doc).
        unsafe { _mm256_fmadd_pd(a, b, c) }
    }

    /// `c − a b`, one rounding.
    #[inline(always)]
    fn fnmadd(a: __m256d, b: __m256d, c: __m256d) -> __m256d {
        // SAFETY: as in `fmadd`.
        unsafe { _mm256_fnmadd_pd(a, b, c) }
    }

    #[inline(always)]
    fn add(a: __m256d, b: __m256d) -> __m256d {
        // SAFETY: as in `fmadd`.
        unsafe { _mm256_add_pd(a, b) }
    }

    #[inline(always)]
    fn mul(a: __m256d, b: __m256d) -> __m256d {
        // SAFETY: as in `fmadd`.
        unsafe { _mm256_mul_pd(a, b) }
    }

    #[inline(always)]
    fn splat(x: f64) -> __m256d {
        // SAFETY: as in `fmadd`.
        unsafe { _mm256_set1_pd(x) }
    }

    #[inline(always)]
    fn to_array(x: __m256d) -> [f64; 4] {
        bytemuck::cast(x)
    }

    /// Four quadruples of partial sums, four independent chains of fused multiply-adds
    /// (enough to cover their latency): entry `i` of a pass goes to quadruple
    /// `(i mod 16) / 4`, lane `i mod 4`.
    #[derive(Clone, Copy)]
    struct Acc([__m256d; 4]);

    impl Acc {
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: as in `fmadd`.
            Self([unsafe { _mm256_setzero_pd() }; 4])
        }

        /// The sum in a fixed order: the quadruples `(a₀ + a₂) + (a₁ + a₃)`, its lanes
        /// `(l₀ + l₂) + (l₁ + l₃)`, then the products of the remainders `x`, `y` in turn.
        #[inline(always)]
        fn sum(self, x: &[f64], y: &[f64]) -> f64 {
            let [a0, a1, a2, a3] = self.0;
            let l = to_array(add(add(a0, a2), add(a1, a3)));
            let mut s = (l[0] + l[2]) + (l[1] + l[3]);
            for (x, y) in x.iter().zip(y) {
                s += x * y;
            }
            s
        }
    }

    /// A pass over `nq` quadruples that accumulates `M` dot products
    /// at once, each into its own [`Acc`]: `step(q)` gives the `M` products to add for
    /// quadruple `q`, called once for each `q < nq` (the callers' `get_unchecked` rely
    /// on it: with checked indexing LLVM kept a bounds check per quadruple, a third of
    /// a pass's instructions). Written out by chunks of four quadruples so that the accumulators
    /// stay in registers (indexed by `q mod 4` they were kept in memory: one
    /// store-to-load chain per pass).
    #[inline(always)]
    fn accumulate<const M: usize, F: FnMut(usize) -> [(__m256d, __m256d); M]>(
        nq: usize,
        mut step: F,
    ) -> [Acc; M] {
        let mut acc = [Acc::zero(); M];
        #[inline(always)]
        fn add<const M: usize>(acc: &mut [Acc; M], k: usize, p: [(__m256d, __m256d); M]) {
            for (a, (x, y)) in acc.iter_mut().zip(p) {
                a.0[k] = fmadd(x, y, a.0[k]);
            }
        }
        let mut q = 0;
        while q + 4 <= nq {
            let p = [step(q), step(q + 1), step(q + 2), step(q + 3)];
            for (k, p) in p.into_iter().enumerate() {
                add(&mut acc, k, p);
            }
            q += 4;
        }
        // The last one to three quadruples, each with a constant accumulator index (a
        // variable one would send the accumulators to memory).
        if q < nq {
            add(&mut acc, 0, step(q));
        }
        if q + 1 < nq {
            add(&mut acc, 1, step(q + 1));
        }
        if q + 2 < nq {
            add(&mut acc, 2, step(q + 2));
        }
        acc
    }

    /// The quadruples of `s` and the remainder of fewer than four entries.
    #[inline(always)]
    fn quads(s: &[f64]) -> (&[[f64; 4]], &[f64]) {
        let (q, r) = s.split_at(s.len() - s.len() % 4);
        // A length that is a multiple of four, and `[f64; 4]` has `f64`'s alignment: the
        // cast cannot fail.
        (bytemuck::cast_slice(q), r)
    }

    /// The quadruples of `s` and the remainder, to write.
    #[inline(always)]
    fn quads_mut(s: &mut [f64]) -> (&mut [[f64; 4]], &mut [f64]) {
        let split = s.len() - s.len() % 4;
        let (q, r) = s.split_at_mut(split);
        (bytemuck::cast_slice_mut(q), r)
    }

    impl Kernels for Fused {
        #[inline(always)]
        fn dot(a: &[f64], b: &[f64]) -> f64 {
            let n = a.len().min(b.len());
            let ((aq, ar), (bq, br)) = (quads(&a[..n]), quads(&b[..n]));
            let bq = &bq[..aq.len()];
            let [acc] = accumulate(aq.len(), |q| {
                // SAFETY: `accumulate` passes `q < aq.len() = bq.len()`.
                let (x, y) = unsafe { (aq.get_unchecked(q), bq.get_unchecked(q)) };
                [(load(x), load(y))]
            });
            acc.sum(ar, br)
        }

        #[inline(always)]
        fn dot2(w: &[f64], v: &[f64]) -> (f64, f64) {
            let n = w.len().min(v.len());
            let ((wq, wr), (vq, vr)) = (quads(&w[..n]), quads(&v[..n]));
            let vq = &vq[..wq.len()];
            let [ww, wv] = accumulate(wq.len(), |q| {
                // SAFETY: `accumulate` passes `q < wq.len() = vq.len()`.
                let (x, y) = unsafe { (load(wq.get_unchecked(q)), vq.get_unchecked(q)) };
                [(x, x), (x, load(y))]
            });
            (ww.sum(wr, wr), wv.sum(wr, vr))
        }

        #[inline(always)]
        fn axpy_dot(w: &mut [f64], alpha: f64, v: &[f64], u: Option<&[f64]>) -> f64 {
            let n = w.len();
            let (wq, wr) = quads_mut(w);
            let (vq, vr) = quads(&v[..n]);
            let vq = &vq[..wq.len()];
            for (wi, vi) in wr.iter_mut().zip(vr) {
                *wi -= alpha * vi;
            }
            let a = splat(alpha);
            let nq = wq.len();
            // Called by `accumulate` only, which passes `q < nq = wq.len() = vq.len()`.
            let mut step = |q: usize| {
                // SAFETY: `q < nq` (above).
                let (vi, wi) = unsafe { (vq.get_unchecked(q), wq.get_unchecked_mut(q)) };
                let new = fnmadd(a, load(vi), load(wi));
                store(wi, new);
                new
            };
            match u {
                Some(u) => {
                    let (uq, ur) = quads(&u[..n]);
                    let uq = &uq[..nq];
                    let [acc] = accumulate(nq, |q| {
                        // SAFETY: `q < nq = uq.len()` (above).
                        let ui = unsafe { uq.get_unchecked(q) };
                        [(step(q), load(ui))]
                    });
                    acc.sum(wr, ur)
                }
                None => {
                    let [acc] = accumulate(nq, |q| {
                        let new = step(q);
                        [(new, new)]
                    });
                    acc.sum(wr, wr)
                }
            }
        }

        #[inline(always)]
        fn scaled(out: &mut [f64], a: &[f64], s: f64) {
            let n = out.len().min(a.len());
            let ((oq, or), (aq, ar)) = (quads_mut(&mut out[..n]), quads(&a[..n]));
            let sv = splat(s);
            for (o, x) in oq.iter_mut().zip(aq) {
                store(o, mul(load(x), sv));
            }
            for (o, x) in or.iter_mut().zip(ar) {
                *o = x * s;
            }
        }

        #[inline(always)]
        fn scale(w: &mut [f64], s: f64) {
            let (wq, wr) = quads_mut(w);
            let sv = splat(s);
            for x in wq.iter_mut() {
                let scaled = mul(load(x), sv);
                store(x, scaled);
            }
            for x in wr.iter_mut() {
                *x *= s;
            }
        }

        /// One pass per `v_j` (per entry the same order of additions as one pass over
        /// all of them, without its chain of dependent multiply-adds per entry).
        #[inline(always)]
        fn add_combination(x: &mut [f64], basis: &[f64], y: &[f64]) {
            let n = x.len();
            for (vj, yj) in basis.chunks_exact(n.max(1)).zip(y) {
                let (xq, xr) = quads_mut(x);
                let (vq, vr) = quads(vj);
                let c = splat(*yj);
                for (xi, vi) in xq.iter_mut().zip(vq) {
                    let sum = fmadd(c, load(vi), load(xi));
                    store(xi, sum);
                }
                for (xi, vi) in xr.iter_mut().zip(vr) {
                    *xi += yj * vi;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `a b + c` as `K` rounds it: twice, or once (`f64::mul_add`, the correctly rounded
    /// fused operation, computed independently of the AVX2 instruction).
    fn madd(fused: bool, a: f64, b: f64, c: f64) -> f64 {
        if fused {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }

    /// The passes against the operations written one by one, entry by entry, for every
    /// remainder length: the fused passes are the separate operations bit for bit, and
    /// every pass is within a few ulp of the same sum taken with compensation.
    #[inline(always)]
    fn check_passes<K: Kernels>(fused: bool) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in 0..70 {
            let mut vec = || {
                (0..n)
                    .map(|_| rng.random_range(-2.0..2.0))
                    .collect::<Vec<f64>>()
            };
            let (w, v, u) = (vec(), vec(), vec());
            let alpha = 0.37;
            assert_eq!(K::dot2(&w, &v), (K::dot(&w, &w), K::dot(&w, &v)), "n = {n}");
            let exact = compensated_dot(&w, &v);
            let scale: f64 = w.iter().zip(&v).map(|(a, b)| (a * b).abs()).sum();
            assert!(
                (K::dot(&w, &v) - exact).abs() <= 4.0 * f64::EPSILON * scale,
                "n = {n}"
            );
            let separate: Vec<f64> = w
                .iter()
                .zip(&v)
                .map(|(wi, vi)| madd(fused, -alpha, *vi, *wi))
                .collect();
            for next in [Some(u.as_slice()), None] {
                let mut passed = w.clone();
                let d = K::axpy_dot(&mut passed, alpha, &v, next);
                if fused {
                    // The remainder is updated as written (`w − α v`, two roundings).
                    let split = n - n % 4;
                    assert_eq!(passed[..split], separate[..split], "n = {n}");
                } else {
                    assert_eq!(passed, separate, "n = {n}");
                }
                let expected = K::dot(&passed, next.unwrap_or(&passed));
                assert_eq!(d.to_bits(), expected.to_bits(), "n = {n}");
            }
            let mut scaled = vec![0.0; n];
            K::scaled(&mut scaled, &w, alpha);
            let mut in_place = w.clone();
            K::scale(&mut in_place, alpha);
            let products: Vec<f64> = w.iter().map(|x| x * alpha).collect();
            assert_eq!(scaled, products);
            assert_eq!(in_place, products);
            for m in 0..4 {
                let basis: Vec<f64> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let y: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..1.0)).collect();
                let mut x = u.clone();
                K::add_combination(&mut x, &basis, &y);
                let split = if fused { n - n % 4 } else { 0 };
                for i in 0..n {
                    let terms = (0..m).map(|j| (y[j], basis[j * n + i]));
                    let e = terms.fold(u[i], |s, (yj, vj)| madd(fused && i < split, yj, vj, s));
                    assert_eq!(x[i].to_bits(), e.to_bits(), "n = {n}, m = {m}, i = {i}");
                }
            }
        }
    }

    /// `aᵀb` by Ogita–Rump–Oishi's Dot2 (twice the working precision).
    fn compensated_dot(a: &[f64], b: &[f64]) -> f64 {
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for (x, y) in a.iter().zip(b) {
            let p = x * y;
            let pe = x.mul_add(*y, -p);
            let t = s + p;
            let z = t - s;
            c += (s - (t - z)) + (p - z) + pe;
            s = t;
        }
        s + c
    }

    #[test]
    fn portable_passes_are_the_separate_operations_bit_for_bit() {
        check_passes::<Portable>(false);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn check_fused_passes() {
        check_passes::<Fused>(true);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fused_passes_are_the_separate_fused_operations_bit_for_bit() {
        crate::simd::run_where_fma(check_fused_passes);
    }
}
