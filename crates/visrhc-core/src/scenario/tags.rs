//! `target.tags`: AprilTags placed on the target, whose corners are the
//! feature points `p_oi` of eq. 3.
//!
//! # Design note
//!
//! * **Why several tags.** One printed tag is planar, and with its 4 coplanar corners
//!   the navigation function of Sec. V (eqs. 24–26) has a spurious minimum on the
//!   seed's path (the run stalls ~15 mm off, with the corners measured exactly too).
//!   Tags at different depths (one on a raised block) make the points non-coplanar, as
//!   the seed's raised corner does, and the planner works unchanged: it is written for
//!   any number of points.
//! * **Geometry.** Each tag is `{ id, size, position, rotation_vector }`: the side of
//!   its black square (the AprilTag convention) and the pose of its frame in the object
//!   frame, x to the right of the printed face, y up it, z out of it toward the viewer.
//!   Its 4 corners ([`tag_corners`], pupil-apriltags' order: top-right, top-left,
//!   bottom-left, bottom-right of the printed face) are the features, tag after tag, so
//!   a detection is matched by id and corner order. The identity pose gives the single
//!   tag of `scenarios/seed_tag_flat.toml` (`target.points` with `tag_id`), which stays
//!   valid and is read as one tag at the identity.
//! * **Measurement.** The tags define the points whatever the measurement: with
//!   `simulation.measurement = "exact"` their corners are projected by eq. 3 (the
//!   reference a rendered run is compared with); rendered, they are drawn and detected.

use nalgebra::Vector3;

use super::checks::{all_at_most, pose, positive, MAX_LENGTH_M};
use super::spec::TargetSpec;
use crate::field_error::FieldError;
use crate::lie::Pose;

/// tag36h11 has 587 codes.
pub const TAG36H11_CODES: u32 = 587;

/// A checked AprilTag of the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tag {
    /// Its tag36h11 id.
    pub id: u32,
    /// The side of its black square (m).
    pub size: f64,
    /// Its frame in the object frame (x right, y up the printed face, z out of it).
    pub pose: Pose,
}

/// The black square's corners of a tag of side `size` in its own frame, in
/// pupil-apriltags' order (top-right, top-left, bottom-left, bottom-right).
pub fn tag_corners(size: f64) -> [Vector3<f64>; 4] {
    let h = 0.5 * size;
    [
        Vector3::new(h, h, 0.0),
        Vector3::new(-h, h, 0.0),
        Vector3::new(-h, -h, 0.0),
        Vector3::new(h, -h, 0.0),
    ]
}

/// A tag36h11 id at `path`.
pub(super) fn check_tag_id(path: &str, id: u32) -> Result<u32, FieldError> {
    if id < TAG36H11_CODES {
        Ok(id)
    } else {
        Err(FieldError::new(
            path,
            format!("must be a tag36h11 id in [0, 586], got {id}"),
        ))
    }
}

/// The target's feature points as written (`target.points`, or the corners of
/// `target.tags`, 4 a tag) and the checked tags (none with `target.points`).
pub(super) fn target_points(target: &TargetSpec) -> Result<(Vec<[f64; 3]>, Vec<Tag>), FieldError> {
    let Some(specs) = &target.tags else {
        return Ok((target.points.iter().map(|p| p.0).collect(), Vec::new()));
    };
    if !target.points.is_empty() {
        return Err(FieldError::new(
            "target.tags",
            "give the features as target.points or as target.tags, not both",
        ));
    }
    if target.tag_id.is_some() {
        return Err(FieldError::new(
            "target.tag_id",
            "with target.tags each tag gives its own id (target.tags[i].id)",
        ));
    }
    if specs.is_empty() {
        return Err(FieldError::new("target.tags", "needs at least one tag"));
    }
    let mut tags: Vec<Tag> = Vec::with_capacity(specs.len());
    let mut points = Vec::with_capacity(4 * specs.len());
    for (i, t) in specs.iter().enumerate() {
        let path = format!("target.tags[{i}]");
        let id = check_tag_id(&format!("{path}.id"), t.id)?;
        if let Some(j) = tags.iter().position(|u| u.id == id) {
            return Err(FieldError::new(
                format!("{path}.id"),
                format!("repeats target.tags[{j}].id ({id}): tags are matched by id"),
            ));
        }
        let size_path = format!("{path}.size");
        let size = positive(&size_path, t.size)?;
        all_at_most(&size_path, &[size], MAX_LENGTH_M, " m")?;
        let g = pose(&path, &t.position, &t.rotation_vector)?;
        points.extend(tag_corners(size).iter().map(|c| {
            let p = g.act(c);
            [p.x, p.y, p.z]
        }));
        tags.push(Tag { id, size, pose: g });
    }
    Ok((points, tags))
}

#[cfg(test)]
mod tests {
    use super::super::Scenario;
    use super::*;

    // (Bad tags, each a one-line error naming the field: the seed_tag rows of
    // crates/visrhc-core/tests/data/rejected_edits.toml.)
    const TAGS: &str = include_str!("../../../../scenarios/seed_tag.toml");

    #[test]
    fn the_points_are_the_tags_corners_placed_by_their_poses() {
        let s = Scenario::from_toml_str(TAGS).unwrap();
        assert_eq!(s.tags.len(), 2);
        assert_eq!(s.features.points.len(), 8);
        for (k, tag) in s.tags.iter().enumerate() {
            let (r, p) = (tag.pose.rotation(), tag.pose.translation());
            let corners = &s.features.points[4 * k..4 * k + 4];
            // A square of the tag's side, in the plane through p normal to the tag's z.
            let n = r.column(2).into_owned();
            for (i, c) in corners.iter().enumerate() {
                assert!((c - p).dot(&n).abs() < 1e-15);
                let next = corners[(i + 1) % 4];
                assert!(((next - c).norm() - tag.size).abs() < 1e-12);
                // Corner order: counter-clockwise about the tag's z (seen from the front).
                let prev = corners[(i + 3) % 4];
                assert!((c - prev).cross(&(next - c)).dot(&n) > 0.0);
            }
            let centre = corners.iter().sum::<Vector3<f64>>() / 4.0;
            assert!((centre - p).norm() < 1e-15);
        }
        // Not coplanar: the point of the second tag.
        let n0 = s.tags[0].pose.rotation().column(2).into_owned();
        let p0 = s.tags[0].pose.translation();
        assert!((s.features.points[4] - p0).dot(&n0).abs() > 0.05);
    }

    #[test]
    fn the_identity_tag_has_the_single_tag_form_s_corners() {
        let c = tag_corners(0.2);
        let flat = [
            [0.1, 0.1, 0.0],
            [-0.1, 0.1, 0.0],
            [-0.1, -0.1, 0.0],
            [0.1, -0.1, 0.0],
        ];
        for (a, b) in c.iter().zip(flat) {
            assert_eq!(*a, Vector3::from(b));
        }
    }
}
