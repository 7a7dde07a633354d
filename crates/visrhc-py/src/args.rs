//! The argument and result conversions every binding uses: numpy arrays to checked
//! poses, rotations, twists, fixed-size vectors and point sets (a `ValueError` naming
//! the argument otherwise), results back to arrays, and the guard that turns a panic of
//! the core into a `RuntimeError`.

use std::panic::{catch_unwind, AssertUnwindSafe};

use nalgebra::{Matrix3, Matrix4, SMatrix, Vector2, Vector3, Vector6};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;

use visrhc_core::lie::{Pose, Twist};
use visrhc_core::linalg::is_rotation;

/// A 2-d float array argument (poses, point sets), converted from any float dtype.
pub(crate) type Arr2<'py> = numpy::PyArrayLike2<'py, f64, numpy::AllowTypeChange>;
/// A 1-d float array argument (twists, states, inputs), converted from any float dtype.
pub(crate) type Arr1<'py> = numpy::PyArrayLike1<'py, f64, numpy::AllowTypeChange>;

/// A 2-d float array result.
pub(crate) type Mat<'py> = Bound<'py, PyArray2<f64>>;
/// A 1-d float array result.
pub(crate) type Vector<'py> = Bound<'py, PyArray1<f64>>;
/// A 1-d boolean array result (one flag a row: seen, in view, on the sensor).
pub(crate) type Mask<'py> = Bound<'py, PyArray1<bool>>;

/// A number argument `name`: an int or a float, never a bool (Python's `True` is an
/// `int`, so a plain `f64` argument would take it as 1.0). The one reader of the
/// bindings' scalar number arguments; a `TypeError` naming the argument otherwise.
pub(crate) fn number(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    refuse_bool(name, obj)?;
    obj.extract::<f64>()
        .map_err(|_| type_error(name, "a number", obj))
}

/// A whole-number argument (`u32`: a sensor size), never a bool.
pub(crate) fn whole(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<u32> {
    refuse_bool(name, obj)?;
    obj.extract::<u32>()
        .map_err(|_| type_error(name, "a whole number ≥ 0", obj))
}

/// A signed whole-number argument (a depth sign), never a bool.
pub(crate) fn signed(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<i64> {
    refuse_bool(name, obj)?;
    obj.extract::<i64>()
        .map_err(|_| type_error(name, "a whole number", obj))
}

/// An optional [`number`] with its default.
pub(crate) fn number_or(name: &str, obj: Option<&Bound<'_, PyAny>>, default: f64) -> PyResult<f64> {
    obj.map_or(Ok(default), |o| number(name, o))
}

fn type_error(name: &str, what: &str, obj: &Bound<'_, PyAny>) -> PyErr {
    let got = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    PyTypeError::new_err(format!("{name}: must be {what}, got {got}"))
}

fn refuse_bool(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<()> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        Err(PyTypeError::new_err(format!(
            "{name}: must be a number, got the bool {}",
            if obj.is_truthy()? { "True" } else { "False" }
        )))
    } else {
        Ok(())
    }
}

/// Runs `f`, turning a panic of the core into a `RuntimeError`.
pub(crate) fn guard<T>(
    what: impl std::fmt::Display,
    f: impl FnOnce() -> PyResult<T>,
) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(e) => {
            let msg = e
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| e.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in {what}: {msg}"
            )))
        }
    }
}

pub(crate) fn value_error(name: &str, reason: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{name}: {reason}"))
}

pub(crate) fn all_finite<'a>(name: &str, it: impl IntoIterator<Item = &'a f64>) -> PyResult<()> {
    if it.into_iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(value_error(name, "contains a non-finite value"))
    }
}

/// An `N×N` array of finite values as a matrix; `what` names the expected matrix in
/// the shape error ("must be a 4×4 homogeneous matrix, got shape [3, 4]").
fn square_arg<const N: usize>(
    name: &str,
    a: &PyReadonlyArray2<f64>,
    what: &str,
) -> PyResult<SMatrix<f64, N, N>> {
    let shape = a.shape();
    if shape != [N, N] {
        return Err(value_error(
            name,
            format!("must be a {N}×{N} {what}, got shape {shape:?}"),
        ));
    }
    let v = a.as_array();
    all_finite(name, v.iter())?;
    Ok(SMatrix::from_fn(|r, c| v[[r, c]]))
}

