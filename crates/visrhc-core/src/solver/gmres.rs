//! Matrix-free GMRES (Saad & Schultz 1986), the linear solver inside C/GMRES
//! (Ohtsuka 2004): restart-free, at most `kmax` iterations, modified Gram–Schmidt
//! Arnoldi, Givens rotations on the Hessenberg matrix. All workspaces are allocated
//! by [`Gmres::new`]; [`Gmres::solve_from_residual`] allocates nothing.

use super::kernels::{Kernels, Portable};

/// What one GMRES solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GmresReport {
    /// Arnoldi iterations performed (≤ `kmax`; fewer once the residual is down to
    /// `rtol ‖r₀‖`, on an exact breakdown, or on a zero or non-finite initial residual).
    pub iterations: usize,
    /// `‖r₀‖`, the residual of the initial guess.
    pub initial_residual: f64,
    /// `‖b − A x‖` of the returned `x`, as tracked by the Givens rotations (exact in
    /// exact arithmetic).
    pub residual: f64,
}

/// Preallocated GMRES workspace for systems of size up to `n_max` and up to
/// `kmax_max` iterations.
#[derive(Clone, Debug)]
pub struct Gmres {
    n_max: usize,
    kmax_max: usize,
    /// Krylov basis, `kmax_max + 1` vectors of length `n_max`, stored contiguously.
    basis: Vec<f64>,
    /// Hessenberg matrix, column-major, `kmax_max` columns of length `kmax_max + 1`.
    hess: Vec<f64>,
    cs: Vec<f64>,
    sn: Vec<f64>,
    g: Vec<f64>,
    y: Vec<f64>,
}

/// `h_{k+1,k} ≤ BREAKDOWN ‖A v_k‖` counts as an exact breakdown: what is left of
/// `A v_k` after orthogonalization is rounding noise.
const BREAKDOWN: f64 = 1e-13;

/// The rotation `(c, s)` with `[c s; −s c] [a; b] = [r; 0]`.
#[inline]
fn givens(a: f64, b: f64) -> (f64, f64) {
    if b == 0.0 {
        (1.0, 0.0)
    } else {
        // `hypot` scaled by hand: as safe from overflow and underflow, without the
        // library call (a few per cent of an update).
        let m = a.abs().max(b.abs());
        let (x, y) = (a / m, b / m);
        let r = (x * x + y * y).sqrt();
        (x / r, y / r)
    }
}

impl Gmres {
    /// Workspace for systems of size `n ≤ n_max` solved in `kmax ≤ kmax_max` iterations.
    pub fn new(n_max: usize, kmax_max: usize) -> Self {
        let kmax_max = kmax_max.max(1);
        Self {
            n_max,
            kmax_max,
            basis: vec![0.0; (kmax_max + 1) * n_max],
            hess: vec![0.0; (kmax_max + 1) * kmax_max],
            cs: vec![0.0; kmax_max],
            sn: vec![0.0; kmax_max],
            g: vec![0.0; kmax_max + 1],
            y: vec![0.0; kmax_max],
        }
    }

    /// The largest system size this workspace takes.
    pub fn n_max(&self) -> usize {
        self.n_max
    }

    /// The largest iteration count this workspace takes.
    pub fn kmax_max(&self) -> usize {
        self.kmax_max
    }

    /// The GMRES correction: given `r0 = b − A x` for the current `x`, adds the
    /// minimiser of `‖r0 − A d‖` over the Krylov space `K_k(A, r0)` to `x`
    /// (C/GMRES computes `r0` directly from function values, saving one `apply`).
    /// `k` is `kmax`, or the first `k` at which the residual `‖r0 − A d‖` (known from
    /// the Givens rotations without an `apply`) is at most `rtol ‖r0‖`; `rtol = 0`
    /// always takes `kmax` iterations (short of a breakdown).
    ///
    /// The vector passes run in the [`Portable`] arithmetic (the crate's `solve_with` takes
    /// the arithmetic as a parameter).
    pub fn solve_from_residual<A: FnMut(&[f64], &mut [f64])>(
        &mut self,
        kmax: usize,
        rtol: f64,
        apply: A,
        r0: &[f64],
        x: &mut [f64],
    ) -> GmresReport {
        self.solve_with::<Portable, A>(kmax, rtol, apply, r0, x)
    }

