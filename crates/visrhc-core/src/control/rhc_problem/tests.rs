use super::reference::{angle_terms, put3, sub_f, subsystems, target_terms};
use super::*;
use crate::lie::{so3_exp, Pose, Twist};
use crate::solver::cgmres::{Cgmres, CgmresSettings};
use crate::test_fixtures::uneven_weights as weights;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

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

/// The two-lane angle terms of the hot path (Estrin's scheme, [`lanes::angle_terms`])
/// against the same 40-digit values, in either lane, on every series bracket.
#[test]
fn two_lane_angle_terms_match_high_precision_values() {
    use super::lanes::{angle_terms, L2, V3};
    let small = [0.01, 0.2, 0.45];
    for (th, b, g) in REFERENCE.into_iter().chain(small.map(|th| {
        let (b, g) = beta_gamma(th * th);
        (th, b, g)
    })) {
        // θ along a different axis in each lane; the other lane's angle picks the
        // bracket too (both lanes use the larger one's).
        for other in [1e-3, th] {
            let r = V3 {
                x: L2::new([th, 0.0]),
                y: L2::new([0.0, other * 0.6]),
                z: L2::new([0.0, other * 0.8]),
            };
            let a = angle_terms(&r);
            let (bb, gg, ss) = (a.b.lanes()[0], a.g.lanes()[0], a.s.lanes()[0]);
            assert!(((bb - b) / b).abs() < 2e-15, "β({th}) = {bb}, want {b}");
            assert!(((gg - g) / g).abs() < 3e-15, "γ({th}) = {gg}, want {g}");
            assert!((ss - th.sin() / th).abs() < 2e-16, "sinc({th}) = {ss}");
        }
    }
}

/// The model `ż = f(z, u)` against the exact flow of eq. 13 read back through `so3_log`
/// (central differences of step 1e-5): `g ← exp(−(u + a)^ dt) g exp(b^ dt)` with the
/// held target's feed-forward `a` and twist `b` (left and right factors commute), or
/// `g ← exp(−u^ dt) g` without a held target.
fn assert_model_matches_the_exact_flow(
    p: &RhcProblem,
    z: &Vector12,
    u: &Vector12,
    (tc, te): (f64, f64),
) {
    let (a, b) = p.target().map_or((Vector12::zeros(), Twist::zeros()), |h| {
        (h.feedforward, h.v_wo)
    });
    let mut f = Vector12::zeros();
    p.state_eq(0.0, z, u, &mut f, &mut StageCache::default());
    let dt = 1e-5;
    for o in [0, 6] {
        let g = Pose::new(so3_exp(&v3(z, o + 3)), v3(z, o));
        let ui = Twist::from_column_slice(&(u + a).as_slice()[o..o + 6]);
        let flow = |s: f64| {
            Pose::exp(&(ui * -s))
                .compose(&g)
                .compose(&Pose::exp(&(b * s)))
        };
        let (ahead, back) = (flow(dt), flow(-dt));
        let dp = (ahead.translation() - back.translation()) / (2.0 * dt);
        let dr = (so3_log(ahead.rotation()) - so3_log(back.rotation())) / (2.0 * dt);
        assert!((dp - v3(&f, o)).norm() < 1e-8, "ṗ at θ = {tc}, {te}");
        assert!(
            (dr - v3(&f, o + 3)).norm() < 1e-7,
            "ṙ at θ = {tc}, {te}: {dr} vs {}",
            v3(&f, o + 3)
        );
    }
}

#[test]
fn model_matches_the_exact_error_flow() {
    let p = RhcProblem::new(weights());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (tc, te) in angles(&mut rng) {
        let (tc, te) = (tc.min(2.6), te.min(2.6));
        let z = state(&mut rng, tc, te);
        let u = vec12(&mut rng, 1.0);
        assert_model_matches_the_exact_flow(&p, &z, &u, (tc, te));
    }
}