pub(crate) fn pose_arg(name: &str, a: &PyReadonlyArray2<f64>) -> PyResult<Pose> {
    let m: Matrix4<f64> = square_arg(name, a, "homogeneous matrix")?;
    Pose::try_from_matrix(&m, 1e-6).map_err(|e| value_error(name, e.reason))
}

pub(crate) fn rot_arg(name: &str, a: &PyReadonlyArray2<f64>) -> PyResult<Matrix3<f64>> {
    let r: Matrix3<f64> = square_arg(name, a, "rotation matrix")?;
    if !is_rotation(&r, 1e-6) {
        return Err(value_error(
            name,
            "is not a rotation matrix (RᵀR = I, det R = 1)",
        ));
    }
    Ok(r)
}

pub(crate) fn vec_arg<const N: usize>(name: &str, a: &PyReadonlyArray1<f64>) -> PyResult<[f64; N]> {
    let v = a.as_array();
    if v.len() != N {
        return Err(value_error(
            name,
            format!("must have {N} entries, got {}", v.len()),
        ));
    }
    all_finite(name, v.iter())?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(v.iter()) {
        *o = *x;
    }
    Ok(out)
}

pub(crate) fn twist_arg(name: &str, a: &PyReadonlyArray1<f64>) -> PyResult<Twist> {
    Ok(Vector6::from(vec_arg::<6>(name, a)?))
}

/// An `(m, C)` array of finite values as its rows, `m ≥ min_rows`.
fn rows_arg<const C: usize>(
    name: &str,
    a: &PyReadonlyArray2<f64>,
    min_rows: usize,
) -> PyResult<Vec<[f64; C]>> {
    let shape = a.shape();
    if shape.len() != 2 || shape[1] != C || shape[0] < min_rows {
        let at_least = match min_rows {
            0 => String::new(),
            n => format!(" with m ≥ {n}"),
        };
        return Err(value_error(
            name,
            format!("must be an (m, {C}) array{at_least}, got shape {shape:?}"),
        ));
    }
    let v = a.as_array();
    all_finite(name, v.iter())?;
    Ok((0..shape[0])
        .map(|i| std::array::from_fn(|j| v[[i, j]]))
        .collect())
}

/// An `(m, 3)` array of points, m ≥ 1.
pub(crate) fn points_arg(name: &str, a: &PyReadonlyArray2<f64>) -> PyResult<Vec<Vector3<f64>>> {
    Ok(rows_arg::<3>(name, a, 1)?
        .into_iter()
        .map(Vector3::from)
        .collect())
}

/// An `(m, 2)` array of image points (pixels or normalized coordinates).
pub(crate) fn pixels_arg(name: &str, a: &PyReadonlyArray2<f64>) -> PyResult<Vec<Vector2<f64>>> {
    Ok(rows_arg::<2>(name, a, 0)?
        .into_iter()
        .map(Vector2::from)
        .collect())
}

pub(crate) fn pose_out<'py>(py: Python<'py>, g: &Pose) -> PyResult<Mat<'py>> {
    let m = g.to_matrix();
    let v: Vec<f64> = (0..16).map(|k| m[(k / 4, k % 4)]).collect();
    v.into_pyarray(py).reshape([4, 4])
}

pub(crate) fn mat_out<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Mat<'py>> {
    data.into_pyarray(py).reshape([rows, cols])
}

pub(crate) fn vec_out<'py>(py: Python<'py>, v: &[f64]) -> Vector<'py> {
    PyArray1::from_slice(py, v)
}

pub(crate) fn to_python<'py, T: serde::Serialize>(
    py: Python<'py>,
    v: &T,
) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, v)
        .map_err(|e| PyRuntimeError::new_err(format!("internal error converting results: {e}")))
}

/// Adds each `#[pyfunction]` to the module `m`.
macro_rules! add_functions {
    ($m:expr, $($f:ident),+ $(,)?) => {{
        $($m.add_function(::pyo3::wrap_pyfunction!($f, $m)?)?;)+
        Ok(())
    }};
}

pub(crate) use add_functions;
