use super::*;
use nalgebra::{SMatrix, SVector};

type M3 = SMatrix<f64, 3, 3>;
type M32 = SMatrix<f64, 3, 2>;
type M2 = SMatrix<f64, 2, 2>;

/// `ẋ = A x + B u`, `l = ½xᵀQx + ½uᵀRu`, `φ_T = ½xᵀSx`.
struct Lq {
    a: M3,
    b: M32,
    q: M3,
    r: M2,
    s: M3,
}

fn lq() -> Lq {
    Lq {
        a: M3::new(0.0, 1.0, 0.0, -1.0, -0.3, 0.5, 0.2, 0.0, -0.4),
        b: M32::new(0.0, 0.0, 1.0, 0.0, 0.3, 1.0),
        q: M3::from_diagonal(&SVector::<f64, 3>::new(2.0, 1.0, 0.5)),
        r: M2::new(0.5, 0.1, 0.1, 1.5),
        s: M3::from_diagonal(&SVector::<f64, 3>::new(3.0, 2.0, 1.0)),
    }
}

impl OcpProblem<3, 2> for Lq {
    fn state_eq(
        &self,
        _t: f64,
        x: &SVector<f64, 3>,
        u: &SVector<f64, 2>,
        out: &mut SVector<f64, 3>,
        _cache: &mut StageCache,
    ) {
        *out = self.a * x + self.b * u;
    }
    fn terminal_grad(&self, _t: f64, x: &SVector<f64, 3>, out: &mut SVector<f64, 3>) {
        *out = self.s * x;
    }
    fn hx_hu(&self, s: &Stage<3, 2>, hx: &mut SVector<f64, 3>, hu: &mut SVector<f64, 2>) {
        *hx = self.q * s.x + self.a.transpose() * s.lambda;
        *hu = self.r * s.u + self.b.transpose() * s.lambda;
    }
}