/// `H_x`, `H_u` at `(z, u, λ)` against central differences (step 1e-5) of `ham`.
fn assert_central_differences(
    ham: &impl Fn(&Vector12, &Vector12, &Vector12) -> f64,
    (z, u, l): (&Vector12, &Vector12, &Vector12),
    (hx, hu): (&Vector12, &Vector12),
    (tc, te): (f64, f64),
) {
    let e = 1e-5;
    for k in 0..12 {
        let d = Vector12::from_fn(|i, _| if i == k { e } else { 0.0 });
        let fx = (ham(&(z + d), u, l) - ham(&(z - d), u, l)) / (2.0 * e);
        let fu = (ham(z, &(u + d), l) - ham(z, &(u - d), l)) / (2.0 * e);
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

/// `(H_x, H_u)` at `(z, u, λ)` from `hx_hu`, checked bit for bit against `hu` alone and
/// against the cached path (`state_eq` into a cache, then `hx_hu` with the cache), whose
/// `ż` is checked against `state_eq`'s into a cache that held garbage (NaN) before.
fn hx_hu_every_path(
    p: &RhcProblem,
    z: &Vector12,
    u: &Vector12,
    l: &Vector12,
) -> (Vector12, Vector12) {
    let s = Stage::new(0.0, z, u, l);
    let (mut hx, mut hu) = (Vector12::zeros(), Vector12::zeros());
    p.hx_hu(&s, &mut hx, &mut hu);
    let (mut hx2, mut hu2) = (Vector12::zeros(), Vector12::zeros());
    p.hu(&s, &mut hu2);
    assert_eq!(hu, hu2);
    let (mut f, mut f2, mut cache) = (Vector12::zeros(), Vector12::zeros(), [0.0; 16]);
    p.state_eq(0.0, z, u, &mut f, &mut [f64::NAN; 16]);
    p.state_eq(0.0, z, u, &mut f2, &mut cache);
    assert_eq!(f, f2);
    p.hx_hu(&s.with_cache(&cache), &mut hx2, &mut hu2);
    assert_eq!((hx, hu), (hx2, hu2));
    (hx, hu)
}

#[test]
fn hamiltonian_derivatives_match_central_differences() {
    let p = RhcProblem::new(weights());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let ham = |z: &Vector12, u: &Vector12, l: &Vector12| {
        let mut f = Vector12::zeros();
        p.state_eq(0.0, z, u, &mut f, &mut StageCache::default());
        p.stage_cost(z, u) + l.dot(&f)
    };
    for (tc, te) in angles(&mut rng) {
        let z = state(&mut rng, tc, te);
        let u = vec12(&mut rng, 2.0);
        let l = vec12(&mut rng, 5.0);
        let (hx, hu) = hx_hu_every_path(&p, &z, &u, &l);
        assert_central_differences(&ham, (&z, &u, &l), (&hx, &hu), (tc, te));
    }
}

/// Each `(a, b)` within `tol (1 + ‖b‖)` of each other.
fn assert_all_close(pairs: [(Vector12, Vector12); 3], tol: f64, (tc, te): (f64, f64)) {
    for (a, b) in pairs {
        let d = (a - b).norm();
        assert!(d < tol * (1.0 + b.norm()), "θ = ({tc}, {te}): {d:e}");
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
        p.state_eq(0.0, &z, &u, &mut f, &mut StageCache::default());
        p.hx_hu(&Stage::new(0.0, &z, &u, &l), &mut hx, &mut hu);
        let (mut f2, mut hx2, mut hu2) = (Vector12::zeros(), Vector12::zeros(), Vector12::zeros());
        for (sub, o) in subsystems(p.weights()) {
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
        assert_all_close([(f, f2), (hx, hx2), (hu, hu2)], 1e-14, (tc, te));
    }
}

/// The fused sweep of the static target ([`OcpProblem::residual`]) against the
/// generic one over the problem's three functions: the same numbers, bit for bit (the
/// AVX2/FMA build to rounding), on horizons whose rotations cross every series bracket
/// and the closed forms.
#[test]
fn fused_residual_is_the_generic_sweep_bit_for_bit_and_fma_to_rounding() {
    let p = RhcProblem::new(weights());
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut list = angles(&mut rng);
    list.extend([(3.5, 0.1), (0.2, 4.0), (3.1, 3.1), (2.3, 2.4)]);
    for (steps, (tc, te)) in list.into_iter().enumerate().map(|(k, a)| (1 + k % 12, a)) {
        let z = state(&mut rng, tc, te);
        let u: Vec<f64> = (0..steps * 12)
            .map(|_| rng.random_range(-3.0..3.0))
            .collect();
        let dtau = rng.random_range(1e-4..0.05);
        let mut fused = vec![f64::NAN; steps * 12];
        let mut generic = vec![f64::NAN; steps * 12];
        let mut sweep = Sweep::new(steps, RhcProblem::SWEEP_SCRATCH);
        let (k, rho) = (&p.lanes, p.weights.rho);
        lanes::residual::<lanes::Plain>(k, rho, sweep.scratch(), dtau, &z, &u, &mut fused);
        sweep.generic::<RhcProblem, 12>(&p, 0.3, dtau, &z, &u, &mut generic);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&fused),
            bits(&generic),
            "θ = ({tc}, {te}), N = {steps}"
        );
        assert!(fused.iter().all(|x| x.is_finite()));
        // The AVX2/FMA build, where this CPU has one: the same F but for rounding.
        let scale = generic.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let close = |v: &[f64]| {
            v.iter()
                .zip(&generic)
                .all(|(a, b)| (a - b).abs() <= 1e-13 * scale)
        };
        #[cfg(target_arch = "x86_64")]
        if crate::simd::cpu_has_fma() {
            let mut fma = vec![f64::NAN; steps * 12];
            // SAFETY: AVX2 and FMA were just detected.
            unsafe { lanes::residual_fma(k, rho, sweep.scratch(), dtau, &z, &u, &mut fma) };
            assert!(close(&fma), "θ = ({tc}, {te}), N = {steps}");
        }
        // The problem's own `residual`, whichever build it runs: the portable one is the
        // generic sweep to the bit.
        let mut own = vec![f64::NAN; steps * 12];
        p.residual(&mut sweep, 0.3, dtau, &z, &u, &mut own);
        if crate::simd::fused() {
            assert!(close(&own));
        } else {
            assert_eq!(bits(&own), bits(&generic));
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
        p.state_eq(0.0, &z, &u, &mut f, &mut StageCache::default());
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

/// A problem holding a random target twist and feed-forward.
fn moving(rng: &mut ChaCha8Rng) -> RhcProblem {
    let mut p = RhcProblem::new(weights());
    p.set_target(Some(HeldTarget {
        v_wo: Twist::from_fn(|_, _| rng.random_range(-0.5..0.5)),
        feedforward: vec12(rng, 0.5),
    }));
    p
}

#[test]
fn exp_coefficients_match_their_closed_forms() {
    for th in [1e-3, 0.1, 0.3, 0.4999, 0.5001, 1.0, 2.0, 3.0] {
        let (c2, c3) = exp_coefficients(th * th);
        let (w2, w3) = (
            (1.0 - f64::cos(th)) / (th * th),
            (th - th.sin()) / th.powi(3),
        );
        // The closed forms themselves lose ~ε/θ² (c₂) and ~6ε/θ² (c₃) near 0.
        let tol = 1e-15 + 1e-15 / (th * th);
        assert!(
            (c2 - w2).abs() < tol && (c3 - w3).abs() < 8.0 * tol,
            "θ = {th}"
        );
    }
    assert_eq!(exp_coefficients(0.0), (0.5, 1.0 / 6.0));
}

/// Eq. 13 with `V_wo ≠ 0`: the model with a held target against the exact flow
/// `g ← exp(−(u + a)^ dt) g exp(b^ dt)`.
#[test]
fn moving_target_model_matches_the_exact_error_flow() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for (tc, te) in angles(&mut rng) {
        let p = moving(&mut rng);
        assert!(p.target().is_some());
        let (tc, te) = (tc.min(2.6), te.min(2.6));
        let z = state(&mut rng, tc, te);
        let u = vec12(&mut rng, 1.0);
        assert_model_matches_the_exact_flow(&p, &z, &u, (tc, te));
    }
}

/// The exact `H_x`, `H_u` with `V_wo ≠ 0` against central differences of
/// `H = l + λᵀ f`, the two-lane path against the scalar reference, and the cached
/// path against the uncached one.
#[test]
fn moving_target_hamiltonian_derivatives_match_central_differences_and_the_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(37);
    let mut list = angles(&mut rng);
    list.extend([(3.5, 0.1), (0.2, 4.0), (3.1, 3.1), (0.4, 0.6)]);
    for (tc, te) in list {
        let p = moving(&mut rng);
        let held = *p.target().unwrap();
        let ham = |z: &Vector12, u: &Vector12, l: &Vector12| {
            let mut f = Vector12::zeros();
            p.state_eq(0.0, z, u, &mut f, &mut StageCache::default());
            p.stage_cost(z, u) + l.dot(&f)
        };
        let z = state(&mut rng, tc, te);
        let u = vec12(&mut rng, 2.0);
        let l = vec12(&mut rng, 5.0);
        let (hx, hu) = hx_hu_every_path(&p, &z, &u, &l);
        let mut f = Vector12::zeros();
        p.state_eq(0.0, &z, &u, &mut f, &mut StageCache::default());
        if tc.max(te) < 3.0 {
            assert_central_differences(&ham, (&z, &u, &l), (&hx, &hu), (tc, te));
        }
        // The scalar reference: the static formulas with ω + a_ω, plus the target terms.
        let (bv, bw) = (
            held.v_wo.fixed_rows::<3>(0).into_owned(),
            held.v_wo.fixed_rows::<3>(3).into_owned(),
        );
        let ud = u + held.feedforward;
        let (mut fr, mut hxr, mut hur) = (Vector12::zeros(), Vector12::zeros(), Vector12::zeros());
        for (sub, o) in subsystems(p.weights()) {
            let (pp, r) = (v3(&z, o), v3(&z, o + 3));
            let at = angle_terms(&r);
            let (lp, lr) = (v3(&l, o), v3(&l, o + 3));
            let (pd, rd) = sub_f(&pp, &r, &v3(&ud, o), &v3(&ud, o + 3), at[1]);
            let (tp, tr, th) = target_terms(&r, &bv, &bw, &lp, &lr);
            put3(&mut fr, o, &(pd + tp));
            put3(&mut fr, o + 3, &(rd + tr));
            let [hp, hr, _, _] = sub.hx_hu(&pp, &r, &v3(&u, o), &v3(&ud, o + 3), &lp, &lr, at);
            let [_, _, hv, hw] = sub.hx_hu(&pp, &r, &v3(&u, o), &v3(&u, o + 3), &lp, &lr, at);
            put3(&mut hxr, o, &hp);
            put3(&mut hxr, o + 3, &(hr + th));
            put3(&mut hur, o, &hv);
            put3(&mut hur, o + 3, &hw);
        }
        assert_all_close([(f, fr), (hx, hxr), (hu, hur)], 1e-13, (tc, te));
    }
}

/// With a held target the zero-horizon optimum is still the CLF law (the cost weighs
/// the correction on top of the feed-forward, and `H_u` is unchanged).
#[test]
fn zero_horizon_solution_with_a_moving_target_is_the_clf_law() {
    let w = weights();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut c = Cgmres::new(moving(&mut rng), CgmresSettings::default()).unwrap();
    let z = state(&mut rng, 0.7, 0.3);
    c.init(0.0, &z);
    let uk = w.clf_law(&error_vector_of(&z));
    let d = (c.first_input() - uk).norm();
    assert!(d < 1e-12 * (1.0 + uk.norm()), "{d:e}");
}

/// The RHC's products with `F_U` from the right-hand side's base point (`kmax + 2`
/// evaluations of `F`) against Ohtsuka's third one (`kmax + 3`), over 2 s of a closed
/// loop (the model as the plant) from large rotation errors, with a static and a held
/// target: `u` moves far less than halving the forward-difference step `h` moves it,
/// the scale of the forward differences' own error.
#[test]
fn the_shared_base_point_moves_u_far_less_than_halving_h() {
    use crate::test_fixtures::BasePoint;
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let settings = CgmresSettings::default();
    let half_h = CgmresSettings {
        fd_step: settings.fd_step / 2.0,
        ..settings
    };
    let z0 = state(&mut rng, 1.5, 0.9);
    for problem in [RhcProblem::new(weights()), moving(&mut rng)] {
        assert!(problem.shared_base_point());
        let run = |shared: bool, s: CgmresSettings| -> Vec<f64> {
            let mut c = Cgmres::new(BasePoint::new(problem, shared), s).unwrap();
            let mut z = z0;
            c.init(0.0, &z);
            let mut us = Vec::new();
            for k in 0..1000 {
                let u = c.first_input();
                us.extend_from_slice(u.as_slice());
                c.update(k as f64 * s.sampling_period, &z);
                let mut f = Vector12::zeros();
                problem.state_eq(0.0, &z, &u, &mut f, &mut StageCache::default());
                z += f * s.sampling_period;
            }
            us
        };
        let three = run(false, settings);
        let max_diff = |a: &[f64]| {
            a.iter()
                .zip(&three)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        let (shared, halved) = (
            max_diff(&run(true, settings)),
            max_diff(&run(false, half_h)),
        );
        let scale = three.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            shared < 1e-2 * halved && halved < 1e-4 * scale,
            "|Δu| {shared:e} (shared base point) against {halved:e} (h/2), max |u| {scale}"
        );
    }
}

/// The lanes' negation is IEEE negation, the sign bit flipped (as nalgebra's, which the
/// generic stage functions use), not `0 − x`: the two differ at `±0`.
#[test]
fn lane_negation_flips_the_sign_bit() {
    use super::lanes::L2;
    let bits = |l: L2| l.lanes().map(f64::to_bits);
    for [a, b] in [
        [0.0, -0.0],
        [1.5, -2.25],
        [f64::INFINITY, f64::MIN_POSITIVE],
    ] {
        assert_eq!(bits(-L2::new([a, b])), [(-a).to_bits(), (-b).to_bits()]);
    }
}
