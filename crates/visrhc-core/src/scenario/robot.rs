//! The check of a scenario's `[robot]` table (the paper's Remark 3): the
//! arm model, the hand-eye transform, the target in the base frame, the initial joints
//! (given, or solved by inverse kinematics from the `[initial]` camera pose) and the
//! damped-least-squares settings, each bad value a [`FieldError`] naming its field.

use super::checks::{finite_all, pose};
use super::controllers::quoted;
use super::spec::{DlsSpec, FrameSpec, RobotSpec};
use crate::field_error::FieldError;
use crate::lie::{Pose, Twist};
use crate::robot::{from_pose, to_pose, AnyArm, ArmModel, DlsSettings, EyeInHand, IkSettings};

/// The `model` of the free-flying camera.
pub(super) const FREE_CAMERA: &str = "free";

/// Most distance (m, rad) between the camera pose of `robot.initial_joints` and the
/// pose of `[initial]`.
const INITIAL_POSE_TOL: f64 = 1e-6;

fn check_dls(d: Option<&DlsSpec>) -> Result<DlsSettings, FieldError> {
    let def = DlsSettings::default();
    let Some(d) = d else { return Ok(def) };
    let s = DlsSettings {
        damping_max: d.damping_max.unwrap_or(def.damping_max),
        damping_threshold: d.damping_threshold.unwrap_or(def.damping_threshold),
        singular_threshold: d.singular_threshold.unwrap_or(def.singular_threshold),
        null_space_gain: d.null_space_gain.unwrap_or(def.null_space_gain),
    };
    s.validate().map_err(|e| e.within("robot.dls"))?;
    Ok(s)
}

/// The checked `[robot]` table, with `g_co0` the camera's initial pose of `[initial]`:
/// None for the free camera. With `ik_seed` the initial joints solve
/// `g_bc(q(0)) = g_bo g_co(0)⁻¹`; `initial_joints` must put the camera there.
pub(super) fn check_robot(r: &RobotSpec, g_co0: &Pose) -> Result<Option<EyeInHand>, FieldError> {
    let given = [
        ("hand_eye", r.hand_eye.is_some()),
        ("target_in_base", r.target_in_base.is_some()),
        ("initial_joints", r.initial_joints.is_some()),
        ("ik_seed", r.ik_seed.is_some()),
        ("dls", r.dls.is_some()),
    ];
    if r.model == FREE_CAMERA {
        if let Some((key, _)) = given.iter().find(|(_, present)| *present) {
            return Err(FieldError::new(
                format!("robot.{key}"),
                "does not apply to model = \"free\" (the free-flying camera)",
            ));
        }
        return Ok(None);
    }
    let model = ArmModel::from_name(&r.model).map_err(|_| {
        let names = std::iter::once(FREE_CAMERA).chain(ArmModel::ALL.iter().map(|m| m.name()));
        FieldError::new(
            "robot.model",
            format!("must be one of {}, got {:?}", quoted(names), r.model),
        )
    })?;
    let frame = |key: &str, f: &Option<FrameSpec>| {
        let f = f.as_ref().ok_or_else(|| {
            FieldError::new(
                format!("robot.{key}"),
                format!("is required for model = {:?}", r.model),
            )
        })?;
        pose(&format!("robot.{key}"), &f.position, &f.rotation_vector)
    };
    let g_fc = frame("hand_eye", &r.hand_eye)?;
    let g_bo = frame("target_in_base", &r.target_in_base)?;
    let arm = AnyArm::preset(model).with_hand_eye(from_pose(&g_fc));
    let dls = check_dls(r.dls.as_ref())?;
    let dof = arm.dof();
    let (lower, upper, _) = arm.limits();
    let joints = |key: &str, q: &[f64]| {
        let path = format!("robot.{key}");
        if q.len() != dof {
            return Err(FieldError::new(
                path,
                format!(
                    "must have {dof} entries (one per joint of the {}), got {}",
                    arm.name(),
                    q.len()
                ),
            ));
        }
        finite_all(&path, q)?;
        for i in 0..dof {
            if !(q[i] > lower[i] && q[i] < upper[i]) {
                return Err(FieldError::new(
                    format!("{path}[{i}]"),
                    format!(
                        "must lie strictly inside joint {}'s limits ({}, {}) rad, got {}",
                        i + 1,
                        lower[i],
                        upper[i],
                        q[i]
                    ),
                ));
            }
        }
        Ok(())
    };
    // g_bc(0) = g_bo g_co(0)⁻¹.
    let g_bc0 = g_bo.compose(&g_co0.inverse());
    let (q0, path) = match (&r.initial_joints, &r.ik_seed) {
        (Some(_), Some(_)) => {
            return Err(FieldError::new(
                "robot.ik_seed",
                "give robot.initial_joints or robot.ik_seed, not both",
            ))
        }
        (None, None) => {
            return Err(FieldError::new(
                "robot",
                format!(
                    "model = {:?} needs initial_joints or ik_seed (the seed of the inverse kinematics of the [initial] pose)",
                    r.model
                ),
            ))
        }
        (Some(q), None) => {
            joints("initial_joints", q)?;
            let reached = arm
                .camera_pose(q)
                .map_err(|e| FieldError::new("robot.initial_joints", e.to_string()))?;
            let e = to_pose(&reached).inverse().compose(&g_bc0).log();
            let (dp, dr) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if !(dp <= INITIAL_POSE_TOL && dr <= INITIAL_POSE_TOL) {
                return Err(FieldError::new(
                    "robot.initial_joints",
                    format!(
                        "put the camera {dp:.3e} m and {dr:.3e} rad from the [initial] pose (g_bc = g_bo g_co(0)⁻¹, tolerance {INITIAL_POSE_TOL:e}); give robot.ik_seed to solve for it instead"
                    ),
                ));
            }
            (q.clone(), "robot.initial_joints")
        }
        (None, Some(seed)) => {
            joints("ik_seed", seed)?;
            let mut q = vec![0.0; dof];
            arm.inverse_kinematics(&from_pose(&g_bc0), seed, &IkSettings::default(), &mut q)
                .map_err(|e| {
                    FieldError::new(
                        "robot.ik_seed",
                        format!("the [initial] camera pose (g_bc = g_bo g_co(0)⁻¹) is {e}"),
                    )
                })?;
            (q, "robot.ik_seed")
        }
    };
    // The first period must be able to move the camera (not singular, inside the limits).
    let mut qdot = vec![0.0; dof];
    arm.resolve(&dls, &q0, &Twist::zeros(), &mut qdot)
        .map_err(|e| {
            FieldError::new(
                path,
                format!("the initial configuration {q0:?} cannot move the camera: {e}"),
            )
        })?;
    Ok(Some(EyeInHand { arm, dls, q0, g_bo }))
}
