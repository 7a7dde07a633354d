//! Closed-loop properties of the simulator with the passivity-based law (eq. 15).

mod fixtures;

use visrhc_core::diagram::{simulate, Choices, Record, SimulateOptions};
use visrhc_core::scenario::DesiredKind;
use visrhc_core::scenario::{ControllerKind, Scenario};
use visrhc_core::sim::{Metrics, RunStatus, SimResult};

const SEED: &str = include_str!("../../../scenarios/seed.toml");

fn seed_with(replacements: &[(&str, &str)]) -> Scenario {
    Scenario::from_toml_str(&fixtures::edited(SEED, "seed.toml", replacements)).unwrap()
}

const PASSIVITY: Choices = Choices {
    controller: Some(ControllerKind::Passivity),
    desired: Some(DesiredKind::Constant),
};

/// The seed under the passivity law with `replacements`.
fn passivity_run(replacements: &[(&str, &str)]) -> SimResult {
    simulate(&seed_with(replacements), PASSIVITY).unwrap()
}

/// The seed under the passivity law from the initial estimate `ḡ_co(0)` given by
/// `position` and `rotation_vector` (the true pose stays the seed's).
fn run_from_estimate(position: &str, rotation_vector: &str) -> SimResult {
    let estimate = format!(
        "require_in_view = true\nestimate_position = {position}\nestimate_rotation_vector = {rotation_vector}"
    );
    passivity_run(&[("require_in_view = true", &estimate)])
}

/// The seed under the passivity law with the target moving at the constant body
/// velocity `twist` (eq. 2).
fn run_with_target_twist(twist: &str) -> SimResult {
    let motion = format!("[target.motion]\nkind = \"constant\"\ntwist = {twist}\n\n[simulation]");
    passivity_run(&[("[simulation]", &motion)])
}

/// The seed under the passivity law with image noise of 1e-6 m seeded by `seed`.
fn noisy_run(seed: u64) -> SimResult {
    let seed = format!("seed = {seed}");
    passivity_run(&[
        ("image_noise_std = 0.0", "image_noise_std = 1e-6"),
        ("seed = 0", &seed),
    ])
}

/// The run ended `ok` at the goal (to 1e-6 m and rad) with every rotation orthonormal
/// to 1e-12.
fn assert_converged_cleanly(m: &Metrics) {
    assert_eq!(m.status, RunStatus::Ok, "{}", m.status_detail);
    let (p, r) = (m.final_position_error_m, m.final_rotation_error_rad);
    assert!(p < 1e-6 && r < 1e-6, "final errors {p} m, {r} rad");
    assert!(
        m.max_orthonormality_error < 1e-12,
        "{}",
        m.max_orthonormality_error
    );
}

#[test]
fn passivity_run_of_the_seed_scenario_converges() {
    let r = passivity_run(&[]);
    assert_converged_cleanly(&r.metrics);
    assert!(r.metrics.convergence_time_s.is_some());
    assert_eq!(r.log.len(), 3001);
}

/// `V` (logged) never rises by more than the share `rel` of itself (plus 1e-15) from one
/// sample to the next.
fn never_rises(v: &[f64], rel: f64) {
    for k in 1..v.len() {
        assert!(
            v[k] <= v[k - 1] * (1.0 + rel) + 1e-15,
            "V rose at k = {k}: {} -> {}",
            v[k - 1],
            v[k]
        );
    }
}

/// Eq. 16: with V_wo = 0, V̇ = −xᵀKx ≤ 0. The sampled loop holds u over δ, so V may
/// only rise by the discretization error, O(δ²) per step relative to V.
#[test]
fn energy_never_rises_under_the_passivity_law() {
    let r = passivity_run(&[]);
    let v = &r.log.column("V").unwrap();
    never_rises(v, 1e-9);
    assert!(v[v.len() - 1] < 1e-12 * v[0]);
}

#[test]
fn energy_never_rises_with_an_initial_estimation_error() {
    let r = run_from_estimate("[0.15, 0.25, -1.25]", "[0.05, -0.05, 0.2]");
    let v = &r.log.column("V").unwrap();
    assert!(v[0] > 0.01);
    never_rises(v, 1e-6);
}

/// The observer (eqs. 4–8) recovers g_co from an initial estimation error while the
/// camera moves under the controller.
#[test]
fn observer_converges_with_the_camera_moving() {
    let r = run_from_estimate("[0.25, 0.15, -1.2]", "[0.1, 0.0, -0.1]");
    assert!(r.metrics.final_estimation_position_error_m < 1e-8);
    assert!(r.metrics.final_estimation_rotation_error_rad < 1e-8);
    // The camera did move a lot meanwhile.
    let v0: f64 = r.log.column("V_wc").unwrap()[..6]
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    assert!(v0 > 0.1);
}

/// The observer also tracks a target moving with a constant velocity unknown to it:
/// the estimation error settles to a small bias, never diverging.
#[test]
fn moving_target_is_tracked_with_bounded_error() {
    let r = run_with_target_twist("[0.002, 0.0, 0.0, 0.0, 0.0, 0.0]");
    assert_eq!(r.metrics.status, RunStatus::Ok);
    // Steady-state lag of a type-0 loop: |V_wo| / gain, about 0.002 / 3.25.
    assert!(r.metrics.final_position_error_m < 0.002);
    assert!(r.metrics.final_position_error_m > 1e-5);
}

