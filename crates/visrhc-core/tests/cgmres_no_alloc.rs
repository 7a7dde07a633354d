//! `Cgmres::update`, `RhcController::update` and the whole servo loop step allocate
//! nothing on the heap: a counting global allocator (this test binary only, counting
//! per thread) sees zero allocations across many updates, fallbacks and re-initializes included.

use nalgebra::Vector3;
use visrhc_core::control::rhc::{RhcController, RhcSettings};
use visrhc_core::control::rhc_problem::{prediction_state, RhcProblem};
use visrhc_core::control::CostWeights;
use visrhc_core::error_system::ErrorState;
use visrhc_core::lie::{Pose, Twist};
use visrhc_core::solver::cgmres::{Cgmres, CgmresSettings, Horizon};

mod common;
use common::allocations;

fn weights() -> CostWeights {
    CostWeights::uniform(10.0, 1.0, 6.5)
}

fn seed_state() -> (Pose, Pose) {
    let g_co = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    let g_cdf = Pose::from_parts(
        Vector3::new(-0.23, -0.3, -1.35),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    (
        g_cdf.inverse().compose(&g_co),
        Pose::from_parts(
            Vector3::new(0.01, -0.02, 0.03),
            Vector3::new(0.1, 0.0, -0.1),
        ),
    )
}

fn step(g: &Pose, u: &[f64], dt: f64) -> Pose {
    Pose::exp(&(Twist::from_column_slice(u) * -dt)).compose(g)
}

// One test function only: the counter is global to the binary.
#[test]
fn updates_allocate_nothing() {
    let dt = 0.002;
    // The generic solver. Its constructor does allocate (the counter works).
    let a0 = allocations();
    let mut solver = Cgmres::new(RhcProblem::new(weights()), CgmresSettings::default()).unwrap();
    assert!(allocations() > a0, "the counting allocator saw nothing");
    let (mut g_ec, mut g_ee) = seed_state();
    solver.init(0.0, &prediction_state(&ErrorState::from_poses(g_ec, g_ee)));
    let before = allocations();
    let mut iterations = 0;
    for k in 0..500 {
        let z = prediction_state(&ErrorState::from_poses(g_ec, g_ee));
        let rep = solver.update(k as f64 * dt, &z);
        iterations += rep.gmres_iterations;
        let u = solver.first_input();
        g_ec = step(&g_ec, &u.as_slice()[..6], dt);
        g_ee = step(&g_ee, &u.as_slice()[6..], dt);
    }
    let solver_allocs = allocations() - before;

    // The controller, including the fallback and re-initialization paths (Newton init on).
    let d = RhcSettings::default();
    let settings = RhcSettings {
        newton_init: true,
        solver: CgmresSettings {
            horizon: Horizon {
                alpha: 0.0,
                ..d.solver.horizon
            },
            sampling_period: dt,
            ..d.solver
        },
        ..d
    };
    let mut ctrl = RhcController::new(settings, weights()).unwrap();
    let (mut g_ec, mut g_ee) = seed_state();
    ctrl.init(0.0, &ErrorState::from_poses(g_ec, g_ee));
    let before = allocations();
    let mut fallbacks = 0;
    for k in 0..500 {
        let mut s = ErrorState::from_poses(g_ec, g_ee);
        if k == 100 {
            s.x[0] = f64::NAN;
            s.g_ec = Pose::from_parts(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        }
        let st = ctrl.update(k as f64 * dt, &s);
        fallbacks += st.fallback as usize;
        if k != 100 {
            g_ec = step(&g_ec, &st.u.as_slice()[..6], dt);
            g_ee = step(&g_ee, &st.u.as_slice()[6..], dt);
        }
    }
    let ctrl_allocs = allocations() - before;
    assert!(iterations > 0);
    assert_eq!(fallbacks, 1);
    assert_eq!(solver_allocs, 0, "Cgmres::update allocated");
    assert_eq!(ctrl_allocs, 0, "RhcController::update allocated");
}

/// The whole control sample of the paper's Fig. 3 — observer, navigation planner, error
/// system, receding horizon controller, camera command — and its advance allocate
/// nothing either, once built. The plant here is the exact ZOH solution of eq. 2.
#[test]
fn servo_loop_steps_allocate_nothing() {
    use nalgebra::Vector2;
    use visrhc_core::diagram::{servo_loop, Choices};
    use visrhc_core::scenario::DesiredKind;
    use visrhc_core::scenario::{ControllerKind, Scenario};

    let seed = Scenario::from_toml_str(include_str!("../../../scenarios/seed.toml")).unwrap();
    // With `[limits]`: the bounded RHC (its zero-horizon Newton, re-expression of the
    // plan, fallbacks) and the saturation of the other laws.
    let bounded =
        Scenario::from_toml_str(include_str!("../../../scenarios/seed_bounded.toml")).unwrap();
    for (s, desired) in [
        (&seed, DesiredKind::Navigation),
        (&seed, DesiredKind::Constant),
        (&bounded, DesiredKind::Constant),
        (&bounded, DesiredKind::Navigation),
    ] {
        for &controller in ControllerKind::ALL {
            let opts = Choices {
                controller: Some(controller),
                desired: Some(desired),
            };
            let mut servo = servo_loop(s, opts).unwrap();
            let mut f = vec![Vector2::zeros(); s.num_points()];
            let mut g_co = s.g_co0;
            let dt = s.spec.simulation.period;
            let before = allocations();
            for k in 0..1500 {
                s.features.project_into(&g_co, &mut f).unwrap();
                let v_wc = servo.step(k as f64 * dt, &f).unwrap().v_wc;
                servo.advance(dt).unwrap();
                g_co = Pose::exp(&(v_wc * -dt)).compose(&g_co);
                g_co.renormalize();
            }
            assert_eq!(allocations(), before, "{controller:?} / {desired:?}");
        }
    }
}

/// The VPC's update (visual predictive control) allocates nothing: its own
/// C/GMRES on the 12-state point model, with the fallback and the Newton re-initialization.
#[test]
fn vpc_updates_allocate_nothing() {
    use visrhc_core::camera::{Camera, FeatureModel};
    use visrhc_core::control::vpc::{VpcController, VpcSettings};

    let model = FeatureModel {
        camera: Camera::new(0.008, (-0.0023, 0.0023), (-0.0026, 0.0026)),
        points: vec![
            Vector3::new(0.1, 0.1, -0.1),
            Vector3::new(-0.1, 0.1, 0.0),
            Vector3::new(-0.1, -0.1, 0.0),
            Vector3::new(0.1, -0.1, 0.0),
        ],
        depth_sign: -1.0,
    };
    let g_cdf = Pose::from_parts(
        Vector3::new(-0.23, -0.3, -1.35),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    for newton_init in [false, true] {
        let mut settings = VpcSettings::default();
        settings.guard.newton_init = newton_init;
        let mut ctrl = VpcController::new(settings, &model).unwrap();
        let mut g = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
        let dt = 0.002;
        let before = allocations();
        let mut fallbacks = 0;
        for k in 0..500 {
            let t = k as f64 * dt;
            let step = if k == 100 {
                let mut x = ctrl.state_of(&g);
                x[5] = f64::NAN;
                ctrl.update_state(t, &x)
            } else {
                ctrl.update(t, &g, &g_cdf).unwrap()
            };
            fallbacks += step.fallback as usize;
            if k != 100 {
                g = Pose::exp(&(step.v_wc * -dt)).compose(&g);
            }
        }
        assert_eq!(allocations(), before, "VpcController::update allocated");
        assert_eq!(fallbacks, 1);
    }
}
