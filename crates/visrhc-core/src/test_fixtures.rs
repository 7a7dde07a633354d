//! The seed paper's camera and feature points, shared by the unit tests
//! (integration tests and benches cannot see `cfg(test)` items and keep their own).

use nalgebra::Vector3;

use crate::camera::Camera;

/// The seed camera: focal length λ = 8 mm, image plane ±2.3 mm × ±2.6 mm.
pub(crate) fn seed_camera() -> Camera {
    Camera::new(0.008, (-0.0023, 0.0023), (-0.0026, 0.0026))
}

/// The seed's four feature points in the object frame.
pub(crate) fn seed_points() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(0.1, 0.1, -0.1),
        Vector3::new(-0.1, 0.1, 0.0),
        Vector3::new(-0.1, -0.1, 0.0),
        Vector3::new(0.1, -0.1, 0.0),
    ]
}
