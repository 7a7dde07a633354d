use super::*;
use crate::control::limits::TwistLimits;
use crate::test_fixtures::{seed_camera, seed_points};
use nalgebra::DVector;
use std::f64::consts::{FRAC_PI_2, PI};

fn seed_g_cd0() -> Pose {
    Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros())
}

fn seed_g_cdf() -> Pose {
    Pose::from_parts(
        Vector3::new(-0.23, -0.3, -1.35),
        Vector3::new(0.0, 0.0, FRAC_PI_2),
    )
}

fn rotation_error(a: &Pose, b: &Pose) -> f64 {
    crate::lie::so3_log(&(a.rotation().transpose() * b.rotation())).norm()
}

/// The seed's feature model, its depth sign read at `g_cd0`.
fn model(cam: Camera, pts: Vec<Vector3<f64>>, g_cd0: &Pose) -> FeatureModel {
    FeatureModel::seen_from(cam, pts, g_cd0)
}

fn seed_path() -> PlannedPath {
    plan_path(
        model(seed_camera(), seed_points(), &seed_g_cd0()),
        seed_g_cdf(),
        seed_g_cd0(),
        NavigationSettings::default(),
        6.0,
        0.002,
    )
    .unwrap()
}

/// The seed scenario (paper Sec. VI): Theorem 2's monitors hold at every 2 ms sample, the
/// planner reaches g_cdf, and the camera backs away once (depth grows, then shrinks).
#[test]
fn seed_planner_keeps_phi_monotone_and_features_in_view_and_reaches_goal() {
    let path = seed_path();
    let st = path.status;
    assert_eq!(path.t.len(), 3001);
    assert!(st.phi_monotone && st.always_in_view, "{st:?}");
    assert_eq!(st.fault, None);
    assert_eq!(st.stalled, None);
    // Strictly decreasing ϕ at every step (measured max increase ≈ −1.9e-11).
    assert!(st.max_phi_increase < 0.0, "{}", st.max_phi_increase);
    assert!(path.nav_phi.windows(2).all(|w| w[1] <= w[0]));
    // Every feature inside D at every sample (measured min margin 0.0442).
    assert!(path.margin.iter().all(|&m| m > 0.04), "{}", st.min_margin);
    assert!((st.min_margin - 0.0442).abs() < 1e-3, "{}", st.min_margin);
    // The progress never comes near the stall threshold (measured min 0.965).
    assert!(st.min_progress > 0.9, "{}", st.min_progress);
    // At 6 s: ϕ ≈ 1.25e-9, ‖p − p_cdf‖ ≈ 8.3e-5 m, rotation error ≈ 1.4e-4 rad.
    let g_end = *path.g_cd.last().unwrap();
    let dp = (g_end.translation() - seed_g_cdf().translation()).norm();
    let dr = rotation_error(&seed_g_cdf(), &g_end);
    assert!(st.phi < 1e-8, "{}", st.phi);
    assert!(dp < 2e-4 && dr < 3e-4, "dp {dp}, dr {dr}");
    let t_conv = st.converged.expect("converged");
    assert!((4.5..6.0).contains(&t_conv), "{t_conv}");
    // Depth |z|: 1.35 → max ≈ 2.89 near t ≈ 2.2 s → back to 1.35 (dips to ≈ 1.276
    // around t ≈ 4.2 s on the way).
    let depth: Vec<f64> = path.g_cd.iter().map(|g| -g.translation().z).collect();
    let (k_max, d_max) = depth
        .iter()
        .copied()
        .enumerate()
        .fold((0, 0.0), |a, (k, d)| if d > a.1 { (k, d) } else { a });
    let d_min = depth.iter().copied().fold(f64::INFINITY, f64::min);
    assert!((2.8..3.0).contains(&d_max), "{d_max}");
    assert!((1.5..3.0).contains(&path.t[k_max]), "{}", path.t[k_max]);
    assert!(
        depth[..k_max].windows(2).all(|w| w[1] >= w[0]),
        "depth grows first"
    );
    assert!((1.25..1.35).contains(&d_min), "{d_min}");
    assert!((depth[3000] - 1.35).abs() < 2e-4, "{}", depth[3000]);
    // Every sample's rotation stays orthonormal.
    assert!(path.g_cd.iter().all(|g| g.orthonormality_error() < 1e-12));
}

