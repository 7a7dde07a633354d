//! The checks of `simulation.measurement`, `[target] texture` / `tag_id` and `[render]`
//! (the geometry of `target.tags` is [`super::tags`]; the measurement itself is
//! [`crate::sim::measure`]).

use nalgebra::Vector3;

use super::checks::{finite, nonnegative, positive};
use super::spec::ScenarioSpec;
use crate::field_error::{num, FieldError};
use crate::intrinsics::{opencv_point, Intrinsics};
use crate::lie::Pose;
use crate::sim::measure::{MeasurementKind, RenderSettings, Texture};
use crate::sim::plant::Visibility;

use super::tags::{check_tag_id, Tag};

/// The measurement of a scenario. A rendered camera sees only its sensor, so it sets
/// `visibility` to sensor (an explicit `visibility = "ideal"` is an error). `tags` are
/// the checked `target.tags`; the single-tag form (`target.points` with
/// `texture = "apriltag"`) adds its one tag there.
pub(super) fn check_measurement(
    spec: &ScenarioSpec,
    intrinsics: Option<&Intrinsics>,
    points: &[Vector3<f64>],
    g_co0: &Pose,
    depth_sign: f64,
    visibility: &mut Visibility,
    tags: &mut Vec<Tag>,
) -> Result<MeasurementKind, FieldError> {
    let sim = &spec.simulation;
    let rendered = match sim.measurement.as_deref() {
        None | Some("exact") => false,
        Some("rendered") => true,
        Some(other) => {
            return Err(FieldError::new(
                "simulation.measurement",
                format!("must be \"exact\" or \"rendered\", got {other:?}"),
            ))
        }
    };
    let target = &spec.target;
    if !rendered {
        for (path, given) in [
            ("render", spec.render.is_some()),
            ("target.texture", target.texture.is_some()),
            ("target.tag_id", target.tag_id.is_some()),
        ] {
            if given {
                return Err(FieldError::new(
                    path,
                    "applies only with simulation.measurement = \"rendered\"",
                ));
            }
        }
        return Ok(MeasurementKind::Exact);
    }
    if intrinsics.is_none() {
        return Err(FieldError::new(
            "simulation.measurement",
            "\"rendered\" needs a pixel camera ([camera] fx, fy, cx, cy, width, height, or calibration_file)",
        ));
    }
    if sim.visibility.as_deref() == Some("ideal") {
        return Err(FieldError::new(
            "simulation.visibility",
            "a rendered camera sees only its sensor: use \"sensor\" (or leave it out) with measurement = \"rendered\"",
        ));
    }
    if sim.image_noise_std != 0.0 {
        return Err(FieldError::new(
            "simulation.image_noise_std",
            "must be 0 with measurement = \"rendered\" (the image's noise is render.noise_sigma, in grey levels)",
        ));
    }
    visibility.sensor = true;
    let texture = match target.texture.as_deref() {
        None | Some("apriltag") if !tags.is_empty() => {
            for (i, corners) in points.chunks_exact(4).enumerate() {
                check_tag_faces_camera(corners, g_co0, depth_sign, &format!("target.tags[{i}]"))?;
            }
            Texture::AprilTag
        }
        Some(other) if !tags.is_empty() => {
            return Err(FieldError::new(
                "target.texture",
                format!("with target.tags the target is drawn as its tags: \"apriltag\" (or leave it out), got {other:?}"),
            ))
        }
        None | Some("dots") => {
            if target.tag_id.is_some() {
                return Err(FieldError::new(
                    "target.tag_id",
                    "applies only with texture = \"apriltag\"",
                ));
            }
            Texture::Dots
        }
        Some("apriltag") => {
            let id = check_tag_id("target.tag_id", target.tag_id.unwrap_or(0))?;
            let size = tag_square(points)?;
            check_tag_faces_camera(points, g_co0, depth_sign, "target.points")?;
            tags.push(Tag {
                id,
                size,
                pose: Pose::identity(),
            });
            Texture::AprilTag
        }
        Some(other) => {
            return Err(FieldError::new(
                "target.texture",
                format!("must be \"dots\" or \"apriltag\", got {other:?}"),
            ))
        }
    };
    let d = RenderSettings::default();
    let Some(r) = &spec.render else {
        return Ok(MeasurementKind::Rendered(RenderSettings { texture, ..d }));
    };
    let get = |v: Option<f64>, default: f64| v.unwrap_or(default);
    let dot_radius_px = finite(
        "render.dot_radius_px",
        get(r.dot_radius_px, d.dot_radius_px),
    )?;
    if dot_radius_px < 0.5 {
        return Err(FieldError::new(
            "render.dot_radius_px",
            format!("must be ≥ 0.5 px, got {}", num(dot_radius_px)),
        ));
    }
    let background = finite("render.background", get(r.background, d.background))?;
    if !(0.0..=255.0).contains(&background) {
        return Err(FieldError::new(
            "render.background",
            format!("must be a grey level in [0, 255], got {}", num(background)),
        ));
    }
    let contrast = finite("render.contrast", get(r.contrast, d.contrast))?;
    if !(contrast > 0.0 && background + contrast <= 255.0) {
        return Err(FieldError::new(
            "render.contrast",
            format!(
                "must be > 0 with background + contrast ≤ 255, got {}",
                num(contrast)
            ),
        ));
    }
    Ok(MeasurementKind::Rendered(RenderSettings {
        texture,
        dot_radius_px,
        background,
        contrast,
        exposure: positive("render.exposure", get(r.exposure, d.exposure))?,
        blur_sigma_px: nonnegative(
            "render.blur_sigma_px",
            get(r.blur_sigma_px, d.blur_sigma_px),
        )?,
        noise_sigma: nonnegative("render.noise_sigma", get(r.noise_sigma, d.noise_sigma))?,
        gate_px: positive("render.gate_px", get(r.gate_px, d.gate_px))?,
    }))
}

