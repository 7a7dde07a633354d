//! The arm's per-period work — forward kinematics, the camera Jacobian and the
//! twist-to-joint-velocity resolve (damping, null-space term, speed scaling, faults) —
//! allocates nothing on the heap: a counting global allocator (`tests/common`,
//! counting per thread) sees zero allocations across many periods of a closed joint loop.

use visrhc_core::lie::Twist;
use visrhc_core::robot::{AnyArm, ArmModel, DlsSettings, RobotFault, MAX_DOF};

mod common;
use common::allocations;

#[test]
fn resolving_camera_twists_into_joint_velocities_allocates_nothing() {
    let settings = DlsSettings::default();
    let dt = 0.002;
    let cases: [(ArmModel, &[f64]); 2] = [
        (ArmModel::Ur5e, &[0.3, -1.2, 1.5, -1.9, -1.57, 0.2]),
        (ArmModel::Panda, &[0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]),
    ];
    for (model, q0) in cases {
        let arm = AnyArm::preset(model);
        let n = arm.dof();
        let mut q = [0.0; MAX_DOF];
        q[..n].copy_from_slice(q0);
        let mut qdot = [0.0; MAX_DOF];
        let before = allocations();
        let (mut scaled, mut faults, mut steps) = (0, 0, 0);
        for k in 0..2000 {
            // A twist that grows past the speed limits every 500 periods.
            let s = if k % 500 < 20 { 40.0 } else { 1.0 };
            let t = k as f64 * dt;
            let v = Twist::new(
                0.02 * s * t.sin(),
                -0.01 * s,
                0.015 * s * t.cos(),
                0.05 * s,
                -0.04 * s * t.sin(),
                0.03 * s,
            );
            match arm.resolve(&settings, &q[..n], &v, &mut qdot[..n]) {
                Ok(m) => {
                    scaled += m.scaled as usize;
                    steps += 1;
                    for i in 0..n {
                        q[i] += qdot[i] * dt;
                    }
                }
                Err(RobotFault::JointLimit { .. } | RobotFault::Singular { .. }) => {
                    faults += 1;
                    q[..n].copy_from_slice(q0);
                }
                Err(e) => panic!("{e}"),
            }
            let pose = arm.camera_pose(&q[..n]).unwrap();
            assert!(pose.translation.vector.iter().all(|x| x.is_finite()));
        }
        let allocs = allocations() - before;
        assert!(
            steps > 1000 && scaled > 0,
            "{steps} steps, {scaled} scaled, {faults} faults"
        );
        assert_eq!(allocs, 0, "{}: resolve allocated", arm.name());
    }
}

/// `ServoLoop::joint_step` (observer, planner, RHC, command and the resolve into joint
/// velocities), `joint_step_visible` (coasting while two of the four features are
/// hidden), `joint_step_between_frames` (no new frame) and `advance` allocate nothing
/// either, over a closed joint loop of the UR5e
/// scenario with the camera pose from forward kinematics.
#[test]
fn servo_loop_joint_steps_allocate_nothing() {
    use nalgebra::Vector2;
    use visrhc_core::diagram::{servo_loop, Choices};
    use visrhc_core::robot::to_pose;
    use visrhc_core::scenario::Scenario;

    let s = Scenario::from_toml_str(include_str!("../../../scenarios/ur5e_seed.toml")).unwrap();
    let robot = s.robot.clone().unwrap();
    let mut servo = servo_loop(&s, Choices::default()).unwrap();
    let arm = servo.arm().unwrap().clone();
    let n = arm.dof();
    let mut q = [0.0; MAX_DOF];
    q[..n].copy_from_slice(&robot.q0);
    let mut qdot = [0.0; MAX_DOF];
    let mut f = vec![Vector2::zeros(); s.num_points()];
    let dt = s.spec.simulation.period;
    let (all, two) = ([true; 4], [true, false, true, false]);
    let (mut coasted, mut predicted) = (0, 0);
    let before = allocations();
    for k in 0..1500 {
        let g_co = to_pose(&arm.camera_pose(&q[..n]).unwrap())
            .inverse()
            .compose(&robot.g_bo);
        s.features.project_into(&g_co, &mut f).unwrap();
        let t = k as f64 * dt;
        let out = match k % 300 {
            0..100 => servo.joint_step(t, &f, &q[..n], &mut qdot[..n]),
            100..120 => servo.joint_step_visible(t, &f, &two, 4, &q[..n], &mut qdot[..n]),
            // Between camera frames: the observer's prediction alone.
            120..150 => servo.joint_step_between_frames(t, &q[..n], &mut qdot[..n]),
            _ => servo.joint_step_visible(t, &f, &all, 4, &q[..n], &mut qdot[..n]),
        }
        .unwrap();
        assert!(out.arm.is_some());
        coasted += usize::from(out.coasting);
        predicted += usize::from(!out.frame);
        servo.advance(dt).unwrap();
        for i in 0..n {
            q[i] += qdot[i] * dt;
        }
    }
    assert_eq!(allocations(), before, "joint_step allocated");
    assert_eq!((coasted, predicted), (5 * 20, 5 * 30));
}