/// The optimum of the Euler-discretized LQ problem by the Riccati recursion
/// (independent of the solver): `u_i = −K_i x_i`.
fn riccati(p: &Lq, x0: &SVector<f64, 3>, horizon: f64, n: usize) -> Vec<f64> {
    let dt = horizon / n as f64;
    let ad = M3::identity() + p.a * dt;
    let bd = p.b * dt;
    let mut pm = p.s;
    let mut gains = vec![SMatrix::<f64, 2, 3>::zeros(); n];
    for i in (0..n).rev() {
        let k =
            (p.r * dt + bd.transpose() * pm * bd).try_inverse().unwrap() * bd.transpose() * pm * ad;
        pm = p.q * dt + ad.transpose() * pm * (ad - bd * k);
        gains[i] = k;
    }
    let mut x = *x0;
    let mut u = Vec::new();
    for k in &gains {
        let ui = -(k * x);
        u.extend_from_slice(ui.as_slice());
        x = ad * x + bd * ui;
    }
    u
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn fixed(n: usize, kmax: usize) -> CgmresSettings {
    CgmresSettings {
        horizon: Horizon {
            t_f: 1.0,
            alpha: 0.0,
        },
        steps: n,
        zeta: 100.0,
        fd_step: 1e-6,
        kmax,
        gmres_rtol: 0.0,
        sampling_period: 0.01,
    }
}

#[test]
fn zero_horizon_init_solves_h_u_with_the_terminal_costate() {
    let p = lq();
    let x0 = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    // u = −R⁻¹ Bᵀ S x₀.
    let expect = -(p.r.try_inverse().unwrap() * p.b.transpose() * p.s * x0);
    let s = CgmresSettings {
        kmax: 4,
        ..Default::default()
    };
    let mut c = Cgmres::new(lq(), s).unwrap();
    let rep = c.init(0.0, &x0);
    for ui in c.inputs().chunks_exact(2) {
        assert!(dist(ui, expect.as_slice()) < 1e-12 * expect.norm());
    }
    // α > 0: T(t₀) = 0, so the zero-horizon solution is exact on the horizon.
    assert!(rep.residual < 1e-12, "{rep:?}");
}

#[test]
fn newton_init_matches_the_riccati_optimum() {
    let x0 = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    let n = 8;
    let mut c = Cgmres::new(lq(), fixed(n, 4)).unwrap();
    let rep = c.init_newton(0.0, &x0, 1e-12, 10);
    let exact = riccati(&lq(), &x0, 1.0, n);
    let err = dist(c.inputs(), &exact);
    assert!(err < 1e-8, "‖U − U*‖ = {err:e}, {rep:?}");
    assert!(
        rep.newton_iterations >= 1 && rep.residual < 1e-10,
        "{rep:?}"
    );
}

/// With the plant integrated by the same Euler step the solver predicts with and
/// the full Krylov space, the continuation is exact for an LQ problem: each update
/// lands on the Riccati optimum of the next state.
#[test]
fn continuation_tracks_the_riccati_optimum_exactly() {
    let p = lq();
    let n = 8;
    let mut c = Cgmres::new(lq(), fixed(n, 2 * n)).unwrap();
    let mut x = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    c.init_newton(0.0, &x, 1e-12, 10);
    let mut worst: f64 = 0.0;
    for k in 0..100 {
        let t = k as f64 * 0.01;
        let u0 = c.first_input();
        let rep = c.update(t, &x);
        assert_eq!(rep.gmres_iterations, 2 * n);
        x += (p.a * x + p.b * u0) * 0.01;
        let exact = riccati(&p, &x, 1.0, n);
        worst = worst.max(dist(c.inputs(), &exact));
    }
    assert!(worst < 1e-8, "worst ‖U − U*(x)‖ = {worst:e}");
}

/// With few GMRES iterations and a ramped horizon the solution still converges
/// to the optimum once the horizon has settled (`Ḟ = −ζF`).
#[test]
fn ramped_horizon_with_few_iterations_converges_to_the_optimum() {
    let p = lq();
    let n = 8;
    let mut s = fixed(n, 4);
    s.horizon.alpha = 10.0;
    let mut c = Cgmres::new(lq(), s).unwrap();
    let mut x = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    c.init(0.0, &x);
    let mut last = CgmresReport::default();
    for k in 0..300 {
        let rep = c.update(k as f64 * 0.01, &x);
        x += (p.a * x + p.b * c.first_input()) * 0.01;
        last = rep;
    }
    let exact = riccati(&p, &x, c.horizon_at(3.0), n);
    let err = dist(c.inputs(), &exact) / (exact.iter().map(|v| v * v).sum::<f64>().sqrt());
    assert!(err < 1e-3, "relative error {err:e}, {last:?}");
}

#[test]
fn settings_validation_names_the_field() {
    let ok = CgmresSettings::default();
    assert!(ok.validate(12).is_ok());
    let field = |f: fn(&mut CgmresSettings)| {
        let mut s = ok;
        f(&mut s);
        s.validate(12).unwrap_err().path
    };
    assert_eq!(field(|s| s.steps = 0), "steps");
    assert_eq!(field(|s| s.kmax = 0), "kmax");
    assert_eq!(field(|s| s.kmax = 121), "kmax");
    assert_eq!(field(|s| s.zeta = 0.0), "zeta");
    assert_eq!(field(|s| s.fd_step = -1e-6), "fd_step");
    assert_eq!(field(|s| s.horizon.t_f = 0.0), "horizon");
    assert_eq!(field(|s| s.sampling_period = 0.0), "sampling_period");
    assert_eq!(field(|s| s.horizon.alpha = f64::NAN), "alpha");
    assert_eq!(field(|s| s.horizon.t_f = f64::INFINITY), "horizon");
    assert_eq!(field(|s| s.gmres_rtol = -1e-9), "gmres_rtol");
    assert_eq!(field(|s| s.gmres_rtol = 1.0), "gmres_rtol");
    assert_eq!(field(|s| s.gmres_rtol = f64::NAN), "gmres_rtol");
    assert!(CgmresSettings {
        gmres_rtol: 0.0,
        ..ok
    }
    .validate(12)
    .is_ok());
    let mut s = ok;
    s.kmax = 0;
    assert_eq!(
        s.validate(12).unwrap_err().to_string(),
        "kmax: must be between 1 and 120 (the number of unknowns), got 0"
    );
    s.kmax = 5;
    s.horizon.alpha = -1.0; // fixed horizon: fine
    assert!(s.validate(12).is_ok());
    assert!(Cgmres::new(lq(), CgmresSettings { kmax: 21, ..ok }).is_err()); // 10·2 unknowns
}

#[test]
fn non_finite_state_gives_non_finite_residual_without_panic() {
    let mut c = Cgmres::new(
        lq(),
        CgmresSettings {
            kmax: 4,
            ..Default::default()
        },
    )
    .unwrap();
    c.init(0.0, &SVector::<f64, 3>::new(1.0, 0.0, 0.0));
    let rep = c.update(0.0, &SVector::<f64, 3>::new(f64::NAN, 0.0, 0.0));
    assert!(!rep.residual.is_finite());
}

/// `kmax + 3` evaluations of `F` per update with Ohtsuka's third base point, `kmax + 2`
/// when the products share the right-hand side's ([`OcpProblem::shared_base_point`]).
#[test]
fn an_update_evaluates_f_kmax_plus_three_or_kmax_plus_two_times() {
    use crate::test_fixtures::BasePoint;
    let x = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    for (shared, per_update) in [(false, 4 + 3), (true, 4 + 2)] {
        let mut c = Cgmres::new(BasePoint::new(lq(), shared), fixed(8, 4)).unwrap();
        c.init(0.0, &x);
        let before = c.problem().evaluations.get();
        let rep = c.update(0.0, &x);
        assert_eq!(rep.gmres_iterations, 4);
        assert_eq!(c.problem().evaluations.get() - before, per_update);
    }
}

/// `F_U` of an LQ problem is one matrix, so from the shared base point the continuation
/// is still exact: each update lands on the Riccati optimum of the next state.
#[test]
fn continuation_from_the_shared_base_point_tracks_the_riccati_optimum_exactly() {
    use crate::test_fixtures::BasePoint;
    let p = lq();
    let n = 8;
    let mut c = Cgmres::new(BasePoint::new(lq(), true), fixed(n, 2 * n)).unwrap();
    let mut x = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    c.init_newton(0.0, &x, 1e-12, 10);
    let mut worst: f64 = 0.0;
    for k in 0..100 {
        let u0 = c.first_input();
        c.update(k as f64 * 0.01, &x);
        x += (p.a * x + p.b * u0) * 0.01;
        worst = worst.max(dist(c.inputs(), &riccati(&p, &x, 1.0, n)));
    }
    assert!(worst < 1e-8, "worst ‖U − U*(x)‖ = {worst:e}");
}

/// With `gmres_rtol`, an update stops GMRES at the first iterate within the tolerance of
/// the warm start's residual and spends one evaluation of `F` per iteration it takes
/// (`iterations + 2`), and the LQ continuation still lands on the Riccati optimum.
#[test]
fn a_relative_tolerance_stops_gmres_early_and_stays_on_the_optimum() {
    use crate::test_fixtures::BasePoint;
    let p = lq();
    let n = 8;
    let rtol = 1e-8;
    let settings = CgmresSettings {
        gmres_rtol: rtol,
        ..fixed(n, 2 * n)
    };
    let mut c = Cgmres::new(BasePoint::new(lq(), true), settings).unwrap();
    let mut x = SVector::<f64, 3>::new(1.0, -0.5, 0.8);
    c.init_newton(0.0, &x, 1e-12, 10);
    let (mut worst, mut early, mut iterations) = (0.0_f64, 0, 0);
    for k in 0..100 {
        let u0 = c.first_input();
        let before = c.problem().evaluations.get();
        let rep = c.update(k as f64 * 0.01, &x);
        assert_eq!(
            c.problem().evaluations.get() - before,
            rep.gmres_iterations + 2
        );
        if rep.gmres_iterations < 2 * n {
            early += 1;
            assert!(
                rep.gmres_residual <= rtol * rep.gmres_initial_residual,
                "k = {k}: {rep:?}"
            );
        }
        iterations += rep.gmres_iterations;
        x += (p.a * x + p.b * u0) * 0.01;
        worst = worst.max(dist(c.inputs(), &riccati(&p, &x, 1.0, n)));
    }
    assert!(early > 90, "{early} of 100 updates stopped early");
    assert!(iterations < 100 * 2 * n, "{iterations} iterations");
    assert!(worst < 1e-8, "worst ‖U − U*(x)‖ = {worst:e}");
}
