//! Benchmark workloads shared by the criterion benches and `visrhc bench`: the
//! receding horizon update replayed over the error states of a real closed loop, and
//! whole simulations. Timing only; nothing here changes a result.

use std::time::Instant;

use nalgebra::Matrix4;

use crate::control::rhc::RhcController;
use crate::error_system::ErrorState;
use crate::lie::{Pose, Twist};
use crate::scenario::{ControllerKind, Scenario, ScenarioError};
use crate::sim::{simulate, DesiredKind, SimOptions};

fn pose_at(flat: &[f64], k: usize) -> Pose {
    Pose::from_matrix(&Matrix4::from_row_slice(&flat[16 * k..16 * k + 16]))
}

/// The error states `(t, x)` met by the closed loop of `s` under `opts`, rebuilt from
/// its log exactly as the servo loop forms them (eqs. 9–11).
pub fn closed_loop_states(
    s: &Scenario,
    opts: SimOptions,
) -> Result<Vec<(f64, ErrorState)>, ScenarioError> {
    let r = simulate(s, opts)?;
    let log = &r.log;
    Ok((0..log.len())
        .map(|k| {
            let e_e = Twist::from_column_slice(&log.x[12 * k + 6..12 * k + 12]);
            (
                log.t[k],
                ErrorState::new(&pose_at(&log.g_co_est, k), &e_e, &pose_at(&log.g_cd, k)),
            )
        })
        .collect())
}

/// The states the update benchmark replays: the seed's "previous method" loop
/// (RHC, constant desired motion), whose error is far from zero for seconds.
/// (With the planner and an exact initial estimate the error state stays at zero, which
/// would time the trivial case.)
pub fn rhc_benchmark_states(s: &Scenario) -> Result<Vec<(f64, ErrorState)>, ScenarioError> {
    closed_loop_states(
        s,
        SimOptions {
            controller: Some(ControllerKind::Rhc),
            desired: Some(DesiredKind::Constant),
        },
    )
}

/// A controller for the scenario's `[rhc]` table.
pub fn rhc_controller(s: &Scenario) -> Result<RhcController, ScenarioError> {
    let settings = s
        .rhc_settings()
        .ok_or_else(|| ScenarioError::new("rhc", "the benchmark needs an [rhc] table"))?;
    RhcController::new(settings, s.weights, s.spec.simulation.period)
        .map_err(|e| ScenarioError::new(format!("rhc.{}", e.field), e.reason))
}

/// Times every `update` (µs) over `passes` replays of `states`, the solver restarted
/// from the first state at each pass so that the continuation sees the real sequence.
pub fn time_rhc_updates(
    s: &Scenario,
    states: &[(f64, ErrorState)],
    passes: usize,
) -> Result<Vec<f64>, ScenarioError> {
    let mut ctrl = rhc_controller(s)?;
    let mut out = Vec::with_capacity(states.len() * passes);
    let mut sink = 0.0;
    for _ in 0..passes {
        let Some((t0, x0)) = states.first() else {
            break;
        };
        ctrl.init(*t0, x0);
        for (t, x) in states {
            let start = Instant::now();
            let step = ctrl.update(*t, x);
            out.push(start.elapsed().as_secs_f64() * 1e6);
            sink += step.u[0];
        }
    }
    std::hint::black_box(sink);
    Ok(out)
}

/// Wall-clock seconds of `repeats` whole simulations of `s` under `opts`.
pub fn time_simulations(
    s: &Scenario,
    opts: SimOptions,
    repeats: usize,
) -> Result<Vec<f64>, ScenarioError> {
    (0..repeats)
        .map(|_| {
            let start = Instant::now();
            let r = simulate(s, opts)?;
            std::hint::black_box(r.metrics.integrated_cost);
            Ok(start.elapsed().as_secs_f64())
        })
        .collect()
}

/// Times `steps` planner steps (µs each): the desired velocity of eq. 34 and the ZOH
/// move of `g_cd`, with its monitors, from the scenario's initial estimate.
pub fn time_planner_steps(s: &Scenario, steps: usize) -> Result<Vec<f64>, ScenarioError> {
    let mut p = crate::planner::NavigationPlanner::new(
        s.camera,
        s.points.clone(),
        s.g_cdf,
        s.g_co0_estimate,
        s.navigation_settings(),
    )
    .map_err(|e| ScenarioError::new(e.field, e.message))?;
    let dt = s.spec.simulation.period;
    let mut out = Vec::with_capacity(steps);
    let mut sink = 0.0;
    for _ in 0..steps {
        let start = Instant::now();
        p.advance(dt);
        let (_, v) = p.current();
        out.push(start.elapsed().as_secs_f64() * 1e6);
        sink += v[0];
    }
    std::hint::black_box(sink);
    Ok(out)
}