/// `V_cd` is eq. 34 and `current`/`advance` integrate `ġ_cd = g_cd V_cd^` by ZOH.
#[test]
fn planner_velocity_is_eq_34_and_advance_is_zoh_on_the_group() {
    let mut p = new_planner(NavigationSettings::default()).unwrap();
    assert_eq!(p.depth_sign(), -1.0);
    let (g0, v0) = p.current();
    assert_eq!(g0, seed_g_cd0());
    let cam = seed_camera();
    let mut f = vec![Vector2::zeros(); 4];
    cam.project_into(&g0, &seed_points(), -1.0, &mut f).unwrap();
    let mut grad = vec![Vector2::zeros(); 4];
    p.navigation_function().gradient(&f, &mut grad);
    let expect = -2e-5 * cam.pinv_apply(&g0, &seed_points(), &grad);
    assert!(
        (v0 - expect).norm() < 1e-14 * expect.norm(),
        "{v0} vs {expect}"
    );
    p.advance(0.002);
    let (g1, _) = p.current();
    let zoh = g0 * Pose::exp(&(v0 * 0.002));
    assert!(
        (g1.translation() - zoh.translation()).norm() < 1e-14
            && (g1.rotation() - zoh.rotation()).norm() < 1e-12
    );
    // ϕ̇ ≈ −k_cd ‖P∇ϕ‖² (eq. 43): the first step's decrease to first order.
    let phi1 = p.status().phi;
    let phi0 = p.navigation_function().phi(&f);
    let (_, jtg) = cam.normal_equations(&g0, &seed_points(), &grad);
    let rate = jtg.dot(&(-v0));
    assert!(
        ((phi1 - phi0) / 0.002 + rate).abs() < 0.05 * rate,
        "{} vs {}",
        (phi1 - phi0) / 0.002,
        -rate
    );
    // Invalid dt changes nothing.
    for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        p.advance(dt);
    }
    assert_eq!(p.current().0, g1);
    assert_eq!(p.status().steps, 1);
}

#[test]
fn constant_desired_motion_holds_the_final_pose() {
    let mut d = DesiredMotion::Constant {
        g_cdf: seed_g_cdf(),
    };
    d.advance(0.002);
    assert_eq!(d.current(), (seed_g_cdf(), Twist::zeros()));
    assert!(d.status().is_none());
    assert_eq!(d.g_cdf(), seed_g_cdf());
    let p = new_planner(NavigationSettings::default()).unwrap();
    let mut d = DesiredMotion::Navigation(p.clone());
    let mut q = p;
    for _ in 0..10 {
        d.advance(0.002);
        q.advance(0.002);
    }
    assert_eq!(d.current(), q.current());
    assert_eq!(d.status(), Some(q.status()));
    assert_eq!(d.g_cdf(), seed_g_cdf());
}

