use super::*;
use crate::control::limits::{LimitMode, TwistLimits};
use crate::solver::STAGE_CACHE_LEN;
use crate::test_fixtures::uneven_weights as weights;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn limits() -> TwistLimits {
    TwistLimits {
        max: Twist::new(0.1, 0.15, 0.2, 0.4, 0.5, 0.6),
        norm_max: [f64::INFINITY; 2],
        mode: LimitMode::Bounded,
        dummy_weight: 0.01,
        planner_share: crate::control::limits::DEFAULT_PLANNER_SHARE,
    }
}

fn v3(rng: &mut ChaCha8Rng, s: f64) -> Vector3<f64> {
    Vector3::from_fn(|_, _| rng.random_range(-s..s))
}

fn twist(rng: &mut ChaCha8Rng, s: f64) -> Twist {
    Twist::from_fn(|_, _| rng.random_range(-s..s))
}

/// A problem with a random command map (`g_cd`, `V_cd`, feed-forward) and, when
/// `moving`, a held moving target.
fn problem(rng: &mut ChaCha8Rng, moving: bool) -> BoundedRhcProblem {
    let mut p = BoundedRhcProblem::new(weights(), limits());
    let g_cd = Pose::from_parts(v3(rng, 0.5), v3(rng, 1.5));
    p.hold_command_map(
        0.0,
        CommandMap::new(&g_cd, &twist(rng, 0.05), &twist(rng, 0.05)),
    );
    if moving {
        p.set_target(Some(HeldTarget {
            v_wo: twist(rng, 0.1),
            feedforward: Vector12::from_fn(|_, _| rng.random_range(-0.1..0.1)),
        }));
    }
    p
}

/// An input whose camera command lies at `|y_j|/m_j ≤ reach` (some components close
/// to the bound when `reach` is close to 1).
fn input_inside(rng: &mut ChaCha8Rng, p: &BoundedRhcProblem, reach: f64) -> Vector12 {
    let m = p.limits().max;
    let y = if reach > 0.0 {
        Twist::from_fn(|j, _| m[j] * rng.random_range(-reach..reach))
    } else {
        Twist::zeros()
    };
    let a_inv = p.command_map().a.try_inverse().unwrap();
    let uc = a_inv * (y - p.command_map().b);
    stack(&uc, &twist(rng, 1.0))
}

fn state(rng: &mut ChaCha8Rng) -> Vector12 {
    let mut z = Vector12::from_fn(|_, _| rng.random_range(-0.5..0.5));
    for o in [3, 9] {
        let r = v3(rng, 1.0);
        z.fixed_rows_mut::<3>(o)
            .copy_from(&(r * (rng.random_range(0.0..2.5) / r.norm())));
    }
    z
}

/// The Hamiltonian of the condensed problem, `H = l + P(y) + λᵀ f`.
fn hamiltonian(p: &BoundedRhcProblem, z: &Vector12, u: &Vector12, l: &Vector12) -> f64 {
    let mut f = Vector12::zeros();
    p.state_eq(0.0, z, u, &mut f, &mut StageCache::default());
    p.stage_cost(0.0, z, u) + l.dot(&f)
}

/// `(∂H/∂u, ∂H/∂x)` by fourth-order central differences of [`hamiltonian`]; the step
/// shrinks with the distance `1 − reach` to the bound (the barrier's curvature).
fn fd_gradients(
    p: &BoundedRhcProblem,
    z: &Vector12,
    u: &Vector12,
    lambda: &Vector12,
    reach: f64,
) -> (Vector12, Vector12) {
    let e = 1e-6 * (1.0 - reach).max(0.01);
    let fd = |f: &dyn Fn(f64) -> f64| {
        (-f(2.0 * e) + 8.0 * f(e) - 8.0 * f(-e) + f(-2.0 * e)) / (12.0 * e)
    };
    let d = |k: usize, s: f64| Vector12::from_fn(|i, _| if i == k { s } else { 0.0 });
    (
        Vector12::from_fn(|k, _| fd(&|s| hamiltonian(p, z, &(u + d(k, s)), lambda))),
        Vector12::from_fn(|k, _| fd(&|s| hamiltonian(p, &(z + d(k, s)), u, lambda))),
    )
}

