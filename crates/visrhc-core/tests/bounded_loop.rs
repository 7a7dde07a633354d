//! Closed loop with bounds on the camera command (`[limits]`): the
//! bounded receding horizon problem against the naive saturation of the unconstrained
//! command, on `scenarios/seed_bounded.toml` (the seed's previous method, and the
//! navigation planner time-scaled to the bounds).

mod fixtures;

use visrhc_core::diagram::{simulate, Choices};
use visrhc_core::scenario::{ControllerKind, DesiredKind, Scenario};
use visrhc_core::sim::metrics::LimitsMetrics;
use visrhc_core::sim::{Metrics, RunStatus};

const BOUNDED: &str = include_str!("../../../scenarios/seed_bounded.toml");

/// `seed_bounded.toml` with `limits.mode = mode` and the `edits`, run under
/// `controller` with the `desired` motion: the checked scenario and the run's metrics.
fn run_bounded(
    mode: &str,
    edits: &[(&str, &str)],
    controller: ControllerKind,
    desired: DesiredKind,
) -> (Scenario, Metrics) {
    let mode = format!("\nmode = \"{mode}\"");
    let mut all = vec![("\nmode = \"bounded\"", mode.as_str())];
    all.extend_from_slice(edits);
    let text = fixtures::edited(BOUNDED, "seed_bounded.toml", &all);
    let s = Scenario::from_toml_str(&text).unwrap();
    let choices = Choices {
        controller: Some(controller),
        desired: Some(desired),
    };
    let metrics = simulate(&s, choices).unwrap().metrics;
    (s, metrics)
}

fn run(mode: &str, controller: ControllerKind) -> Metrics {
    run_bounded(mode, &[], controller, DesiredKind::Constant).1
}

/// The bounded run `lb` keeps its command inside the bounds, which are active (its
/// ratio just below 1), so the loop's saturation never acts; the saturated run `ls`
/// breaks them more than `broken` times over.
fn kept_and_broken(lb: &LimitsMetrics, ls: &LimitsMetrics, broken: f64) {
    assert!(lb.max_command_ratio < 1.0, "{}", lb.max_command_ratio);
    assert!(
        lb.max_command_ratio > 0.99,
        "the bounds are active: {}",
        lb.max_command_ratio
    );
    assert_eq!(lb.saturated_fraction, 0.0);
    assert!(ls.max_command_ratio > broken, "{}", ls.max_command_ratio);
}

/// The bounded RHC's own command never breaks a bound (the loop's saturation never
/// acts), it converges without a single fallback, and it beats the saturated
/// unconstrained command on ∫ cost, convergence time and field-of-view margin — the
/// saturated one leaves the field of view on the way.
#[test]
fn bounded_rhc_keeps_the_bounds_and_beats_saturation() {
    let b = run("bounded", ControllerKind::Rhc);
    let s = run("saturate", ControllerKind::Rhc);
    for m in [&b, &s] {
        assert_eq!(m.status, RunStatus::Ok, "{}", m.status_detail);
    }
    let (lb, ls) = (b.limits.as_ref().unwrap(), s.limits.as_ref().unwrap());
    assert_eq!((lb.enforced_by, ls.enforced_by), ("problem", "saturation"));
    kept_and_broken(lb, ls, 5.0);
    assert_eq!(b.solver.as_ref().unwrap().fallbacks, 0);
    assert!(
        b.integrated_cost < 0.8 * s.integrated_cost,
        "{} vs {}",
        b.integrated_cost,
        s.integrated_cost
    );
    assert!(b.convergence_time_s.unwrap() < s.convergence_time_s.unwrap());
    assert!(b.min_fov_margin > 0.0 && b.fov_violation_fraction == 0.0);
    assert!(s.min_fov_margin < 0.0 && s.fov_violation_fraction > 0.0);
    // Lemma 1's terminal law breaks the bounds from the start (its ‖u_k(0)‖ ≈ 3.9).
    for l in [lb, ls] {
        assert_eq!(l.terminal_law_first_outside_time_s, Some(0.0));
        assert!(l.terminal_law_outside_bounds_fraction > 0.1);
        assert!(
            l.terminal_law_outside_bounds_fraction < 0.5,
            "it re-enters near the goal"
        );
    }
}

/// The other controllers get the same bounds by saturation: their applied commands
/// respect them (the metrics count the samples the cap acted on).
#[test]
fn other_controllers_are_saturated_to_the_same_bounds() {
    for c in [
        ControllerKind::Passivity,
        ControllerKind::Ibvs,
        ControllerKind::Pbvs,
    ] {
        let m = run("bounded", c);
        let l = m.limits.as_ref().unwrap();
        assert_eq!(l.enforced_by, "saturation", "{c:?}");
        assert!(
            l.saturated_fraction > 0.0,
            "{c:?}: the bounds must be active"
        );
        assert!(l.max_command_ratio > 1.0, "{c:?}");
    }
}

/// `seed_bounded.toml` with norm bounds instead of the box: `‖v‖ ≤ 0.4`, `‖ω‖ ≤ 1.2`.
fn run_norm(mode: &str, axes_too: bool) -> Metrics {
    let bounds = if axes_too {
        "v_max = 0.3\nw_max = 1.0\nv_norm_max = 0.4\nw_norm_max = 1.2"
    } else {
        "v_norm_max = 0.4\nw_norm_max = 1.2"
    };
    let edits = [("v_max = 0.3\nw_max = 1.0", bounds)];
    let (s, metrics) = run_bounded(mode, &edits, ControllerKind::Rhc, DesiredKind::Constant);
    assert_eq!(s.limits.unwrap().norm_max, [0.4, 1.2]);
    metrics
}

