//! Tests of the pixel camera: OpenCV's model, its undistortion and its faults.

use super::*;
use crate::lie::Pose;
use crate::test_fixtures::{seed_camera, seed_points};
use proptest::prelude::*;

proptest! {
    /// Undistortion inverts the projection to rounding over the whole sensor.
    #[test]
    fn undistort_inverts_distortion(u in -0.5..639.5f64, v in -0.5..479.5f64) {
        let cam = Intrinsics::new(IntrinsicsSpec::EXAMPLE).unwrap();
        let m = cam.undistort(&Vector2::new(u, v)).unwrap();
        let back = cam.pixel_of_normalized(&m);
        prop_assert!((back - Vector2::new(u, v)).norm() < 1e-9, "{back} vs ({u}, {v})");
    }

    /// ∂(u,v)/∂P against central differences.
    #[test]
    fn pixel_jacobian_matches_finite_differences(
        x in -0.4..0.4f64, y in -0.3..0.3f64, z in 0.5..3.0f64,
    ) {
        let cam = Intrinsics::new(IntrinsicsSpec::EXAMPLE).unwrap();
        let p = Vector3::new(x * z, y * z, z);
        let j = cam.pixel_jacobian(&p);
        let h = 1e-6;
        for k in 0..3 {
            let mut dp = Vector3::zeros();
            dp[k] = h;
            let fd = (cam.project(&(p + dp)).unwrap() - cam.project(&(p - dp)).unwrap()) / (2.0 * h);
            prop_assert!((fd - j.column(k)).norm() < 1e-5 * (1.0 + fd.norm()), "{fd} vs {}", j.column(k));
        }
    }
}

#[test]
fn distortion_jacobian_matches_finite_differences() {
    let d = IntrinsicsSpec::EXAMPLE.distortion;
    let m = Vector2::new(0.31, -0.22);
    let j = d.jacobian(&m);
    let h = 1e-7;
    for k in 0..2 {
        let mut dm = Vector2::zeros();
        dm[k] = h;
        let fd = (d.apply(&(m + dm)) - d.apply(&(m - dm))) / (2.0 * h);
        assert!((fd - j.column(k)).norm() < 1e-8, "{fd} vs {}", j.column(k));
    }
}

/// The seed's metric camera and its pixel equivalent: the same normalized features
/// (f/λ), the same J_L/λ, the same D/λ, for both depth signs of the frame.
#[test]
fn seed_metric_camera_is_a_special_case() {
    let seed = seed_camera();
    let l = seed.focal_length;
    let g = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::new(0.1, -0.2, 0.3));
    let pix = Intrinsics::from_metric(&seed, 640, 480, -1.0).unwrap();
    let norm = pix.normalized_camera(-1.0);
    let ((xm, xmax), (ym, ymax)) = (norm.fov_x, norm.fov_y);
    let rel = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
    assert!(
        rel(xm * l, seed.fov_x.0) && rel(xmax * l, seed.fov_x.1),
        "{xm} {xmax}"
    );
    assert!(
        rel(ym * l, seed.fov_y.0) && rel(ymax * l, seed.fov_y.1),
        "{ym} {ymax}"
    );
    // Centred sensor: cx = (W − 1)/2 for symmetric bounds.
    assert!((pix.spec().cx - 319.5).abs() < 1e-12 && (pix.spec().cy - 239.5).abs() < 1e-12);
    for p in seed_points() {
        let (f, z) = seed.project_point(&g, &p);
        assert!(z < 0.0);
        // Through pixels and back: project in OpenCV's frame, undistort, map to the model frame.
        let pc = opencv_point(&g.act(&p), -1.0);
        let uv = pix.project(&pc).unwrap();
        let m = model_normalized(&pix.undistort(&uv).unwrap(), -1.0);
        assert!((m * l - f).norm() < 1e-15, "{} vs {f}", m * l);
        assert_eq!(pix.sees(&pc), seed.contains(&f));
        let j_seed = seed.point_jacobian(&g, &p);
        let j_norm = norm.point_jacobian(&g, &p);
        assert!(
            (j_norm * l - j_seed).norm() <= 1e-15 * j_seed.norm(),
            "{j_norm} vs {j_seed}"
        );
    }
    // Depth sign +1: no flip, the same bounds.
    let plus = Intrinsics::from_metric(&seed, 640, 480, 1.0).unwrap();
    let c = plus.normalized_camera(1.0);
    assert!(rel(c.fov_x.0 * l, seed.fov_x.0) && rel(c.fov_y.1 * l, seed.fov_y.1));
}

#[test]
fn pixel_equivalent_sensor_edges_are_the_seed_bounds() {
    // A point whose seed feature is just inside / outside D is just inside / outside
    // the pixel equivalent's sensor, on all four sides.
    let seed = seed_camera();
    let l = seed.focal_length;
    let pix = Intrinsics::from_metric(&seed, 640, 480, -1.0).unwrap();
    for (scale, inside) in [(1.0 - 1e-9, true), (1.0 + 1e-9, false)] {
        for f in [
            Vector2::new(seed.fov_x.0 * scale, 0.0),
            Vector2::new(seed.fov_x.1 * scale, 0.0),
            Vector2::new(0.0, seed.fov_y.0 * scale),
            Vector2::new(0.0, seed.fov_y.1 * scale),
        ] {
            // The model-frame point at z = −1 whose eq.-3 image is f.
            let pm = Vector3::new(-f.x / l, -f.y / l, -1.0);
            let (fp, _) = seed.project_point(&Pose::identity(), &pm);
            assert!((fp - f).norm() < 1e-18);
            assert_eq!(seed.contains(&f), inside);
            assert_eq!(pix.sees(&opencv_point(&pm, -1.0)), inside, "f = {f}");
        }
    }
}

