//! A run that ends early reports, as its final figures, the values its log ends with:
//! the metrics read them from the last completed sample, as its log row does. Checked
//! for each status that ends a run early (a fault inside the step, a fault after it, a
//! cancel and an interrupt) and for a complete run, with the log kept at every sample.

use visrhc_core::diagram::{simulate, Choices, SimulateOptions};
use visrhc_core::scenario::Scenario;
use visrhc_core::sim::{Proceed, RunStatus, SimResult};

const UR5E_SEED: &str = include_str!("../../../scenarios/ur5e_seed.toml");

fn ur5e(edits: &[(&str, &str)]) -> Scenario {
    let mut text = UR5E_SEED.to_string();
    for (old, new) in edits {
        assert!(text.contains(old), "{old:?} not in ur5e_seed.toml");
        text = text.replacen(old, new, 1);
    }
    Scenario::from_toml_str(&text).unwrap()
}

/// The planner's final ϕ in the metrics is the log's last `nav_phi`, bit for bit.
fn assert_final_phi_is_the_logs(r: &SimResult, status: RunStatus) {
    assert_eq!(r.metrics.status, status, "{}", r.metrics.status_detail);
    let phi = r.log.column("nav_phi").unwrap();
    let last = *phi.last().expect("the run logged samples");
    let metric = r.metrics.planner.as_ref().unwrap().final_phi;
    assert_eq!(
        metric.to_bits(),
        last.to_bits(),
        "planner.final_phi {metric} vs the log's last nav_phi {last} ({status:?})"
    );
}

#[test]
fn a_fault_inside_the_step_reports_the_last_logged_phi() {
    // The singular threshold stops the run inside a joint step (the planner has already
    // evaluated that sample's ϕ, which no log row carries).
    let s = ur5e(&[(
        "[robot.hand_eye]",
        "[robot.dls]\ndamping_threshold = 0.05\nsingular_threshold = 0.044\n\n[robot.hand_eye]",
    )]);
    assert_final_phi_is_the_logs(
        &simulate(&s, Choices::default()).unwrap(),
        RunStatus::RobotFault,
    );
}

#[test]
fn a_fault_after_the_step_reports_the_last_logged_phi() {
    // Joint 6 passes its limit when the period's motion is applied, after the row.
    let s = ur5e(&[
        (
            "ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]",
            "ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 6.0]",
        ),
        (
            "rotation_vector = [0.0, 0.0, 1.5707963267948966]",
            "rotation_vector = [0.0, 0.0, 1.65]",
        ),
    ]);
    assert_final_phi_is_the_logs(
        &simulate(&s, Choices::default()).unwrap(),
        RunStatus::RobotFault,
    );
}

#[test]
fn a_cancelled_an_interrupted_and_a_complete_run_report_the_last_logged_phi() {
    let s = ur5e(&[]);
    for (answer, status) in [
        (Proceed::Cancel, RunStatus::Cancelled),
        (Proceed::Interrupt, RunStatus::Interrupted),
    ] {
        let mut stop_at_500 = |k: usize, _: usize| {
            if k >= 500 {
                answer
            } else {
                Proceed::Continue
            }
        };
        let options = SimulateOptions {
            progress: Some(&mut stop_at_500),
            ..SimulateOptions::default()
        };
        let r = simulate(&s, options).unwrap();
        assert_final_phi_is_the_logs(&r, status);
    }
    assert_final_phi_is_the_logs(&simulate(&s, Choices::default()).unwrap(), RunStatus::Ok);
}