/// Norm bounds in the problem: the closed loop's command never leaves the balls (its
/// ratio stays below 1 at every sample, so the loop's cap never acts), with or without
/// the box alongside; the saturated unconstrained command breaks them many times over.
#[test]
fn bounded_rhc_keeps_norm_bounds() {
    for axes_too in [false, true] {
        let b = run_norm("bounded", axes_too);
        let s = run_norm("saturate", axes_too);
        assert_eq!(b.status, RunStatus::Ok, "{}", b.status_detail);
        let (lb, ls) = (b.limits.as_ref().unwrap(), s.limits.as_ref().unwrap());
        kept_and_broken(lb, ls, 3.0);
        assert!(ls.saturated_fraction > 0.1);
        assert!(b.convergence_time_s.is_some());
        // The applied command, in both modes, keeps ‖v‖ ≤ 0.4 and ‖ω‖ ≤ 1.2 (the bounded
        // problem by itself; the clipped command by the cap).
        for l in [lb, ls] {
            assert!(l.max_applied_speed_m_s <= 0.4 * (1.0 + 1e-12), "{l:?}");
            assert!(
                l.max_applied_angular_speed_rad_s <= 1.2 * (1.0 + 1e-12),
                "{l:?}"
            );
        }
        assert!(lb.max_applied_speed_m_s > 0.39 || lb.max_applied_angular_speed_rad_s > 1.19);
        assert!(
            b.integrated_cost < s.integrated_cost,
            "{} vs {}",
            b.integrated_cost,
            s.integrated_cost
        );
        eprintln!(
            "axes too {axes_too}: bounded ratio {} fallbacks {} cost {} conv {:?} fov {}; saturate ratio {} cost {} conv {:?} fov {}",
            lb.max_command_ratio,
            b.solver.as_ref().unwrap().fallbacks,
            b.integrated_cost,
            b.convergence_time_s,
            b.min_fov_margin,
            ls.max_command_ratio,
            s.integrated_cost,
            s.convergence_time_s,
            s.min_fov_margin
        );
    }
}

/// `seed_bounded.toml` with the navigation planner, run for 30 s (the planner scaled to
/// half the bounds needs ≈ 26 s where the unscaled one needs 6 s); with `estimated`, the
/// initial estimate of `scenarios/estimation_error.toml` (off by 3 cm and 0.1 rad), so
/// that the controller has an error to correct.
fn run_navigation(mode: &str, estimated: bool) -> Metrics {
    let mut edits = vec![("duration = 6.0", "duration = 30.0")];
    if estimated {
        edits.push((
            "require_in_view = true",
            "require_in_view = true\nestimate_position = [0.22, 0.18, -1.34]\n\
             estimate_rotation_vector = [0.0, 0.06, 0.08]",
        ));
    }
    let (s, metrics) = run_bounded(mode, &edits, ControllerKind::Rhc, DesiredKind::Navigation);
    assert_eq!(s.limits.unwrap().planner_share, 0.5);
    metrics
}

/// The bounded RHC with the navigation planner time-scaled to half of each bound
/// (`planner`, "Time scaling"), from the seed's exact initial estimate and from a wrong
/// one: the controller's own command never breaks a bound (its ratio stays below 1, the
/// loop's saturation never acts), no solver fallback, the camera and the planner's
/// desired image stay in view, `ϕ` never rises, and the loop converges. Clipping the
/// unconstrained command instead breaks the bounds while it corrects the wrong estimate.
#[test]
fn bounded_rhc_with_the_time_scaled_planner_keeps_the_bounds_and_converges() {
    for estimated in [false, true] {
        let b = run_navigation("bounded", estimated);
        assert_eq!(b.status, RunStatus::Ok, "{}", b.status_detail);
        let p = b.planner.as_ref().unwrap();
        assert!(
            p.phi_monotone && p.desired_always_in_view && !p.stalled,
            "{p:?}"
        );
        assert_eq!(p.refused_steps, 0);
        // Ad(g_cd) V_cd unscaled reaches ≈ 4.4 × the bounds: s_min ≈ ½/4.4 (measured 0.115).
        let smin = p.time_scale_min.unwrap();
        assert!(smin > 0.1 && smin < 0.13, "{smin}");
        assert!(b.convergence_time_s.is_some(), "{}", b.status_detail);
        assert!(b.min_fov_margin > 0.0 && b.fov_violation_fraction == 0.0);
        let lb = b.limits.as_ref().unwrap();
        assert!(lb.max_command_ratio < 1.0, "{}", lb.max_command_ratio);
        // The planner's share is used (the ratio reaches ½ on the way).
        assert!(lb.max_command_ratio > 0.5, "{}", lb.max_command_ratio);
        assert_eq!(lb.saturated_fraction, 0.0);
        assert_eq!(b.solver.as_ref().unwrap().fallbacks, 0);
        eprintln!(
            "navigation, estimate off {estimated}: conv {:?} ratio {} cost {} fov {} s_min {smin}",
            b.convergence_time_s, lb.max_command_ratio, b.integrated_cost, b.min_fov_margin
        );
    }
    let s = run_navigation("saturate", true);
    assert_eq!(s.status, RunStatus::Ok, "{}", s.status_detail);
    let ls = s.limits.as_ref().unwrap();
    assert!(
        ls.max_command_ratio > 1.2 && ls.saturated_fraction > 0.0,
        "{ls:?}"
    );
}
