//! `plan_path`: the navigation-function planner of a scenario run offline (Sec. V).

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use visrhc_core::diagram;
use visrhc_core::planner::plan_path_from;

use crate::{guard, mat_out, vec_out, PyScenario, ScenarioError};

/// Plans the desired motion `g_cd(t)` of the scenario from `ḡ_co(0)` to `g_cdf`
/// without the controller (eqs. 29–41): returns `{"t", "g_cd" (n,4,4), "V_cd" (n,6),
/// "nav_phi", "margin", "status": {...}}`. `duration` and `dt` default to the scenario's.
#[pyfunction]
#[pyo3(signature = (scenario, duration=None, dt=None))]
fn plan_path<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    duration: Option<f64>,
    dt: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &scenario.inner;
    let duration = duration.unwrap_or(s.spec.simulation.duration);
    let dt = dt.unwrap_or(s.spec.simulation.period);
    let path = guard("plan_path", || {
        py.detach(|| {
            diagram::navigation_planner(s)
                .and_then(|p| plan_path_from(p, duration, dt))
                .map_err(ScenarioError::new_err)
        })
    })?;
    let n = path.t.len();
    let mut g = Vec::with_capacity(16 * n);
    for p in &path.g_cd {
        let m = p.to_matrix();
        for k in 0..16 {
            g.push(m[(k / 4, k % 4)]);
        }
    }
    let v: Vec<f64> = path.v_cd.iter().flat_map(|v| v.iter().copied()).collect();
    let d = PyDict::new(py);
    d.set_item("t", vec_out(py, &path.t))?;
    d.set_item("g_cd", g.into_pyarray(py).reshape([n, 4, 4])?)?;
    d.set_item("V_cd", mat_out(py, v, n, 6)?)?;
    d.set_item("nav_phi", vec_out(py, &path.nav_phi))?;
    d.set_item("margin", vec_out(py, &path.margin))?;
    let st = &path.status;
    let status = PyDict::new(py);
    status.set_item("nav_phi", st.phi)?;
    status.set_item("phi_monotone", st.phi_monotone)?;
    status.set_item("always_in_view", st.always_in_view)?;
    status.set_item("min_margin", st.min_margin)?;
    status.set_item("stalled", st.stalled.is_some())?;
    status.set_item("escapes", st.escapes)?;
    status.set_item("escaping", st.escaping)?;
    status.set_item("held", st.refusing)?;
    status.set_item("stall_time_s", st.stalled.map(|s| s.0))?;
    status.set_item("stall_phi", st.stalled.map(|s| s.1))?;
    status.set_item("converged_time_s", st.converged)?;
    status.set_item(
        "fault",
        st.fault.map(|(t, f)| format!("t = {t:.4} s: {f:?}")),
    )?;
    d.set_item("status", status)?;
    Ok(d)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(plan_path, m)?)
}