/// `H_u` and `H_x` (with the constraint terms) against central differences of `H`,
/// static and moving target, commands from the middle of the box to 99.9 % of a bound.
#[test]
fn hu_and_hx_match_finite_differences_of_the_hamiltonian() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut worst: f64 = 0.0;
    for case in 0..60 {
        let p = problem(&mut rng, case % 2 == 1);
        let reach = [0.5, 0.9, 0.999][case % 3];
        let z = state(&mut rng);
        let u = input_inside(&mut rng, &p, reach);
        let lambda = Vector12::from_fn(|_, _| rng.random_range(-2.0..2.0));
        let (mut hx, mut hu) = (Vector12::zeros(), Vector12::zeros());
        p.hx_hu(&Stage::new(0.0, &z, &u, &lambda), &mut hx, &mut hu);
        let (fd_hu, fd_hx) = fd_gradients(&p, &z, &u, &lambda, reach);
        for k in 0..12 {
            let (fd_u, fd_x) = (fd_hu[k], fd_hx[k]);
            let eu = (fd_u - hu[k]).abs() / (1.0 + hu[k].abs());
            let ex = (fd_x - hx[k]).abs() / (1.0 + hx[k].abs());
            worst = worst.max(eu).max(ex);
            assert!(eu < 1e-5, "case {case} H_u[{k}]: {fd_u} vs {}", hu[k]);
            assert!(ex < 1e-5, "case {case} H_x[{k}]: {fd_x} vs {}", hx[k]);
        }
    }
    assert!(worst > 0.0);
}

/// The bound terms enter `H_u` only: `H_x` is the unconstrained problem's, and `H_u`
/// differs from it by exactly `Aᵀ ∇P`, which vanishes at `y = 0`.
#[test]
fn bound_terms_are_a_t_grad_p_in_h_u_only() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p = problem(&mut rng, false);
    let z = state(&mut rng);
    let lambda = Vector12::from_fn(|_, _| rng.random_range(-2.0..2.0));
    let u = input_inside(&mut rng, &p, 0.95);
    let (mut hx, mut hu, mut hx0, mut hu0) = (
        Vector12::zeros(),
        Vector12::zeros(),
        Vector12::zeros(),
        Vector12::zeros(),
    );
    p.hx_hu(&Stage::new(0.0, &z, &u, &lambda), &mut hx, &mut hu);
    p.unconstrained()
        .hx_hu(&Stage::new(0.0, &z, &u, &lambda), &mut hx0, &mut hu0);
    assert_eq!(hx, hx0);
    let (g, _) = p.limits().barrier_derivatives(&p.command_map().apply(&u));
    let atg = p.command_map().a.transpose() * g;
    for k in 0..12 {
        let want = if k < 6 { hu0[k] + atg[k] } else { hu0[k] };
        assert!((hu[k] - want).abs() < 1e-14 * (1.0 + want.abs()));
    }
    // At y = 0 the barrier is flat: the bounded H_u is the unconstrained one.
    let mut u0 = input_inside(&mut rng, &p, 0.0);
    u0.fixed_rows_mut::<6>(6).fill(0.3);
    p.hu(&Stage::new(0.0, &z, &u0, &lambda), &mut hu);
    p.unconstrained()
        .hu(&Stage::new(0.0, &z, &u0, &lambda), &mut hu0);
    assert!((hu - hu0).norm() < 1e-15);
}

/// The cached path of the solver's sweeps gives what the plain one gives: `ż` whatever
/// the cache held before, `(H_x, H_u)` with the cache as without.
#[test]
fn cached_path_is_the_plain_path() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for moving in [false, true] {
        let p = problem(&mut rng, moving);
        let z = state(&mut rng);
        let u = input_inside(&mut rng, &p, 0.9);
        let lambda = Vector12::from_fn(|_, _| rng.random_range(-2.0..2.0));
        let mut cache = [0.0; STAGE_CACHE_LEN];
        let (mut f1, mut f2) = (Vector12::zeros(), Vector12::zeros());
        p.state_eq(0.0, &z, &u, &mut f1, &mut cache);
        p.state_eq(0.0, &z, &u, &mut f2, &mut [f64::NAN; STAGE_CACHE_LEN]);
        assert_eq!(f1, f2);
        let (mut hx1, mut hu1, mut hx2, mut hu2) = (
            Vector12::zeros(),
            Vector12::zeros(),
            Vector12::zeros(),
            Vector12::zeros(),
        );
        let s = Stage::new(0.0, &z, &u, &lambda);
        p.hx_hu(&s.with_cache(&cache), &mut hx1, &mut hu1);
        p.hx_hu(&s, &mut hx2, &mut hu2);
        assert_eq!((hx1, hu1), (hx2, hu2));
    }
}

