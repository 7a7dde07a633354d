//! The per-sample calls of the pixel camera (`visrhc_core::intrinsics`: project, sees,
//! undistort, the Jacobians) allocate nothing on the heap: a counting global allocator
//! (this test binary only, counting per thread) sees zero allocations across many calls.
//! Construction (`Intrinsics::new`) may allocate its error message; it runs once.

use nalgebra::{Vector2, Vector3};
use visrhc_core::intrinsics::{model_normalized, opencv_point, Intrinsics, IntrinsicsSpec};

mod common;
use common::allocations;

#[test]
fn per_sample_calls_allocate_nothing() {
    let cam = Intrinsics::new(IntrinsicsSpec {
        margin_px: 5.0,
        ..IntrinsicsSpec::EXAMPLE
    })
    .unwrap();
    let before = allocations();
    let mut acc = 0.0;
    let mut seen = 0usize;
    for i in 0..2000 {
        let t = i as f64 / 2000.0;
        let p_model = Vector3::new(0.4 * t - 0.2, 0.15 - 0.3 * t, -1.0 - t);
        let p = opencv_point(&p_model, -1.0);
        if cam.sees(&p) {
            seen += 1;
        }
        if let Some(uv) = cam.project(&p) {
            if let Ok(m) = cam.undistort(&uv) {
                acc += model_normalized(&m, -1.0).x;
            }
            acc += cam.pixel_jacobian(&p)[(0, 0)];
        }
        acc += Intrinsics::normalized_jacobian(&p)[(1, 2)];
        acc += f64::from(cam.in_sensor(&Vector2::new(320.0 * t, 200.0))) * 1e-9;
    }
    let after = allocations();
    assert!(acc.is_finite() && seen > 0);
    assert_eq!(after - before, 0, "the per-sample calls allocated");
}