/// A `K_s` built so that `∇ϕ(f(g*))` lies in `NS(J_Lᵀ(g*))` at the seed's initial pose
/// `g*` (Theorem 2's assumption fails there): `g*` is an equilibrium of eq. 35 with
/// `ϕ > 0`, a spurious minimum. The planner started there reports a stall at t = 0 and
/// holds `g_cd`, and never reports convergence.
#[test]
fn stall_is_reported_where_gradient_is_in_null_space_of_jacobian_transpose() {
    let cam = seed_camera();
    let pts = seed_points();
    let g_star = seed_g_cd0();
    let mut f = vec![Vector2::zeros(); 4];
    let mut f_goal = vec![Vector2::zeros(); 4];
    cam.project_into(&g_star, &pts, -1.0, &mut f).unwrap();
    cam.project_into(&seed_g_cdf(), &pts, -1.0, &mut f_goal)
        .unwrap();
    // κ = 1: s_j and the diagonal chain factor d_j of eq. 41 at f(g*).
    let (mut s, mut d) = (DVector::zeros(8), DVector::zeros(8));
    for j in 0..8 {
        let (lo, hi) = if j % 2 == 0 { cam.fov_x } else { cam.fov_y };
        let eta = |v: f64| (2.0 * v - (hi + lo)) / (hi - lo);
        let (e, ef) = (eta(f[j / 2][j % 2]), eta(f_goal[j / 2][j % 2]));
        s[j] = (e - ef) / (1.0 - e * e).sqrt();
        d[j] = (1.0 - e * ef) / (1.0 - e * e).powf(1.5) * 2.0 / (hi - lo);
    }
    // n ∈ NS(J_Lᵀ): the part of a fixed vector orthogonal to the range of J_L.
    let mut jl = DMatrix::zeros(8, 6);
    for (i, p) in pts.iter().enumerate() {
        jl.view_mut((2 * i, 0), (2, 6))
            .copy_from(&cam.point_jacobian(&g_star, p));
    }
    let r = DVector::from_vec(vec![1.0, -2.0, 0.5, 1.5, -1.0, 0.3, 2.0, -0.7]);
    let proj = &jl * (jl.transpose() * &jl).try_inverse().unwrap() * jl.transpose();
    let n = &r - &proj * &r;
    assert!((jl.transpose() * &n).norm() < 1e-9 * n.norm() * jl.norm());
    // K_s s = u := n ./ d, SPD: K = u uᵀ/(uᵀs) + I − s sᵀ/(sᵀs), needs uᵀs > 0.
    let mut u = n.component_div(&d);
    assert!(u.dot(&s).abs() > 1e-9 * u.norm() * s.norm());
    // Scale (and sign) so that uᵀs = 2: ϕ̄ = ½ sᵀK s = ½ uᵀs = 1, ϕ(f(g*)) = ½.
    u *= 2.0 / u.dot(&s);
    let k =
        &u * u.transpose() / u.dot(&s) + DMatrix::identity(8, 8) - &s * s.transpose() / s.dot(&s);
    let k = (&k + k.transpose()) * 0.5;
    let settings = NavigationSettings {
        k_s: Some(k),
        ..Default::default()
    };
    let mut p = NavigationPlanner::new(model(cam, pts, &g_star), seed_g_cdf(), g_star, settings)
        .expect("valid K_s");
    let st = *p.status();
    let phi0 = st.phi;
    assert!((phi0 - 0.5).abs() < 1e-12, "{phi0}");
    assert!(st.progress < 1e-8, "{}", st.progress);
    assert_eq!(st.stalled, Some((0.0, phi0)));
    assert_eq!(p.current().1, Twist::zeros());
    for _ in 0..500 {
        p.advance(0.002);
    }
    let st = *p.status();
    assert_eq!(p.current(), (g_star, Twist::zeros()));
    assert_eq!(st.stalled, Some((0.0, phi0)));
    assert_eq!(st.converged, None);
    assert!(p.holding());
    assert!((st.t - 1.0).abs() < 1e-9);
}