#[test]
fn a_point_driven_through_the_image_plane_stops_the_run_with_metrics_so_far() {
    // The target is thrown at the camera at 100 m/s, far faster than the loop can back
    // away: a feature crosses the image plane within 0.1 s.
    let r = run_with_target_twist("[0.0, 0.0, 100.0, 0.0, 0.0, 0.0]");
    let m = &r.metrics;
    assert_eq!(
        m.status,
        RunStatus::ImagePlane,
        "{} {:?}",
        m.status_detail,
        m.depth_range_m
    );
    assert!(
        m.status_detail.contains("image plane"),
        "{}",
        m.status_detail
    );
    assert!(m.simulated_time_s > 0.0 && m.simulated_time_s < 0.1);
    assert!(
        !r.log.is_empty()
            && r.log
                .column("t")
                .unwrap()
                .iter()
                .all(|t| *t <= m.simulated_time_s)
    );
    assert!(m.integrated_cost.is_finite() && m.fov_violation_fraction.is_finite());
    assert!(m.convergence_time_s.is_none());
}

#[test]
fn same_scenario_and_seed_give_identical_results() {
    let (a, b) = (noisy_run(42), noisy_run(42));
    assert_eq!(a.log.column("f").unwrap(), b.log.column("f").unwrap());
    assert_eq!(a.log.column("g_co").unwrap(), b.log.column("g_co").unwrap());
    assert_eq!(a.log.column("u").unwrap(), b.log.column("u").unwrap());
    assert_eq!(a.metrics.integrated_cost, b.metrics.integrated_cost);
    let c = noisy_run(43);
    assert_ne!(a.log.column("f").unwrap(), c.log.column("f").unwrap());
}

#[test]
fn log_every_keeps_every_kth_sample_and_the_last() {
    let r = passivity_run(&[("log_every = 1", "log_every = 7")]);
    assert_eq!(r.log.len(), 3000 / 7 + 2);
    assert!((r.log.column("t").unwrap()[1] - 0.014).abs() < 1e-12);
    assert!((r.log.column("t").unwrap().last().unwrap() - 6.0).abs() < 1e-12);
}

/// A run that keeps its metrics only (what a study keeps) reports the same metrics,
/// byte for byte in `metrics.json`, as the logged run, with an empty log: for the RHC
/// with the planner (the solver's timings are wall-clock and not compared) and for a
/// run that faults mid-way.
#[test]
fn a_metrics_only_run_reports_the_logged_runs_metrics() {
    let json = |r: &SimResult| serde_json::to_string(&r.metrics).unwrap();
    let rhc = Choices {
        controller: Some(ControllerKind::Rhc),
        desired: Some(DesiredKind::Navigation),
    };
    let thrown = seed_with(&[(
        "[simulation]",
        "[target.motion]\nkind = \"constant\"\ntwist = [0.0, 0.0, 100.0, 0.0, 0.0, 0.0]\n\n[simulation]",
    )]);
    let cases = [
        (seed_with(&[]), rhc, RunStatus::Ok),
        (thrown, PASSIVITY, RunStatus::ImagePlane),
    ];
    for (s, c, status) in cases {
        let metrics_only = SimulateOptions {
            record: Record::MetricsOnly,
            ..c.into()
        };
        let (logged, bare) = (
            simulate(&s, c).unwrap(),
            simulate(&s, metrics_only).unwrap(),
        );
        assert_eq!(bare.metrics.status, status);
        assert!(!logged.log.is_empty());
        assert!(bare.log.is_empty() && bare.log.column("t").unwrap().is_empty());
        assert_eq!(json(&logged), json(&bare));
        assert_eq!(logged.timings.is_some(), bare.timings.is_some());
    }
}

/// Soak: one simulated hour (1.8 million steps) of the seed loop with the
/// passivity law and the planner, logging every 100th sample: the log stays bounded
/// (18 001 rows), the rotations orthonormal to 1e-12, nothing NaN. Over the 30 s a
/// test may take in `cargo test`, so `make soak` / `make fuzz` run it.
#[test]
#[ignore = "one simulated hour: run by make soak"]
fn soak_one_simulated_hour() {
    let mut s = Scenario::from_toml_str(SEED).unwrap();
    s.spec.simulation.duration = 3600.0;
    s.spec.simulation.log_every = 100;
    let s = Scenario::from_spec(s.spec).unwrap();
    let r = simulate(&s, PASSIVITY).unwrap();
    assert_converged_cleanly(&r.metrics);
    assert_eq!(r.log.len(), 3600 * 500 / 100 + 1);
    let bytes = r.log.len() * visrhc_core::sim::log::row_bytes(s.num_points(), 0);
    assert!(bytes < 20 * 1024 * 1024, "log of {bytes} bytes");
    // The channels a free camera under the passivity law fills (the arm's, the solver's
    // and the planner's are NaN by definition there).
    for name in [
        "t", "f", "f_bar", "g_co", "g_co_est", "g_cd", "x", "u", "V_wc", "V",
    ] {
        let col = r.log.column(name).unwrap();
        assert!(col.iter().all(|v| !v.is_nan()), "{name}");
    }
}