/// The side of the tag whose black square's corners the 4 points are: a square centred
/// at the object origin in its `z = 0` plane, with sides along x and y, listed around
/// it (each corner next to the one before).
fn tag_square(points: &[Vector3<f64>]) -> Result<f64, FieldError> {
    let shape = "an apriltag target's points are its 4 corners, a square centred at the origin in the z = 0 plane with sides along x and y, listed around it (e.g. [[h, h, 0], [-h, h, 0], [-h, -h, 0], [h, -h, 0]])";
    if points.len() != 4 {
        return Err(FieldError::new(
            "target.points",
            format!("{shape}; got {} points", points.len()),
        ));
    }
    let h = points[0].x.abs();
    let tol = 1e-9 * h.max(1e-300);
    let square = h > 0.0
        && points.iter().all(|p| {
            p.z.abs() <= tol && (p.x.abs() - h).abs() <= tol && (p.y.abs() - h).abs() <= tol
        })
        && (0..4).all(|i| {
            let (a, b) = (points[i], points[(i + 1) % 4]);
            // Neighbours share exactly one coordinate.
            ((a.x - b.x).abs() <= tol) != ((a.y - b.y).abs() <= tol)
        });
    if square {
        Ok(2.0 * h)
    } else {
        Err(FieldError::new("target.points", shape))
    }
}

