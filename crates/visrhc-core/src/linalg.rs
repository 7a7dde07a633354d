//! Small dense linear algebra the blocks share: the rank-safe pseudo-inverse of the
//! 6×6 normal equations `J_Lᵀ J_L` (eqs. 6 and 34 apply `J_L†`) and the rotation check
//! of user-given matrices.

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector6};

/// Relative eigenvalue threshold of the rank-safe pseudo-inverse.
const PINV_RCOND: f64 = 1e-12;

/// `A⁺ b` for a symmetric positive semi-definite 6×6 `A`.
///
/// Well-conditioned `A` (every pivot of its `L D Lᵀ` factorization above `1e-12` of the
/// largest diagonal entry: the squares of Cholesky's pivots) is solved by that
/// factorization, a few hundred flops; otherwise the eigen-decomposition drops the
/// directions below that threshold, giving the minimum-norm answer.
pub fn pinv_sym6_apply(a: &Matrix6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    if !(all_finite(a.as_slice()) && all_finite(b.as_slice())) {
        return Vector6::zeros();
    }
    let max_diag = (0..6).fold(0.0_f64, |m, i| m.max(a[(i, i)]));
    if max_diag <= 0.0 {
        return Vector6::zeros();
    }
    if let Some(f) = ldlt6(a) {
        if f.min_pivot() > max_diag * PINV_RCOND {
            return Vector6::from(ldlt6_solve(&f, (*b).into()));
        }
    }
    pinv_sym6_eigen(a, b)
}

/// Whether every entry of `v` is finite: the per-step finiteness test of the loop's
/// vectors and matrices (pass `.as_slice()`). It tests them all, without stopping at the
/// first that is not, so that the test runs on vector registers: nalgebra's
/// short-circuiting `iter().all(..)` over a `Matrix6` took more instructions than the
/// solve it guards.
#[inline]
pub(crate) fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// `A = L D Lᵀ` of a symmetric 6×6 `A`: `L` unit lower triangular, `D` diagonal.
struct Ldlt6 {
    /// `L` below its diagonal, column-major (`l[column][row]`, rows below `column`; the
    /// rest is `A`'s or `D`'s).
    l: [[f64; 6]; 6],
    /// `D` and `1 / D`.
    d: [f64; 6],
    inv_d: [f64; 6],
}

impl Ldlt6 {
    /// The smallest entry of `D`.
    fn min_pivot(&self) -> f64 {
        self.d.iter().fold(f64::INFINITY, |m, &v| m.min(v))
    }
}

/// The `L D Lᵀ` factors of a symmetric 6×6 `A`, from its lower triangle, or None when a
/// pivot is zero, negative or not a number. Cholesky's factor is `L √D`, but without a
/// square root on the chain from one column to the next, and the solve multiplies by
/// `1/D` where Cholesky's divides by its pivots twice over: the observer (eq. 6) and
/// the planner (eq. 34) each solve one system a step, and the Cholesky solves, bound by
/// that chain, took 17 % of a passivity run's time.
// Indices, not iterators: column `j` is updated from column `k` of the same array.
#[allow(clippy::needless_range_loop)]
fn ldlt6(a: &Matrix6<f64>) -> Option<Ldlt6> {
    // Column-major (`l[column][row]`): each column's update runs over contiguous rows.
    let mut l = a.data.0;
    let mut d = [0.0; 6];
    let mut inv_d = [0.0; 6];
    for j in 0..6 {
        // Column j of A less Σ_k (L_jk D_k) L_·k over the earlier columns k; its entry j
        // is the pivot D_j.
        for k in 0..j {
            let w = l[k][j] * d[k];
            for i in j..6 {
                l[j][i] -= l[k][i] * w;
            }
        }
        let pivot = l[j][j];
        if !(pivot > 0.0) {
            return None;
        }
        let inv = 1.0 / pivot;
        d[j] = pivot;
        inv_d[j] = inv;
        for i in j + 1..6 {
            l[j][i] *= inv;
        }
    }
    Some(Ldlt6 { l, d, inv_d })
}

/// `x = (L D Lᵀ)⁻¹ b`: forward by columns, `D⁻¹`, back by rows.
#[allow(clippy::needless_range_loop)]
fn ldlt6_solve(f: &Ldlt6, b: [f64; 6]) -> [f64; 6] {
    let mut x = b;
    for i in 0..6 {
        for r in i + 1..6 {
            x[r] -= x[i] * f.l[i][r];
        }
    }
    for i in 0..6 {
        x[i] *= f.inv_d[i];
    }
    for i in (0..6).rev() {
        for r in i + 1..6 {
            x[i] -= f.l[i][r] * x[r];
        }
    }
    x
}

/// `A⁺ b` by eigen-decomposition, dropping eigenvalues below `1e-12` of the largest.
fn pinv_sym6_eigen(a: &Matrix6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    let eig = SymmetricEigen::new(*a);
    let max = eig.eigenvalues.iter().fold(0.0_f64, |m, &v| m.max(v.abs()));
    let tol = max * PINV_RCOND;
    let mut out = Vector6::zeros();
    if max == 0.0 {
        return out;
    }
    for k in 0..6 {
        let lam = eig.eigenvalues[k];
        if lam > tol {
            let v = eig.eigenvectors.column(k);
            out += v * (v.dot(b) / lam);
        }
    }
    out
}

