//! Small dense linear algebra the blocks share: the rank-safe pseudo-inverse of the
//! 6×6 normal equations `J_Lᵀ J_L` (eqs. 6 and 34 apply `J_L†`) and the rotation check
//! of user-given matrices.

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector6};

/// Relative eigenvalue threshold of the rank-safe pseudo-inverse.
const PINV_RCOND: f64 = 1e-12;

/// `A⁺ b` for a symmetric positive semi-definite 6×6 `A`.
///
/// Well-conditioned `A` (every Cholesky pivot above `1e-12` of the largest diagonal
/// entry) is solved by Cholesky, a few hundred flops; otherwise the eigen-decomposition
/// drops the directions below that threshold, giving the minimum-norm answer.
pub fn pinv_sym6_apply(a: &Matrix6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    if !a.iter().all(|v| v.is_finite()) || !b.iter().all(|v| v.is_finite()) {
        return Vector6::zeros();
    }
    let max_diag = (0..6).fold(0.0_f64, |m, i| m.max(a[(i, i)]));
    if max_diag <= 0.0 {
        return Vector6::zeros();
    }
    if let Some(l) = cholesky6(a) {
        let min_pivot = (0..6).fold(f64::INFINITY, |m, i| m.min(l[i][i] * l[i][i]));
        if min_pivot > max_diag * PINV_RCOND {
            return Vector6::from(cholesky6_solve(&l, (*b).into()));
        }
    }
    pinv_sym6_eigen(a, b)
}

/// The Cholesky factor `L` (`A = L Lᵀ`) of a symmetric 6×6 `A`, column-major
/// (`l[column][row]`, the lower triangle; the rest is `A`'s), or None when a pivot is
/// zero, negative or not a number. The same operations in the same order as
/// `nalgebra::Cholesky::new` (column `j` updated by each earlier column, then its
/// square root and divisions), so the same bits, without its generic views and copies:
/// the observer (eq. 6) and the planner (eq. 34) each solve one system a step.
// Indices, not iterators: column `j` is updated from column `k` of the same array.
#[allow(clippy::needless_range_loop)]
fn cholesky6(a: &Matrix6<f64>) -> Option<[[f64; 6]; 6]> {
    let mut l = a.data.0;
    for j in 0..6 {
        for k in 0..j {
            let factor = -l[k][j];
            for i in j..6 {
                l[j][i] += factor * l[k][i];
            }
        }
        let d = l[j][j];
        // nalgebra's `try_sqrt`: None below zero and for NaN, and a zero pivot refused.
        if d == 0.0 || !(d >= 0.0) {
            return None;
        }
        let d = d.sqrt();
        l[j][j] = d;
        for i in j + 1..6 {
            l[j][i] /= d;
        }
    }
    Some(l)
}

/// `x = (L Lᵀ)⁻¹ b` by the two triangular solves, in `nalgebra::Cholesky::solve`'s
/// order (forward by columns, back by sequential dot products).
#[allow(clippy::needless_range_loop)]
fn cholesky6_solve(l: &[[f64; 6]; 6], b: [f64; 6]) -> [f64; 6] {
    let mut x = b;
    for i in 0..6 {
        let c = x[i] / l[i][i];
        x[i] = c;
        for r in i + 1..6 {
            x[r] += -c * l[i][r];
        }
    }
    for i in (0..6).rev() {
        let mut dot = 0.0;
        for r in i + 1..6 {
            dot += l[i][r] * x[r];
        }
        x[i] = (x[i] - dot) / l[i][i];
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

    #[test]
    fn cholesky_and_eigen_routes_agree_on_well_conditioned_systems() {
        let cam = seed_camera();
        let g = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::new(0.1, 0.2, -0.3));
        let pts = seed_points();
        let r: Vec<Vector2<f64>> = (0..4)
            .map(|i| Vector2::new(1e-4 * i as f64, -2e-4))
            .collect();
        let (jtj, jtr) = cam.normal_equations(&g, &pts, &r);
        let a = pinv_sym6_apply(&jtj, &jtr);
        let b = pinv_sym6_eigen(&jtj, &jtr);
        assert!((a - b).norm() < 1e-9 * b.norm(), "{a} vs {b}");
    }

    /// The fixed-size factor and solve give nalgebra's bits, on the seed's normal
    /// equations along a path of poses and on random SPD matrices; both refuse the same
    /// indefinite and singular ones.
    #[test]
    fn cholesky6_is_nalgebras_cholesky_to_the_bit() {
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
            let ours = cholesky6(a).unwrap();
            let theirs = a.cholesky().unwrap();
            let l = theirs.l_dirty();
            for j in 0..6 {
                for i in j..6 {
                    assert_eq!(ours[j][i].to_bits(), l[(i, j)].to_bits());
                }
            }
            let x = cholesky6_solve(&ours, (*b).into());
            let y = theirs.solve(b);
            assert!(x
                .iter()
                .zip(y.iter())
                .all(|(p, q)| p.to_bits() == q.to_bits()));
        }
        let mut indefinite = Matrix6::identity();
        indefinite[(3, 3)] = -1.0;
        let mut singular = Matrix6::identity();
        singular[(5, 5)] = 0.0;
        let mut nan = Matrix6::identity();
        nan[(2, 2)] = f64::NAN;
        for a in [indefinite, singular, nan] {
            assert!(cholesky6(&a).is_none() && a.cholesky().is_none());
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