/// m = 4 coplanar symmetric points, goal rotated by π about the optical axis: `∇ϕ` pulls
/// the image toward its centre, so the flow of eq. 35 retreats to a spurious minimum at
/// infinite depth (`J_L → 0`, `‖V_cd‖` blows up in finite time). The ZOH step stops
/// being a descent step near 20 m depth; the planner rejects it, holds the last
/// admissible `g_cd` and never reports convergence or a feature out of view.
#[test]
fn escape_to_infinite_depth_is_caught_not_reported_as_convergence() {
    let pts = vec![
        Vector3::new(0.1, 0.1, 0.0),
        Vector3::new(-0.1, 0.1, 0.0),
        Vector3::new(-0.1, -0.1, 0.0),
        Vector3::new(0.1, -0.1, 0.0),
    ];
    let g0 = Pose::from_parts(Vector3::new(0.0, 0.0, -1.35), Vector3::zeros());
    let gf = Pose::from_parts(Vector3::new(0.0, 0.0, -1.35), Vector3::new(0.0, 0.0, PI));
    let path = plan_path(
        model(seed_camera(), pts, &g0),
        gf,
        g0,
        // The escape off: this checks the refusal that hands the planner to it.
        NavigationSettings {
            escape_tries: 0,
            ..NavigationSettings::default()
        },
        6.0,
        0.002,
    )
    .unwrap();
    let st = path.status;
    assert!(st.phi_monotone && st.always_in_view, "{st:?}");
    assert_eq!(st.converged, None);
    let (t_fault, fault) = st.fault.expect("escape caught");
    assert!(
        matches!(fault, PlannerFault::PhiIncrease { .. }),
        "{fault:?}"
    );
    assert!((0.3..0.6).contains(&t_fault), "{t_fault}");
    let g_end = *path.g_cd.last().unwrap();
    assert!(-g_end.translation().z > 10.0, "{}", g_end.translation().z);
    assert!(st.phi > 0.2, "{}", st.phi);
    assert_eq!(*path.v_cd.last().unwrap(), Twist::zeros());
}

fn new_planner(settings: NavigationSettings) -> Result<NavigationPlanner, FieldError> {
    NavigationPlanner::new(
        model(seed_camera(), seed_points(), &seed_g_cd0()),
        seed_g_cdf(),
        seed_g_cd0(),
        settings,
    )
}

#[test]
fn settings_validation_names_the_field() {
    let field = |s: NavigationSettings| new_planner(s).unwrap_err().path;
    let d = NavigationSettings::default;
    assert!(d().validate(4).is_ok());
    for kappa in [0.0, -1.0, 0.3, f64::NAN, f64::INFINITY] {
        assert_eq!(field(NavigationSettings { kappa, ..d() }), "planner.kappa");
    }
    assert!(new_planner(NavigationSettings { kappa: 1.5, ..d() }).is_ok());
    for k_cd in [0.0, -2e-5, f64::NAN, f64::INFINITY] {
        assert_eq!(field(NavigationSettings { k_cd, ..d() }), "planner.k_cd");
    }
    let wrong = NavigationSettings {
        k_s: Some(DMatrix::identity(6, 6)),
        ..d()
    };
    let e = new_planner(wrong).unwrap_err();
    assert_eq!(e.path, "planner.K_s");
    assert!(e.reason.contains("8x8"), "{e}");
    let mut asym = DMatrix::identity(8, 8);
    asym[(0, 3)] = 0.5;
    assert_eq!(
        field(NavigationSettings {
            k_s: Some(asym),
            ..d()
        }),
        "planner.K_s"
    );
    let indef = DMatrix::from_diagonal(&DVector::from_vec(vec![1., 1., 1., -1., 1., 1., 1., 1.]));
    assert_eq!(
        field(NavigationSettings {
            k_s: Some(indef),
            ..d()
        }),
        "planner.K_s"
    );
    let mut nonsq = DMatrix::identity(8, 8);
    nonsq = nonsq.insert_column(8, 0.0);
    assert_eq!(
        field(NavigationSettings {
            k_s: Some(nonsq),
            ..d()
        }),
        "planner.K_s"
    );
    for v in [-0.1, 1.0, f64::NAN] {
        assert_eq!(
            field(NavigationSettings {
                stall_gradient_tol: v,
                ..d()
            }),
            "planner.stall_gradient_tol"
        );
        assert_eq!(
            field(NavigationSettings {
                stall_phi_goal: v,
                ..d()
            }),
            "planner.stall_phi_goal"
        );
    }
    for v in [-1e-12, f64::INFINITY] {
        assert_eq!(
            field(NavigationSettings {
                monotone_tol: v,
                ..d()
            }),
            "planner.monotone_tol"
        );
    }
    assert_eq!(d().validate(0).unwrap_err().path, "points");
    // The error prints as "field: message".
    let e = new_planner(NavigationSettings { k_cd: 0.0, ..d() }).unwrap_err();
    assert!(e.to_string().starts_with("planner.k_cd: "), "{e}");
}

