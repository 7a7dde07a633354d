//! The exceptions the binding raises: the classes of `visrhc.errors`, so that one class
//! object is raised whether a user reaches it through `visrhc` or the binding.
//!
//! The classes are written in Python (they need two bases — `ScenarioError` is both a
//! `VisrhcError` and a `ValueError` — and `.path` / `.reason` attributes, which
//! `create_exception!` offers neither of); the module imports them once at load and
//! raises them from then on.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

use visrhc_core::field_error::FieldError;

static SCENARIO: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static ROBOT_FAULT: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static SERVO_FAULT: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The error of `cell` with constructor arguments `args`; the builtin `fallback` while
/// the module is not loaded (it always is when Python calls into it).
fn raise<A>(cell: &'static PyOnceLock<Py<PyType>>, args: A, fallback: fn(A) -> PyErr) -> PyErr
where
    A: pyo3::PyErrArguments + Send + Sync + 'static,
{
    Python::attach(|py| match cell.get(py) {
        Some(ty) => PyErr::from_type(ty.bind(py).clone(), args),
        None => fallback(args),
    })
}

/// `ScenarioError`: a scenario field that cannot be used, with `.path` and `.reason`.
pub(crate) struct ScenarioError;

impl ScenarioError {
    pub(crate) fn new_err(e: FieldError) -> PyErr {
        let msg = e.to_string();
        raise(&SCENARIO, (msg, e.path, e.reason), |(m, _, _)| {
            PyValueError::new_err(m)
        })
    }
}

/// `RobotFaultError`: the arm cannot carry out the command.
pub(crate) struct RobotFaultError;

impl RobotFaultError {
    pub(crate) fn new_err(msg: String) -> PyErr {
        raise(&ROBOT_FAULT, (msg,), |(m,)| PyRuntimeError::new_err(m))
    }
}

/// `ServoFaultError`: the servo loop cannot produce a command.
pub(crate) struct ServoFaultError;

impl ServoFaultError {
    pub(crate) fn new_err(msg: String) -> PyErr {
        raise(&SERVO_FAULT, (msg,), |(m,)| PyRuntimeError::new_err(m))
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let errors = py.import("visrhc.errors")?;
    for (name, cell) in [
        ("ScenarioError", &SCENARIO),
        ("RobotFaultError", &ROBOT_FAULT),
        ("ServoFaultError", &SERVO_FAULT),
    ] {
        let ty = errors.getattr(name)?.cast_into::<PyType>()?;
        let _ = cell.set(py, ty.clone().unbind());
        m.add(name, ty)?;
    }
    m.add("VisrhcError", errors.getattr("VisrhcError")?)?;
    Ok(())
}