#[test]
fn distorted_fov_is_inscribed_in_the_sensor() {
    let cam = Intrinsics::new(IntrinsicsSpec {
        margin_px: 10.0,
        ..IntrinsicsSpec::EXAMPLE
    })
    .unwrap();
    let ((xm, xmax), (ym, ymax)) = cam.normalized_fov();
    // Dense samples (finer than the construction's) of D's border: strictly inside the
    // sensor less the margin, and each side within 1e-2 px of it (tight).
    let n = 4001;
    let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in 0..n {
        let t = i as f64 / (n - 1) as f64;
        let (x, y) = (xm + t * (xmax - xm), ym + t * (ymax - ym));
        let px = |a: f64, b: f64| cam.pixel_of_normalized(&Vector2::new(a, b));
        umin = umin.min(px(xm, y).x);
        umax = umax.max(px(xmax, y).x);
        vmin = vmin.min(px(x, ym).y);
        vmax = vmax.max(px(x, ymax).y);
    }
    for (got, edge, inward) in [
        (umin, 9.5, 1.0),
        (umax, 629.5, -1.0),
        (vmin, 9.5, 1.0),
        (vmax, 469.5, -1.0),
    ] {
        let inside_by = (got - edge) * inward;
        assert!(inside_by > 0.0 && inside_by < 1e-2, "{got} vs edge {edge}");
    }
    // Interior points of D are inside too.
    for i in 0..=20 {
        for j in 0..=20 {
            let x = xm + (xmax - xm) * i as f64 / 20.0;
            let y = ym + (ymax - ym) * j as f64 / 20.0;
            assert!(cam.in_sensor(&cam.pixel_of_normalized(&Vector2::new(x * 0.999, y * 0.999))));
        }
    }
}

#[test]
fn strong_barrel_distortion_that_folds_back_is_rejected() {
    // k1 = −1.5 at fx = 300 px: radial(r) = 1 − 1.5 r² peaks at r = 0.47, inside the sensor.
    let spec = IntrinsicsSpec {
        fx: 300.0,
        fy: 300.0,
        distortion: Distortion {
            k1: -1.5,
            ..Distortion::default()
        },
        ..IntrinsicsSpec::EXAMPLE
    };
    let e = Intrinsics::new(spec).unwrap_err();
    assert_eq!(e.path, "distortion", "{e}");
}

#[test]
fn folded_back_points_are_not_seen() {
    // Barrel distortion: far off-axis points map back into the image by the polynomial.
    let cam = Intrinsics::new(IntrinsicsSpec::EXAMPLE).unwrap();
    // radial(r²) = 1 − 0.28 r² + 0.09 r⁴ − 0.012 r⁶ vanishes near r = 2.435.
    let far = Vector3::new(2.435, 0.0, 1.0);
    let uv = cam.pixel_of_normalized(&Vector2::new(2.435, 0.0));
    // Check the premise: the polynomial folds this point back into the sensor.
    assert!(cam.in_sensor(&uv), "{uv}");
    assert!(!cam.sees(&far));
    assert!(cam.sees(&Vector3::new(0.0, 0.0, 1.0)));
    assert!(!cam.sees(&Vector3::new(0.0, 0.0, -1.0)));
    assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
}

#[test]
fn bad_fields_name_the_field() {
    let cases: [(IntrinsicsSpec, &str); 7] = [
        (
            IntrinsicsSpec {
                fx: 0.0,
                ..IntrinsicsSpec::EXAMPLE
            },
            "fx",
        ),
        (
            IntrinsicsSpec {
                fy: f64::NAN,
                ..IntrinsicsSpec::EXAMPLE
            },
            "fy",
        ),
        (
            IntrinsicsSpec {
                cx: f64::INFINITY,
                ..IntrinsicsSpec::EXAMPLE
            },
            "cx",
        ),
        (
            IntrinsicsSpec {
                width: 0,
                ..IntrinsicsSpec::EXAMPLE
            },
            "width",
        ),
        (
            IntrinsicsSpec {
                height: 0,
                ..IntrinsicsSpec::EXAMPLE
            },
            "height",
        ),
        (
            IntrinsicsSpec {
                margin_px: 240.0,
                ..IntrinsicsSpec::EXAMPLE
            },
            "margin_px",
        ),
        (
            IntrinsicsSpec {
                distortion: Distortion {
                    p2: f64::NAN,
                    ..IntrinsicsSpec::EXAMPLE.distortion
                },
                ..IntrinsicsSpec::EXAMPLE
            },
            "p2",
        ),
    ];
    for (spec, path) in cases {
        let e = Intrinsics::new(spec).unwrap_err();
        assert_eq!(e.path, path, "{e}");
        assert!(!e.to_string().contains('\n'));
    }
}

#[test]
fn undistort_reports_non_finite_pixels() {
    let cam = Intrinsics::new(IntrinsicsSpec::EXAMPLE).unwrap();
    assert_eq!(
        cam.undistort(&Vector2::new(f64::NAN, 1.0)),
        Err(UndistortFault::NonFinite)
    );
}