/// The zero-horizon solution `u`, its command `y`, `λ = ∂φ_T/∂x` and `H_u` there.
fn zero_horizon_and_hu(
    p: &BoundedRhcProblem,
    z: &Vector12,
) -> (Vector12, Twist, Vector12, Vector12) {
    let u = p.zero_horizon(0.0, z);
    let y = p.command_map().apply(&u);
    let mut lambda = Vector12::zeros();
    p.terminal_grad(0.0, z, &mut lambda);
    let mut hu = Vector12::zeros();
    p.hu(&Stage::new(0.0, z, &u, &lambda), &mut hu);
    (u, y, lambda, hu)
}

/// The zero-horizon solution is the stationary point of `H` at `T = 0`
/// (`‖H_u‖` at rounding level), strictly inside the bounds even where the CLF law
/// breaks them many times over; with bounds far away it is the CLF law.
#[test]
fn zero_horizon_solution_is_stationary_and_inside() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut outside = 0;
    for case in 0..40 {
        let p = problem(&mut rng, case % 2 == 1);
        let z = state(&mut rng);
        let (_, y, lambda, hu) = zero_horizon_and_hu(&p, &z);
        assert!(p.limits().strictly_inside(&y), "case {case}: {y}");
        assert!(hu.norm() < 1e-9, "case {case}: ‖H_u‖ = {}", hu.norm());
        // How far the unconstrained optimum is outside.
        let mut hu0 = Vector12::zeros();
        p.unconstrained()
            .hu(&Stage::new(0.0, &z, &Vector12::zeros(), &lambda), &mut hu0);
        let u_clf = -hu0.component_div(&(weights().r * 2.0));
        if p.limits().ratio(&p.command_map().apply(&u_clf)) > 2.0 {
            outside += 1;
        }
    }
    assert!(
        outside > 10,
        "the cases must exercise active bounds ({outside})"
    );
    // Bounds far away: the barrier's bias is r_d ψ(y/m) ≈ r_d y/m, i.e. ~1e-8 relative.
    let mut far = limits();
    far.max = Twist::repeat(1e6);
    let mut p = BoundedRhcProblem::new(weights(), far);
    p.hold_command_map(0.0, *problem(&mut rng, false).command_map());
    let z = state(&mut rng);
    let u = p.zero_horizon(0.0, &z);
    let mut lambda = Vector12::zeros();
    p.terminal_grad(0.0, &z, &mut lambda);
    let mut hu0 = Vector12::zeros();
    p.unconstrained()
        .hu(&Stage::new(0.0, &z, &Vector12::zeros(), &lambda), &mut hu0);
    let u_clf = -hu0.component_div(&(weights().r * 2.0));
    assert!((u - u_clf).norm() < 1e-7 * u_clf.norm(), "{u} vs {u_clf}");
}

/// One box component active: the bounded zero-horizon optimum of a separable case has
/// the closed form of a 1-D problem, `2 r u − c + r_d u/√(m² − u²) = 0`, solved here by
/// bisection (an independent reference).
/// The root in `(0, hi)` of an increasing `g` (negative at 0), by bisection to the last bit.
fn increasing_root(g: impl Fn(f64) -> f64, hi: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, hi);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

#[test]
fn zero_horizon_matches_the_one_dimensional_closed_form() {
    let w = CostWeights::uniform(10.0, 1.0, 6.5);
    let lim = limits();
    let p = BoundedRhcProblem::new(w, lim);
    // z with only p_ec,x: the CLF law asks v_x = (ρ/2) p_x, a pure translation.
    let mut z = Vector12::zeros();
    z[0] = 0.3;
    let u = p.zero_horizon(0.0, &z);
    let (c, m, rd) = (w.rho * z[0], lim.max[0], lim.dummy_weight);
    let g = |x: f64| 2.0 * x - c + rd * x / (m * m - x * x).sqrt();
    let lo = increasing_root(g, m);
    assert!((u[0] - lo).abs() < 1e-12, "{} vs {lo}", u[0]);
    assert!(u[0] < m && u[0] > 0.99 * m, "active: {} of {m}", u[0]);
    for k in 1..12 {
        assert!(u[k].abs() < 1e-15, "u[{k}] = {}", u[k]);
    }
}

