//! Many closed-loop runs of Fig. 3 in one call: a study's chunk crosses the
//! Python boundary once, with the GIL released for the whole chunk.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use visrhc_core::diagram;

use crate::{guard, sim_options, to_python, PyScenario, ScenarioError};

/// Runs every scenario of `scenarios` with the same `controller` and `desired` motion,
/// in order, and returns one `{"metrics": dict, "timings": dict | None}` per scenario
/// (no log is kept, [`diagram::Record::MetricsOnly`]: a study keeps the figures, not the
/// trajectories).
/// The GIL is released while the runs go; the first scenario that cannot run raises
/// `ScenarioError` naming its index.
#[pyfunction]
#[pyo3(signature = (scenarios, controller=None, desired=None))]
fn simulate_batch<'py>(
    py: Python<'py>,
    scenarios: Vec<PyRef<'py, PyScenario>>,
    controller: Option<&str>,
    desired: Option<&str>,
) -> PyResult<Bound<'py, PyList>> {
    let opts = sim_options(controller, desired)?;
    let inner: Vec<&visrhc_core::scenario::Scenario> = scenarios.iter().map(|s| &s.inner).collect();
    let results = guard("simulate_batch", || {
        py.detach(|| {
            inner
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    let options = diagram::SimulateOptions {
                        record: diagram::Record::MetricsOnly,
                        ..opts.into()
                    };
                    diagram::simulate(s, options).map_err(|e| e.within(&format!("scenarios[{i}]")))
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .map_err(ScenarioError::new_err)
    })?;
    let out = PyList::empty(py);
    for r in &results {
        let d = PyDict::new(py);
        d.set_item("metrics", to_python(py, &r.metrics)?)?;
        d.set_item("timings", to_python(py, &r.timings)?)?;
        out.append(d)?;
    }
    Ok(out)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    Ok(())
}
