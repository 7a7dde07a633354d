//! Timing entry points for `visrhc bench`: the loops run in Rust, Python only reads
//! the distributions.

use numpy::IntoPyArray;
use pyo3::prelude::*;

use visrhc_core::bench;

use crate::args::{add_functions, Vector};
use crate::{guard, sim_options, PyScenario, ScenarioError};

fn scenario_err(e: visrhc_core::error::FieldError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// The samples of a timing loop `f` of the core, run without the GIL (a panic caught as
/// an error of `what`).
fn timed<'py>(
    py: Python<'py>,
    what: &'static str,
    f: impl FnOnce() -> Result<Vec<f64>, visrhc_core::error::FieldError> + Send,
) -> PyResult<Vector<'py>> {
    let v = guard(what, || py.detach(|| f().map_err(scenario_err)))?;
    Ok(v.into_pyarray(py))
}

/// Microseconds of each receding horizon update replayed `passes` times over the
/// error states of the scenario's RHC loop with constant desired motion.
#[pyfunction]
#[pyo3(signature = (scenario, passes=5))]
fn bench_rhc_updates<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    passes: usize,
) -> PyResult<Vector<'py>> {
    let s = &scenario.inner;
    timed(py, "bench_rhc_updates", || {
        bench::time_rhc_updates(s, &bench::rhc_benchmark_states(s)?, passes)
    })
}

/// Microseconds of each VPC update replayed `passes` times over the samples of the
/// scenario's VPC loop with constant desired motion.
#[pyfunction]
#[pyo3(signature = (scenario, passes=5))]
fn bench_vpc_updates<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    passes: usize,
) -> PyResult<Vector<'py>> {
    let s = &scenario.inner;
    timed(py, "bench_vpc_updates", || {
        bench::time_vpc_updates(s, &bench::vpc_benchmark_states(s)?, passes)
    })
}

/// [`bench_rhc_updates`] for the bounded RHC (`[limits]`) on the states of the same
/// loop; `None` when the scenario has no `[limits]` table.
#[pyfunction]
#[pyo3(signature = (scenario, passes=5))]
fn bench_bounded_rhc_updates<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    passes: usize,
) -> PyResult<Option<Vector<'py>>> {
    let s = &scenario.inner;
    if s.limits.is_none() {
        return Ok(None);
    }
    timed(py, "bench_bounded_rhc_updates", || {
        bench::time_bounded_rhc_updates(s, &bench::rhc_benchmark_states(s)?, passes)
    })
    .map(Some)
}

/// Seconds of each of `repeats` whole simulations.
#[pyfunction]
#[pyo3(signature = (scenario, controller=None, desired=None, repeats=5))]
fn bench_simulations<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    controller: Option<&str>,
    desired: Option<&str>,
    repeats: usize,
) -> PyResult<Vector<'py>> {
    let opts = sim_options(controller, desired)?;
    let s = &scenario.inner;
    timed(py, "bench_simulations", || {
        bench::time_simulations(s, opts, repeats)
    })
}

/// Microseconds of each of `steps` navigation-planner steps.
#[pyfunction]
#[pyo3(signature = (scenario, steps=3000))]
fn bench_planner_steps<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    steps: usize,
) -> PyResult<Vector<'py>> {
    let s = &scenario.inner;
    timed(py, "bench_planner_steps", || {
        bench::time_planner_steps(s, steps)
    })
}

/// `(t, z)` arrays of a replayed loop.
type TimedStates<'py> = (Vector<'py>, Bound<'py, numpy::PyArray2<f64>>);

/// The states the update benchmark replays: `(t (n,), z (n, 12))`, `z` the prediction
/// state of each sample of the scenario's RHC loop with constant desired motion.
#[pyfunction]
fn rhc_benchmark_states<'py>(py: Python<'py>, scenario: &PyScenario) -> PyResult<TimedStates<'py>> {
    let s = &scenario.inner;
    let states = guard("rhc_benchmark_states", || {
        py.detach(|| bench::rhc_benchmark_states(s).map_err(scenario_err))
    })?;
    let t: Vec<f64> = states.iter().map(|(t, _)| *t).collect();
    let z: Vec<f64> = states
        .iter()
        .flat_map(|(_, e)| {
            let z = visrhc_core::control::rhc_problem::prediction_state(e);
            (0..12).map(move |k| z[k])
        })
        .collect();
    Ok((t.into_pyarray(py), crate::mat_out(py, z, states.len(), 12)?))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(
        m,
        rhc_benchmark_states,
        bench_bounded_rhc_updates,
        bench_rhc_updates,
        bench_vpc_updates,
        bench_simulations,
        bench_planner_steps
    )
}