/// The per-axis box of [`limits`] with norm bounds inside its corners: `‖v‖ ≤ 0.2`
/// (the box's corner is at 0.27), `‖ω‖ ≤ 0.7` (0.88).
fn norm_limits() -> TwistLimits {
    TwistLimits {
        norm_max: [0.2, 0.7],
        ..limits()
    }
}

/// Norm bounds inside a box twice as wide: the norm bounds bind.
fn loose_box_norm_limits() -> TwistLimits {
    TwistLimits {
        max: Twist::new(0.4, 0.4, 0.4, 1.4, 1.4, 1.4),
        ..norm_limits()
    }
}

/// An input whose camera command respects the box and lies at `‖w‖/n = reach` of
/// each norm bound (or inside the box, if that is tighter).
fn input_in_ball(rng: &mut ChaCha8Rng, p: &BoundedRhcProblem, reach: f64) -> Vector12 {
    let l = *p.limits();
    let mut y = Twist::zeros();
    for b in 0..2 {
        let d = v3(rng, 1.0).normalize() * (l.norm_max[b] * reach);
        // Shrink into the box, keeping the direction.
        let s = (0..3).fold(1.0_f64, |s, i| {
            s.min(0.999 * l.max[3 * b + i] / d[i].abs().max(1e-300))
        });
        y.fixed_rows_mut::<3>(3 * b).copy_from(&(d * s));
    }
    let a_inv = p.command_map().a.try_inverse().unwrap();
    let uc = a_inv * (y - p.command_map().b);
    stack(&uc, &twist(rng, 1.0))
}

/// With norm bounds (alongside the box): `H_u` and `H_x` against fourth-order central
/// differences of `H`, static and moving target, from half the norm bound to 99.9 %.
#[test]
fn norm_bounds_hu_and_hx_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut norm_active = 0;
    for case in 0..60 {
        let mut p = problem(&mut rng, case % 2 == 1);
        let map = *p.command_map();
        let lim = [norm_limits(), loose_box_norm_limits()][(case / 3) % 2];
        p = BoundedRhcProblem::new(weights(), lim);
        p.hold_command_map(0.0, map);
        let reach = [0.5, 0.9, 0.999][case % 3];
        let z = state(&mut rng);
        let u = input_in_ball(&mut rng, &p, reach);
        let y = p.command_map().apply(&u);
        assert!(p.limits().strictly_inside(&y));
        if p.limits().norm_ratio(&y) > p.limits().axis_ratio(&y) {
            norm_active += 1;
        }
        let lambda = Vector12::from_fn(|_, _| rng.random_range(-2.0..2.0));
        let (mut hx, mut hu) = (Vector12::zeros(), Vector12::zeros());
        p.hx_hu(&Stage::new(0.0, &z, &u, &lambda), &mut hx, &mut hu);
        let (mut hx0, mut hu0) = (Vector12::zeros(), Vector12::zeros());
        p.unconstrained()
            .hx_hu(&Stage::new(0.0, &z, &u, &lambda), &mut hx0, &mut hu0);
        assert_eq!(hx, hx0, "the bounds do not enter H_x");
        let (fd_hu, fd_hx) = fd_gradients(&p, &z, &u, &lambda, reach);
        for k in 0..12 {
            let (fd_u, fd_x) = (fd_hu[k], fd_hx[k]);
            assert!(
                (fd_u - hu[k]).abs() < 1e-5 * (1.0 + hu[k].abs()),
                "case {case} H_u[{k}]: {fd_u} vs {}",
                hu[k]
            );
            assert!(
                (fd_x - hx[k]).abs() < 1e-5 * (1.0 + hx[k].abs()),
                "case {case} H_x[{k}]: {fd_x} vs {}",
                hx[k]
            );
        }
    }
    assert!(
        norm_active > 25,
        "the norm bounds must be the binding ones ({norm_active})"
    );
}

