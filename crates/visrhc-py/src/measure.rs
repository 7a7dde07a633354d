//! The rendered camera's detector as a Python callable: the core's
//! [`Measure`] trait, implemented by calling `measure(t, points_cv, truth_px,
//! predicted_px) -> (pixels, found)` once per control sample (`visrhc.camera.rendered`
//! renders and detects there).
//!
//! The callback runs with the GIL taken for the call only, so a run without a progress
//! callback still releases it between samples. A `KeyboardInterrupt` raised in the
//! callback (Ctrl-C while it runs) ends the run as `interrupted`; any other exception,
//! or a reply of the wrong shape, ends it as `measurement_error` with the exception's
//! type and message on one line, and the data so far.

use nalgebra::{Vector2, Vector3};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

use visrhc_core::sim::measure::{Detection, Frame, Measure, MeasureFault};

use crate::args::mat_out;

/// A Python callable as the core's detector.
pub(crate) struct PyMeasure {
    callable: Py<PyAny>,
}

impl PyMeasure {
    pub(crate) fn new(callable: Bound<'_, PyAny>) -> Self {
        Self {
            callable: callable.unbind(),
        }
    }
}

fn rows<const N: usize>(v: impl Iterator<Item = [f64; N]>) -> Vec<f64> {
    v.flat_map(|r| r.into_iter()).collect()
}

/// `ExcType: message`, on one line.
fn one_line(py: Python<'_>, e: &PyErr) -> String {
    let kind = e
        .get_type(py)
        .name()
        .map_or_else(|_| "Exception".to_string(), |n| n.to_string());
    let msg = e.value(py).to_string();
    let msg = msg.split_whitespace().collect::<Vec<_>>().join(" ");
    if msg.is_empty() {
        kind
    } else {
        format!("{kind}: {msg}")
    }
}

impl PyMeasure {
    fn call(
        &self,
        py: Python<'_>,
        frame: &Frame<'_>,
        found: &mut [Detection],
    ) -> PyResult<Result<(), String>> {
        let m = frame.points_cv.len();
        let cv = mat_out(
            py,
            rows(
                frame
                    .points_cv
                    .iter()
                    .map(|p: &Vector3<f64>| [p.x, p.y, p.z]),
            ),
            m,
            3,
        )?;
        let truth = mat_out(py, rows(frame.truth_px.iter().map(|p| [p.x, p.y])), m, 2)?;
        let pred = mat_out(
            py,
            rows(frame.predicted_px.iter().map(|p| [p.x, p.y])),
            m,
            2,
        )?;
        let reply = self.callable.bind(py).call1((frame.t, cv, truth, pred))?;
        let Ok((px, ok)) = reply.extract::<(Bound<'_, PyAny>, Bound<'_, PyAny>)>() else {
            return Ok(Err(
                "the detector must return (pixels (m, 2), found (m,))".into()
            ));
        };
        let np = py.import("numpy")?;
        let px = np.call_method1("asarray", (px, "float64"))?;
        let ok = np.call_method1("asarray", (ok, "bool"))?;
        let (Ok(px), Ok(ok)) = (
            px.extract::<PyReadonlyArray2<'_, f64>>(),
            ok.extract::<PyReadonlyArray1<'_, bool>>(),
        ) else {
            return Ok(Err(format!(
                "the detector must return (pixels (m, 2), found (m,)) arrays, m = {m}"
            )));
        };
        if px.shape() != [m, 2] || ok.len() != m {
            return Ok(Err(format!(
                "the detector returned pixels of shape {:?} and found of shape {:?}, expected ({m}, 2) and ({m},)",
                px.shape(),
                ok.shape()
            )));
        }
        let (px, ok) = (px.as_array(), ok.as_array());
        for (i, f) in found.iter_mut().enumerate() {
            *f = ok[i].then(|| Vector2::new(px[[i, 0]], px[[i, 1]]));
        }
        Ok(Ok(()))
    }
}

impl Measure for PyMeasure {
    fn measure(&mut self, frame: &Frame<'_>, found: &mut [Detection]) -> Result<(), MeasureFault> {
        Python::attach(|py| match self.call(py, frame, found) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(why)) => Err(MeasureFault::Failed(why)),
            Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => Err(MeasureFault::Interrupted),
            Err(e) => Err(MeasureFault::Failed(one_line(py, &e))),
        })
    }
}