/// The tag's printed face must face the camera at the start: its corners, in order,
/// go around it so that the detector (which reads the face) sees them unmirrored. The
/// error names `path` (the single tag's points, or `target.tags[i]`).
fn check_tag_faces_camera(
    points: &[Vector3<f64>],
    g_co0: &Pose,
    depth_sign: f64,
    path: &str,
) -> Result<(), FieldError> {
    let pc: Vec<Vector3<f64>> = points
        .iter()
        .map(|p| opencv_point(&g_co0.act(p), depth_sign))
        .collect();
    // The face's normal (first edge reversed × second edge) points away from a viewer
    // who sees it; `visrhc.camera.render.render_tag` uses the same rule.
    let normal = (pc[0] - pc[1]).cross(&(pc[2] - pc[1]));
    let centre = (pc[0] + pc[1] + pc[2] + pc[3]) / 4.0;
    if normal.dot(&centre) > 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(
            path,
            "the tag's printed face (its corners in order) faces away from the camera at the initial pose: list the corners the other way round, or turn the tag",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::Scenario;
    use crate::sim::measure::{MeasurementKind, Texture};

    const TAG: &str = include_str!("../../../../scenarios/seed_tag_flat.toml");
    const DOTS: &str = include_str!("../../../../scenarios/seed_pixels_rendered.toml");
    const EXACT: &str = include_str!("../../../../scenarios/seed_pixels.toml");

    fn with(text: &str, replace: &str, by: &str) -> Result<Scenario, String> {
        assert!(text.contains(replace), "{replace}");
        Scenario::from_toml_str(&text.replacen(replace, by, 1)).map_err(|e| e.to_string())
    }

    #[test]
    fn shipped_rendered_scenarios_check() {
        let tag = Scenario::from_toml_str(TAG).unwrap();
        let MeasurementKind::Rendered(r) = tag.measurement else {
            panic!("seed_tag is rendered")
        };
        assert_eq!(r.texture, Texture::AprilTag);
        assert_eq!(
            (tag.tags.len(), tag.tags[0].id, tag.tags[0].size),
            (1, 0, 0.2)
        );
        assert!(
            tag.visibility.sensor,
            "a rendered camera sees its sensor only"
        );
        let dots = Scenario::from_toml_str(DOTS).unwrap();
        assert!(matches!(
            dots.measurement,
            MeasurementKind::Rendered(r) if r.texture == Texture::Dots && r.dot_radius_px == 3.0
        ));
        let exact = Scenario::from_toml_str(EXACT).unwrap();
        assert_eq!(exact.measurement, MeasurementKind::Exact);
        assert!(!exact.visibility.sensor);
    }

    #[test]
    fn bad_measurement_fields_are_one_line_errors_naming_the_field() {
        let m = "measurement = \"rendered\"";
        for (text, replace, by, starts) in [
            (
                DOTS,
                m,
                "measurement = \"drawn\"",
                "simulation.measurement: must be",
            ),
            (
                DOTS,
                "dot_radius_px = 3.0",
                "exposure = 0.0",
                "render.exposure: must be > 0",
            ),
            (
                DOTS,
                "background = 20.0",
                "background = 300.0",
                "render.background:",
            ),
            (
                DOTS,
                "contrast = 200.0",
                "contrast = 250.0",
                "render.contrast:",
            ),
            (
                DOTS,
                "dot_radius_px = 3.0",
                "dot_radius_px = 0.1",
                "render.dot_radius_px:",
            ),
            (
                DOTS,
                "dot_radius_px = 3.0",
                "gate_px = -1.0",
                "render.gate_px:",
            ),
            (
                DOTS,
                "dot_radius_px = 3.0",
                "noise_sigma = -1.0",
                "render.noise_sigma:",
            ),
            (
                DOTS,
                "dot_radius_px = 3.0",
                "colour = 1.0",
                "render.colour: unknown field",
            ),
            (
                DOTS,
                "image_noise_std = 0.0",
                "image_noise_std = 0.5",
                "simulation.image_noise_std:",
            ),
            (
                DOTS,
                m,
                "visibility = \"ideal\"\nmeasurement = \"rendered\"",
                "simulation.visibility:",
            ),
            (
                TAG,
                "tag_id = 0",
                "tag_id = 587",
                "target.tag_id: must be a tag36h11 id",
            ),
            (
                TAG,
                "texture = \"apriltag\"",
                "texture = \"checker\"",
                "target.texture: must be",
            ),
            (
                DOTS,
                "[initial]",
                "tag_id = 3\n\n[initial]",
                "target.tag_id: applies only",
            ),
            (
                EXACT,
                "[initial]",
                "texture = \"dots\"\n\n[initial]",
                "target.texture: applies only",
            ),
            (
                TAG,
                "[0.1, 0.1, 0.0], [-0.1, 0.1",
                "[0.1, 0.1, 0.01], [-0.1, 0.1",
                "target.points: an apriltag",
            ),
            (
                TAG,
                "[-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0]",
                "[-0.1, -0.1, 0.0], [-0.1, 0.1, 0.0]",
                "target.points: an apriltag",
            ),
            (
                TAG,
                "[0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]",
                "[0.1, -0.1, 0.0], [-0.1, -0.1, 0.0], [-0.1, 0.1, 0.0], [0.1, 0.1, 0.0]",
                "target.points: the tag's printed face",
            ),
        ] {
            let e = with(text, replace, by).expect_err(by);
            assert!(e.starts_with(starts), "{by}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
        let metric = include_str!("../../../../scenarios/seed.toml").replacen(
            "image_noise_std = 0.0",
            "image_noise_std = 0.0\nmeasurement = \"rendered\"",
            1,
        );
        let e = Scenario::from_toml_str(&metric).unwrap_err().to_string();
        assert!(
            e.starts_with("simulation.measurement: \"rendered\" needs a pixel camera"),
            "{e}"
        );
    }

    #[test]
    fn a_rendered_run_without_a_detector_is_an_error_not_a_panic() {
        let s = Scenario::from_toml_str(DOTS).unwrap();
        let e = crate::diagram::simulate(&s, crate::diagram::Choices::default()).unwrap_err();
        assert_eq!(e.path, "simulation.measurement");
    }
}