#[test]
fn goal_initial_points_and_camera_are_validated() {
    let cam = seed_camera();
    let s = NavigationSettings::default;
    let mk = |cam: Camera, pts: Vec<Vector3<f64>>, gf: Pose, g0: Pose| {
        NavigationPlanner::new(model(cam, pts, &g0), gf, g0, s()).unwrap_err()
    };
    // Final desired image on / outside the boundary of D: x of feature 0 exactly at f_xM.
    let goal_px = |x: f64| {
        // Shift the goal so that feature 0 projects to x exactly.
        let g = seed_g_cdf();
        let pc = g.act(&seed_points()[0]);
        let mut p = *g.translation();
        p.x += x * pc.z / 0.008 - pc.x;
        Pose::new(*g.rotation(), p)
    };
    let e = mk(cam, seed_points(), goal_px(0.0023), seed_g_cd0());
    assert_eq!(e.path, "goal", "{e}");
    let e = mk(cam, seed_points(), goal_px(0.003), seed_g_cd0());
    assert_eq!(e.path, "goal", "{e}");
    // Goal behind the camera (object on the +z side there).
    let behind = Pose::from_parts(Vector3::new(0.0, 0.0, 1.35), Vector3::zeros());
    assert_eq!(mk(cam, seed_points(), behind, seed_g_cd0()).path, "goal");
    // Non-finite and non-rotation goal / initial poses.
    let g = seed_g_cdf();
    let nan = Pose::new(*g.rotation(), Vector3::new(f64::NAN, 0.0, 0.0));
    assert_eq!(mk(cam, seed_points(), nan, seed_g_cd0()).path, "goal");
    let skew = Pose::new(g.rotation() * 1.1, *g.translation());
    assert_eq!(mk(cam, seed_points(), skew, seed_g_cd0()).path, "goal");
    assert_eq!(mk(cam, seed_points(), seed_g_cdf(), nan).path, "initial");
    // Initial desired image outside D (camera too close and off-centre).
    let near = Pose::from_parts(Vector3::new(0.2, 0.2, -0.3), Vector3::zeros());
    assert_eq!(mk(cam, seed_points(), seed_g_cdf(), near).path, "initial");
    // Points on both sides of the camera at g_cd0.
    let straddle = Pose::from_parts(Vector3::new(0.0, 0.0, 0.05), Vector3::zeros());
    let e = mk(cam, seed_points(), seed_g_cdf(), straddle);
    assert_eq!(e.path, "initial", "{e}");
    // Points.
    assert_eq!(mk(cam, vec![], seed_g_cdf(), seed_g_cd0()).path, "points");
    let mut bad = seed_points();
    bad[2].y = f64::INFINITY;
    assert_eq!(mk(cam, bad, seed_g_cdf(), seed_g_cd0()).path, "points");
    // Camera.
    let flipped = Camera::new(0.008, (0.0023, -0.0023), (-0.0026, 0.0026));
    assert_eq!(
        mk(flipped, seed_points(), seed_g_cdf(), seed_g_cd0()).path,
        "camera.fov_x"
    );
    // plan_path's own arguments.
    let pp = |duration: f64, dt: f64| {
        plan_path(
            model(cam, seed_points(), &seed_g_cd0()),
            seed_g_cdf(),
            seed_g_cd0(),
            s(),
            duration,
            dt,
        )
    };
    for dt in [0.0, -0.002, f64::NAN] {
        assert_eq!(pp(1.0, dt).unwrap_err().path, "dt");
    }
    for duration in [-1.0, f64::INFINITY, 1e9] {
        assert_eq!(pp(duration, 0.002).unwrap_err().path, "duration");
    }
    let empty = pp(0.0, 0.002).unwrap();
    assert_eq!(empty.t, vec![0.0]);
    assert_eq!(empty.g_cd, vec![seed_g_cd0()]);
}