    /// [`Gmres::solve_from_residual`] with the vector passes in the arithmetic `K`.
    /// Always inlined, so that a caller compiled for AVX2 and FMA (the fused build of
    /// [`super::cgmres::Cgmres::update`]) compiles the passes that way too.
    #[inline(always)]
    pub(crate) fn solve_with<K: Kernels, A: FnMut(&[f64], &mut [f64])>(
        &mut self,
        kmax: usize,
        rtol: f64,
        mut apply: A,
        r0: &[f64],
        x: &mut [f64],
    ) -> GmresReport {
        let n = x.len().min(self.n_max).min(r0.len());
        let kmax = kmax.min(self.kmax_max).min(n);
        let ld = self.kmax_max + 1; // leading dimension of `hess`
        let beta = K::norm(&r0[..n]);
        let mut report = GmresReport {
            iterations: 0,
            initial_residual: beta,
            residual: beta,
        };
        if beta == 0.0 || !beta.is_finite() || kmax == 0 {
            return report;
        }
        let tolerance = rtol * beta;
        let inv_beta = 1.0 / beta;
        K::scaled(&mut self.basis[..n], &r0[..n], inv_beta);
        self.g[..=kmax].fill(0.0);
        self.g[0] = beta;
        let mut m = 0;
        for k in 0..kmax {
            // w = A v_k, written into basis slot k + 1.
            {
                let (done, rest) = self.basis.split_at_mut((k + 1) * n);
                apply(&done[k * n..], &mut rest[..n]);
            }
            // Modified Gram–Schmidt against v_0 … v_k: each subtraction fused with the
            // next projection (or, after the last, the norm).
            let (done, rest) = self.basis.split_at_mut((k + 1) * n);
            let w = &mut rest[..n];
            let col = &mut self.hess[k * ld..(k + 1) * ld];
            let (w_norm2, mut hjk) = K::dot2(w, &done[..n]);
            let w_norm = w_norm2.sqrt();
            for j in 0..=k {
                col[j] = hjk;
                let next = (j < k).then(|| &done[(j + 1) * n..(j + 2) * n]);
                hjk = K::axpy_dot(w, col[j], &done[j * n..(j + 1) * n], next);
            }
            let h_next = hjk.sqrt();
            col[k + 1] = h_next;
            // Previous rotations on the new column, then a new one to zero h_{k+1,k}.
            for j in 0..k {
                let (c, s) = (self.cs[j], self.sn[j]);
                let (a, b) = (col[j], col[j + 1]);
                col[j] = c * a + s * b;
                col[j + 1] = -s * a + c * b;
            }
            let (c, s) = givens(col[k], col[k + 1]);
            self.cs[k] = c;
            self.sn[k] = s;
            col[k] = c * col[k] + s * col[k + 1];
            col[k + 1] = 0.0;
            self.g[k + 1] = -s * self.g[k];
            self.g[k] *= c;
            m = k + 1;
            report.residual = self.g[k + 1].abs();
            // Breakdown: A v_k lies (to working precision) in the Krylov space, so the
            // solution is in it too; or the operator gave non-finite values.
            if h_next <= BREAKDOWN * w_norm || !h_next.is_finite() || col[k] == 0.0 {
                break;
            }
            // Converged to the tolerance: the next `apply` (one evaluation of F in
            // C/GMRES) would buy accuracy nobody asked for.
            if report.residual <= tolerance {
                break;
            }
            if k + 1 < kmax {
                K::scale(w, 1.0 / h_next);
            }
        }
        report.iterations = m;
        // Back substitution H y = g on the m × m upper triangle.
        for i in (0..m).rev() {
            let mut s = self.g[i];
            for j in i + 1..m {
                s -= self.hess[j * ld + i] * self.y[j];
            }
            let d = self.hess[i * ld + i];
            self.y[i] = if d != 0.0 { s / d } else { 0.0 };
        }
        K::add_combination(&mut x[..n], &self.basis[..m * n], &self.y[..m]);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_system(n: usize, seed: u64) -> (DMatrix<f64>, DVector<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Diagonally dominant but non-symmetric: well conditioned.
        let a = DMatrix::from_fn(n, n, |i, j| {
            rng.random_range(-1.0..1.0) + if i == j { 3.0 * n as f64 / 4.0 } else { 0.0 }
        });
        let b = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
        (a, b)
    }

    /// `A x = b` from the initial guess in `x` by [`Gmres::solve_from_residual`] with
    /// `r₀ = b − A x` (one more `apply`).
    fn solve(
        g: &mut Gmres,
        kmax: usize,
        mut apply: impl FnMut(&[f64], &mut [f64]),
        b: &[f64],
        x: &mut [f64],
    ) -> GmresReport {
        let mut r0 = vec![0.0; x.len()];
        apply(x, &mut r0);
        for (r, bi) in r0.iter_mut().zip(b) {
            *r = bi - *r;
        }
        g.solve_from_residual(kmax, 0.0, apply, &r0, x)
    }

    /// The operator `v ↦ A v` of a dense `A`, as `Gmres::solve_from_residual` takes it.
    fn matvec(a: &DMatrix<f64>) -> impl Fn(&[f64], &mut [f64]) + '_ {
        move |v, out| {
            let av = a * DVector::from_column_slice(v);
            out.copy_from_slice(av.as_slice());
        }
    }

