//! A [`ServoLoop`] driven from the user's own loop, as on a robot: every control period
//! the user measures the features, asks the loop for the camera velocity `V_wc`
//! (eq. 28), applies it, and lets the loop move its estimate over the period.
//!
//! Here the "robot" is the user's own kinematic camera, `g_co ← exp(−V_wc^ δ) g_co`
//! (a static target), and the "camera" is the crate's pinhole model (eq. 3), so the
//! example runs anywhere. `cargo run --release -p visrhc-core --example servo_loop`;
//! exits 1 unless the camera reaches the desired pose.

use visrhc_core::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = Scenario::seed();
    // The scenario's controller and planner, without its simulated plant.
    let mut servo = servo_loop(&scenario, Choices::default())?;
    let dt = scenario.spec.simulation.period;
    let steps = scenario.num_steps();
    let model = &scenario.features;
    let mut g_co = scenario.g_co0; // the true pose, known to the user's plant only
    let mut image = vec![Vector2::zeros(); model.len()];
    for k in 0..steps {
        let t = k as f64 * dt;
        model.project_into(&g_co, &mut image)?; // "grab a frame"
        let v_wc = servo.step(t, &image)?.v_wc;
        g_co = Pose::exp(&(v_wc * -dt)).compose(&g_co); // "send the command"
        servo.advance(dt)?;
        if k % (steps / 5) == 0 {
            println!("t = {t:5.2} s   |V_wc| = {:.3e}", v_wc.norm());
        }
    }
    let g_ec = scenario.g_cdf.inverse().compose(&g_co);
    let position_error = g_ec.translation().norm();
    let rotation_error = g_ec.log().fixed_rows::<3>(3).norm();
    println!(
        "final position error {position_error:.3e} m, rotation error {rotation_error:.3e} rad"
    );
    if position_error > 1e-2 || rotation_error > 1e-2 {
        std::process::exit(1);
    }
    Ok(())
}