/// Is `r` a rotation (`RᵀR = I`, `det R = 1`, each to `tol`)? For matrices read from the user.
pub fn is_rotation(r: &Matrix3<f64>, tol: f64) -> bool {
    (r.transpose() * r - Matrix3::identity()).norm() < tol && (r.determinant() - 1.0).abs() < tol
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lie::Pose;
    use crate::test_fixtures::{seed_camera, seed_points};
    use nalgebra::{Vector2, Vector3};
    use rand::{Rng, SeedableRng};

    /// The seed camera's normal equations at a pose off the goal.
    fn seed_system() -> (Matrix6<f64>, Vector6<f64>) {
        let g = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::new(0.1, 0.2, -0.3));
        let r: Vec<Vector2<f64>> = (0..4)
            .map(|i| Vector2::new(1e-4 * i as f64, -2e-4))
            .collect();
        seed_camera().normal_equations(&g, &seed_points(), &r)
    }

    #[test]
    fn factored_and_eigen_routes_agree_on_well_conditioned_systems() {
        let (jtj, jtr) = seed_system();
        let a = pinv_sym6_apply(&jtj, &jtr);
        let b = pinv_sym6_eigen(&jtj, &jtr);
        assert!((a - b).norm() < 1e-9 * b.norm(), "{a} vs {b}");
    }

    /// The `L D Lᵀ` factors rebuild `A`, their pivots are the squares of nalgebra's
    /// Cholesky pivots, and the solve agrees with nalgebra's Cholesky solve to the
    /// rounding a condition number allows, on the seed's normal equations along a path
    /// of poses and on random SPD matrices; both refuse the same indefinite and singular
    /// ones.
    #[test]
    fn ldlt6_agrees_with_nalgebras_cholesky() {
        let cam = seed_camera();
        let pts = seed_points();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut cases = Vec::new();
        for k in 0..50 {
            let s = k as f64 / 50.0;
            let g = Pose::from_parts(
                Vector3::new(0.2 * s, 0.3 - 0.4 * s, -1.35 + 0.5 * s),
                Vector3::new(0.1, 0.2 * s, -0.3 + s),
            );
            let r: Vec<Vector2<f64>> = (0..4)
                .map(|i| Vector2::new(1e-3 * (i as f64 - s), -2e-4 * s))
                .collect();
            cases.push(cam.normal_equations(&g, &pts, &r));
            let m = Matrix6::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let v = Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0));
            cases.push((m * m.transpose() + Matrix6::identity() * 1e-3 * s, v));
        }
        for (a, b) in &cases {
            let f = ldlt6(a).unwrap();
            let chol = a.cholesky().unwrap();
            let lc = chol.l();
            let mut l = Matrix6::identity();
            for j in 0..6 {
                for i in j + 1..6 {
                    l[(i, j)] = f.l[j][i];
                }
                let pivot = lc[(j, j)] * lc[(j, j)];
                assert!(
                    (f.d[j] - pivot).abs() <= 1e-12 * pivot,
                    "{} vs {pivot}",
                    f.d[j]
                );
                assert_eq!(f.inv_d[j], 1.0 / f.d[j]);
            }
            let rebuilt = l * Matrix6::from_diagonal(&Vector6::from(f.d)) * l.transpose();
            assert!((rebuilt - a).norm() <= 1e-14 * a.norm());
            let x = Vector6::from(ldlt6_solve(&f, (*b).into()));
            let y = chol.solve(b);
            let eig = a.symmetric_eigenvalues();
            let cond = eig.max() / eig.min();
            assert!(
                (x - y).norm() <= 1e-15 * cond * y.norm(),
                "cond {cond:.1e}: {x} vs {y}"
            );
        }
        let mut indefinite = Matrix6::identity();
        indefinite[(3, 3)] = -1.0;
        let mut singular = Matrix6::identity();
        singular[(5, 5)] = 0.0;
        let mut nan = Matrix6::identity();
        nan[(2, 2)] = f64::NAN;
        for a in [indefinite, singular, nan] {
            assert!(ldlt6(&a).is_none() && a.cholesky().is_none());
        }
    }

    /// A NaN or an infinity in any entry of `A` or `b` gives the zero step, as the
    /// observer (eq. 6) and the planner (eq. 34) expect; `all_finite` says what
    /// `iter().all(is_finite)` says, whatever the length.
    #[test]
    fn a_non_finite_entry_anywhere_gives_the_zero_step() {
        let (jtj, jtr) = seed_system();
        assert_ne!(pinv_sym6_apply(&jtj, &jtr), Vector6::zeros());
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            // Entries 0..36 of A (column-major), then 36..42 of b.
            for k in 0..42 {
                let (mut a, mut b) = (jtj, jtr);
                if k < 36 {
                    a[k] = bad;
                } else {
                    b[k - 36] = bad;
                }
                let x = pinv_sym6_apply(&a, &b);
                assert_eq!(x, Vector6::zeros(), "entry {k} = {bad}");
            }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pool = [
            0.0,
            -1.5,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
        ];
        for n in 0..40 {
            let v: Vec<f64> = (0..n)
                .map(|_| {
                    let kinds = if rng.random_bool(0.9) { 4 } else { 6 };
                    pool[rng.random_range(0..kinds)]
                })
                .collect();
            assert_eq!(all_finite(&v), v.iter().all(|x| x.is_finite()), "{v:?}");
        }
    }

    #[test]
    fn rotations_are_told_from_other_matrices() {
        let r = *Pose::exp(&Vector6::new(0.0, 0.0, 0.0, 0.3, -0.2, 1.1)).rotation();
        assert!(is_rotation(&r, 1e-9));
        assert!(!is_rotation(&(r * 1.01), 1e-6));
        let mut mirror = Matrix3::identity();
        mirror[(2, 2)] = -1.0;
        assert!(!is_rotation(&mirror, 1e-6));
    }
}