/// With norm bounds the zero-horizon solution (whose Newton step uses the barrier's full
/// Hessian) is stationary and strictly inside every bound.
#[test]
fn norm_bounds_zero_horizon_is_stationary_and_inside() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut outside = 0;
    for case in 0..40 {
        let map = *problem(&mut rng, false).command_map();
        let mut p = BoundedRhcProblem::new(weights(), norm_limits());
        p.hold_command_map(0.0, map);
        let z = state(&mut rng);
        let (_, y, _, hu) = zero_horizon_and_hu(&p, &z);
        assert!(p.limits().strictly_inside(&y), "case {case}: {y}");
        assert!(
            hu.norm() < 1e-9,
            "case {case}: ‖H_u‖ = {} at {y}",
            hu.norm()
        );
        if p.limits().norm_ratio(&y) > 0.99 {
            outside += 1;
        }
    }
    assert!(outside > 10, "the norm bounds must be active ({outside})");
}

/// A norm bound alone, a translation error along `(3, −2, 0)`: by symmetry the
/// zero-horizon optimum is `v = x ĉ` with `x` the root of the 1-D condition
/// `2 r x − ‖c‖ + r_d x/√(n² − x²) = 0` (`c = ρ p`), found here by bisection.
#[test]
fn norm_bound_zero_horizon_matches_the_one_dimensional_closed_form() {
    let w = CostWeights::uniform(10.0, 1.0, 6.5);
    let lim = TwistLimits {
        max: Twist::repeat(f64::INFINITY),
        norm_max: [0.2, f64::INFINITY],
        ..limits()
    };
    let p = BoundedRhcProblem::new(w, lim);
    let mut z = Vector12::zeros();
    z[0] = 0.3;
    z[1] = -0.2;
    let c = Vector3::new(z[0], z[1], 0.0) * w.rho;
    let (n, rd) = (lim.norm_max[0], lim.dummy_weight);
    let g = |x: f64| 2.0 * x - c.norm() + rd * x / (n * n - x * x).sqrt();
    let lo = increasing_root(g, n);
    let u = p.zero_horizon(0.0, &z);
    let want = c.normalize() * lo;
    let v = Vector3::new(u[0], u[1], u[2]);
    assert!((v - want).norm() < 1e-12, "{v} vs {want}");
    assert!(
        v.norm() > 0.99 * n && v.norm() < n,
        "active: {} of {n}",
        v.norm()
    );
    for k in 3..12 {
        assert!(u[k].abs() < 1e-15, "u[{k}] = {}", u[k]);
    }
}

/// The bounded problem's residual (the unconstrained sweep fused on lanes plus each
/// stage's bound terms) against the generic sweep over its `hx_hu`: the same numbers bit
/// for bit on every CPU (the portable lanes, whatever `simd::fused` says), static target
/// or held, on a drifting command map, so that `A(t_i)` differs stage by stage.
#[test]
fn residual_is_the_generic_sweep_bit_for_bit() {
    use crate::solver::Sweep;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for case in 0..24 {
        let mut p = problem(&mut rng, case % 4 == 3);
        let g_cd = Pose::from_parts(v3(&mut rng, 0.5), v3(&mut rng, 1.5));
        let (at, bt) = (p.command_map().a, p.command_map().b);
        let next = CommandMap::new(&g_cd, &twist(&mut rng, 0.05), &twist(&mut rng, 0.05));
        // A map 5 % of the way to another one, 0.1 s later: rates of order 0.5 1/s.
        p.set_command_map(
            0.1,
            CommandMap {
                a: at + (next.a - at) * 0.05,
                b: bt + (next.b - bt) * 0.05,
            },
        );
        let steps = 1 + case % 10;
        let dtau = rng.random_range(1e-3..0.02);
        let u: Vec<f64> = (0..steps)
            .flat_map(|_| input_inside(&mut rng, &p, 0.6).as_slice().to_vec())
            .collect();
        let z = state(&mut rng);
        let (own, generic) = {
            let n = steps * 12;
            let mut sweep = Sweep::new(steps, BoundedRhcProblem::SWEEP_SCRATCH);
            let (mut own, mut generic) = (vec![f64::NAN; n], vec![f64::NAN; n]);
            sweep.generic::<BoundedRhcProblem, 12>(&p, 0.1, dtau, &z, &u, &mut generic);
            p.residual(&mut sweep, 0.1, dtau, &z, &u, &mut own);
            (own, generic)
        };
        assert!(generic.iter().all(|x| x.is_finite()), "case {case}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&own), bits(&generic), "case {case}");
        assert!(!p.fused());
    }
}