    /// Full GMRES (`kmax = n`) in the arithmetic `K` against an LU solve, on sizes
    /// with every remainder of the fused passes' quadruples.
    #[inline(always)]
    fn check_full_gmres<K: Kernels>() {
        for n in [24, 25, 26, 27, 40] {
            let (a, b) = random_system(n, 7 + n as u64);
            let exact = a.clone().lu().solve(&b).unwrap();
            let mut g = Gmres::new(n, n);
            let mut x = vec![0.3; n];
            let mut r0 = vec![0.0; n];
            matvec(&a)(&x, &mut r0);
            for (r, bi) in r0.iter_mut().zip(b.iter()) {
                *r = bi - *r;
            }
            let rep = g.solve_with::<K, _>(n, 0.0, matvec(&a), &r0, &mut x);
            let err = (DVector::from_column_slice(&x) - &exact).norm() / exact.norm();
            assert!(err < 1e-12, "n = {n}: relative error {err:e}");
            assert!(rep.residual < 1e-10 * rep.initial_residual, "n = {n}");
        }
    }

    #[test]
    fn full_gmres_matches_a_direct_solve() {
        check_full_gmres::<Portable>();
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn check_full_gmres_fused() {
        check_full_gmres::<crate::solver::kernels::Fused>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn full_gmres_with_fused_passes_matches_a_direct_solve() {
        crate::simd::run_where_fma(check_full_gmres_fused);
    }

    #[test]
    fn reported_residual_is_the_true_residual_and_never_grows() {
        let n = 30;
        let (a, b) = random_system(n, 11);
        let mut g = Gmres::new(n, 10);
        let mut last = f64::INFINITY;
        for k in 1..=10 {
            let mut x = vec![0.0; n];
            let rep = solve(&mut g, k, matvec(&a), b.as_slice(), &mut x);
            assert_eq!(rep.iterations, k);
            let true_res = (&b - &a * DVector::from_column_slice(&x)).norm();
            assert!((rep.residual - true_res).abs() < 1e-10 * b.norm(), "k={k}");
            assert!(rep.residual <= last * (1.0 + 1e-12));
            last = rep.residual;
        }
    }

    /// With a tolerance, GMRES stops at the first `k` whose residual is within
    /// `rtol ‖r₀‖`: the same answer, to the bit, as `kmax = k` without one, and never
    /// an `apply` more than that.
    #[test]
    fn a_tolerance_stops_at_the_first_iterate_within_it() {
        let n = 30;
        let (a, b) = random_system(n, 13);
        let mut g = Gmres::new(n, 20);
        let mut fixed = Vec::new();
        for k in 1..=20 {
            let mut x = vec![0.0; n];
            let rep = solve(&mut g, k, matvec(&a), b.as_slice(), &mut x);
            fixed.push((rep, x));
        }
        let beta = b.norm();
        for rtol in [1e-1, 1e-3, 1e-6, 1e-9, 1e-12] {
            let first = fixed
                .iter()
                .position(|(rep, _)| rep.residual <= rtol * beta)
                .expect("20 iterations reach 1e-12 on this well-conditioned system");
            let mut x = vec![0.0; n];
            let mut applies = 0;
            let rep = g.solve_from_residual(
                20,
                rtol,
                |v, out| {
                    applies += 1;
                    matvec(&a)(v, out)
                },
                b.as_slice(),
                &mut x,
            );
            assert_eq!(rep.iterations, first + 1, "rtol {rtol:e}");
            assert_eq!(applies, first + 1, "rtol {rtol:e}");
            assert_eq!(rep, fixed[first].0, "rtol {rtol:e}");
            assert_eq!(x, fixed[first].1, "rtol {rtol:e}");
            assert!(first == 0 || fixed[first - 1].0.residual > rtol * beta);
        }
    }

    #[test]
    fn lucky_breakdown_stops_early_with_the_exact_answer() {
        // A = diag(2, 2, 5, 5): the Krylov space of b = (1,1,1,1) has dimension 2.
        let d = [2.0, 2.0, 5.0, 5.0];
        let b = [1.0; 4];
        let mut g = Gmres::new(4, 4);
        let mut x = [0.0; 4];
        let rep = solve(
            &mut g,
            4,
            |v, out| {
                for i in 0..4 {
                    out[i] = d[i] * v[i];
                }
            },
            &b,
            &mut x,
        );
        assert_eq!(rep.iterations, 2);
        for i in 0..4 {
            assert!((x[i] - 1.0 / d[i]).abs() < 1e-14);
        }
    }

    #[test]
    fn non_finite_operator_does_not_panic() {
        let mut g = Gmres::new(3, 3);
        let mut x = [0.0; 3];
        let rep = solve(
            &mut g,
            3,
            |_, out| out.fill(f64::NAN),
            &[1.0, 2.0, 3.0],
            &mut x,
        );
        assert!(!rep.residual.is_finite() || rep.iterations <= 3);
        let rep = g.solve_from_residual(
            3,
            0.0,
            |v, out| out.copy_from_slice(v),
            &[f64::NAN; 3],
            &mut x,
        );
        assert_eq!(rep.iterations, 0);
        assert!(rep.residual.is_nan());
    }
}
