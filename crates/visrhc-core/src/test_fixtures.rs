//! The seed paper's camera and feature points, and cost weights with every entry
//! distinct, shared by the unit tests
//! (integration tests and benches cannot see `cfg(test)` items and keep their own).

use nalgebra::Vector3;

use crate::camera::{Camera, FeatureModel};
use crate::control::CostWeights;
use crate::error_system::Vector12;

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

/// The seed camera and points with the seed's side of the camera (`z < 0` in front).
pub(crate) fn seed_model() -> FeatureModel {
    FeatureModel {
        camera: seed_camera(),
        points: seed_points(),
        depth_sign: -1.0,
    }
}

/// Cost weights with every entry distinct (no symmetry hides a transposed index), for
/// the RHC problems' derivative checks.
pub(crate) fn uneven_weights() -> CostWeights {
    CostWeights {
        q_pc: 10.0,
        q_rc: 7.0,
        q_pe: 4.0,
        q_re: 12.0,
        r: Vector12::from_column_slice(&[
            1.0, 0.5, 2.0, 1.5, 0.8, 1.2, 0.9, 1.1, 3.0, 0.7, 1.3, 2.5,
        ]),
        rho: 7.5,
    }
}