/// The bounds of `scenarios/seed_bounded.toml` (`|v_j| ≤ 0.3`, `|ω_j| ≤ 1`), with norm
/// bounds `‖v‖ ≤ 0.4`, `‖ω‖ ≤ 1.2` alongside when `norms`, and a planner share of ½.
fn seed_bounds(norms: bool) -> TwistLimits {
    use crate::control::limits::LimitMode;
    let mut l = TwistLimits::per_axis(
        Twist::new(0.3, 0.3, 0.3, 1.0, 1.0, 1.0),
        LimitMode::Bounded,
        0.1,
    );
    if norms {
        l.norm_max = [0.4, 1.2];
    }
    l.planner_share = 0.5;
    l
}

/// The time-scaled planner ("Time scaling" in the module doc): at every sample the
/// camera twist its `V_cd` asks for, `Ad(g_cd) V_cd` (eq. 28 with `u_c = 0`), uses at
/// most the share ½ of every bound (per axis and by norm), `V_cd` is parallel
/// to the unscaled `V_cd` of eq. 34 at the same `g_cd` (a fresh unscaled planner started
/// there), and equals it where that one already respects the share; the scaling acts
/// (the unscaled `Ad(g_cd) V_cd` reaches 4.4 times the bounds on the seed).
#[test]
fn time_scaled_velocity_respects_the_share_and_is_parallel_to_eq_34() {
    for norms in [false, true] {
        let limits = seed_bounds(norms);
        let m = model(seed_camera(), seed_points(), &seed_g_cd0());
        let mut p = NavigationPlanner::new(
            m.clone(),
            seed_g_cdf(),
            seed_g_cd0(),
            NavigationSettings::default(),
        )
        .unwrap()
        .with_speed_bound(Some(limits));
        let (mut peak, mut scaled, mut samples) = (0.0_f64, 0, 0);
        for k in 0..15_000 {
            if k > 0 {
                p.advance(0.002);
            }
            if k % 50 != 0 {
                continue;
            }
            let (g, v) = p.current();
            let (_, v0) =
                NavigationPlanner::new(m.clone(), seed_g_cdf(), g, NavigationSettings::default())
                    .unwrap()
                    .current();
            let r0 = limits.ratio(&g.adjoint_apply(&v0));
            let r = limits.ratio(&g.adjoint_apply(&v));
            peak = peak.max(r0);
            samples += 1;
            assert!(r <= 0.5 * (1.0 + 1e-12), "{k}: {v:?}");
            let n0 = v0.norm();
            if n0 == 0.0 {
                assert_eq!(v.norm(), 0.0);
                continue;
            }
            // Parallel, same sense: v = s v0 with s = min(1, ½ / ratio(v0)).
            let s = v.dot(&v0) / (n0 * n0);
            assert!((v - v0 * s).norm() <= 1e-12 * n0, "{k}: {v:?} vs {v0:?}");
            let want = (0.5 / r0).min(1.0);
            assert!((s - want).abs() <= 1e-12, "{k}: s = {s}, want {want}");
            assert!((p.status().time_scale - s).abs() <= 1e-12);
            if r0 > 0.5 {
                scaled += 1;
                assert!((r - 0.5).abs() < 1e-12, "{k}: the share is used");
            }
        }
        let st = p.status();
        assert!(peak > 4.0, "the unscaled V_cd breaks the bounds: {peak}");
        assert!(scaled > samples / 2, "{scaled} of {samples}");
        // The smallest scaling is ½ / (the largest ratio of Ad(g_cd) V_cd) (measured 0.115).
        let smin = st.time_scale_min.unwrap();
        assert!(
            smin > 0.0 && smin <= 0.5 / peak * (1.0 + 1e-9),
            "{smin} vs {peak}"
        );
        assert!(
            st.phi_monotone && st.always_in_view && st.fault.is_none(),
            "{st:?}"
        );
        assert!(st.converged.is_some(), "{st:?}");
    }
    // Without bounds nothing changes: with_speed_bound(None) is the planner of eq. 34.
    let m = model(seed_camera(), seed_points(), &seed_g_cd0());
    let p = NavigationPlanner::new(m, seed_g_cdf(), seed_g_cd0(), NavigationSettings::default())
        .unwrap();
    let (_, v0) = p.current();
    let q = p.with_speed_bound(None);
    assert_eq!(q.current().1, v0);
    assert_eq!(q.status().time_scale_min, None);
}

