//! The paper's scenario (Sec. VI) in simulation, printing its metrics.
//!
//! `cargo run --release -p visrhc-core --example seed`; exits 1 unless the run ends `ok`.

use visrhc_core::prelude::*;

fn main() -> Result<(), FieldError> {
    let scenario = Scenario::seed();
    let run = simulate(&scenario, Choices::default())?;
    let m = &run.metrics;
    println!("status                       {:?}", m.status);
    println!(
        "controller / desired motion  {} / {}",
        m.controller, m.desired_motion
    );
    println!(
        "simulated time               {} s ({} steps)",
        m.simulated_time_s, m.steps
    );
    println!(
        "final position error         {:.3e} m",
        m.final_position_error_m
    );
    println!(
        "final rotation error         {:.3e} rad",
        m.final_rotation_error_rad
    );
    println!(
        "final estimation error       {:.3e} m, {:.3e} rad",
        m.final_estimation_position_error_m, m.final_estimation_rotation_error_rad
    );
    println!("convergence time             {:?} s", m.convergence_time_s);
    println!("min field-of-view margin     {:.4}", m.min_fov_margin);
    println!("integrated cost              {:.6}", m.integrated_cost);
    if m.status != RunStatus::Ok {
        std::process::exit(1);
    }
    Ok(())
}