/// A time scaling is a re-parametrisation (module doc): the scaled planner traces the
/// unscaled path of eq. 34, only slower. Every pose of the scaled path is within the
/// sample spacing of the unscaled one (translation and rotation), both end at `g_cdf`,
/// and the scaled one takes longer.
#[test]
fn time_scaled_planner_traces_the_same_path_later() {
    let m = model(seed_camera(), seed_points(), &seed_g_cd0());
    let free = seed_path();
    let p = NavigationPlanner::new(m, seed_g_cdf(), seed_g_cd0(), NavigationSettings::default())
        .unwrap()
        .with_speed_bound(Some(seed_bounds(true)));
    let slow = plan_path_from(p, 30.0, 0.002).unwrap();
    // The unscaled path's largest step between samples.
    let spacing = free
        .g_cd
        .windows(2)
        .map(|w| (w[1].translation() - w[0].translation()).norm())
        .fold(0.0, f64::max);
    let mut worst = (0.0_f64, 0.0_f64);
    for g in slow.g_cd.iter().step_by(10) {
        let (dp, dr) = free
            .g_cd
            .iter()
            .map(|h| {
                (
                    (g.translation() - h.translation()).norm(),
                    rotation_error(g, h),
                )
            })
            .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                if b.0 < a.0 {
                    b
                } else {
                    a
                }
            });
        worst = (worst.0.max(dp), worst.1.max(dr));
    }
    eprintln!("spacing {spacing}, worst {worst:?}");
    assert!(worst.0 <= spacing, "{worst:?} vs spacing {spacing}");
    assert!(worst.1 < 1e-2, "{worst:?}");
    let (tf, ts) = (
        free.status.converged.unwrap(),
        slow.status.converged.unwrap(),
    );
    assert!(ts > 1.5 * tf, "{ts} vs {tf}");
    let end = slow.g_cd.last().unwrap();
    assert!((end.translation() - seed_g_cdf().translation()).norm() < 1e-4);
}

/// The no-progress window counts the flow's own time `τ = ∫ s dt`, not wall time: a
/// planner slowed to a small share of the bounds (here 1 %, `s` down to about 2e-3)
/// moves `ϕ` as the unscaled one does per unit of `τ`, so it is not a stall; over a
/// wall-clock window of 0.5 s `ϕ` falls by less than the window's 1e-3 of itself.
#[test]
fn a_slow_time_scaled_planner_is_not_reported_stalled() {
    let mut limits = seed_bounds(false);
    limits.planner_share = 0.01;
    let m = model(seed_camera(), seed_points(), &seed_g_cd0());
    let mut p =
        NavigationPlanner::new(m, seed_g_cdf(), seed_g_cd0(), NavigationSettings::default())
            .unwrap()
            .with_speed_bound(Some(limits));
    let (mut slowest_window, mut phi0, mut t0) = (f64::INFINITY, p.status().phi, 0.0);
    for k in 1..=30_000 {
        p.advance(0.002);
        let st = p.status();
        assert!(st.stalled.is_none(), "{k}: {st:?}");
        if st.t - t0 >= 0.5 - 1e-9 {
            slowest_window = slowest_window.min((phi0 - st.phi) / phi0);
            (phi0, t0) = (st.phi, st.t);
        }
    }
    let st = p.status();
    assert!(st.time_scale_min.unwrap() < 5e-3, "{st:?}");
    // The wall-clock test would have fired: some 0.5 s window lost less than 1e-3 of ϕ.
    assert!(slowest_window < 1e-3, "{slowest_window}");
    assert!(
        st.phi_monotone && st.always_in_view && st.fault.is_none(),
        "{st:?}"
    );
}
