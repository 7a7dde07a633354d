//! The camera on an arm (the paper's Remark 3): the scenario's `[robot]`
//! table and its field errors, the simulator's joint integration with the camera pose
//! from forward kinematics, the fault status and the arm's metrics.

mod fixtures;

use visrhc_core::diagram::{simulate, Choices};
use visrhc_core::lie::Pose;
use visrhc_core::robot::to_pose;
use visrhc_core::scenario::Scenario;
use visrhc_core::sim::{RunStatus, SimResult};

const UR5E_SEED: &str = include_str!("../../../scenarios/ur5e_seed.toml");

fn with(replacements: &[(&str, &str)]) -> String {
    fixtures::edited(UR5E_SEED, "ur5e_seed.toml", replacements)
}

/// The checked scenario of [`with`].
fn scenario_with(replacements: &[(&str, &str)]) -> Scenario {
    Scenario::from_toml_str(&with(replacements)).unwrap()
}

/// [`scenario_with`] and its run with the scenario's own choices.
fn run_with(replacements: &[(&str, &str)]) -> (Scenario, SimResult) {
    let s = scenario_with(replacements);
    let r = simulate(&s, Choices::default()).unwrap();
    (s, r)
}

fn pose_at(col: &[f64], k: usize) -> nalgebra::Matrix4<f64> {
    nalgebra::Matrix4::from_row_slice(&col[16 * k..16 * (k + 1)])
}

/// The largest distance (m) between the positions of two logged `g_co` columns over
/// their first `n` samples.
fn worst_position_gap(g: &[f64], other: &[f64], n: usize) -> f64 {
    (0..n)
        .map(|k| {
            (pose_at(g, k) - pose_at(other, k))
                .fixed_view::<3, 1>(0, 3)
                .norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_ur5e_carries_the_seed_task_within_its_limits_and_follows_the_free_camera() {
    let s = Scenario::from_toml_str(UR5E_SEED).unwrap();
    let robot = s.robot.clone().expect("ur5e_seed has an arm");
    // The initial joints solve g_bc(q(0)) = g_bo g_co(0)⁻¹ (the [initial] pose).
    let g_co_fk = to_pose(&robot.arm.camera_pose(&robot.q0).unwrap())
        .inverse()
        .compose(&robot.g_bo);
    assert!((g_co_fk.to_matrix() - s.g_co0.to_matrix()).norm() < 1e-10);

    let r = simulate(&s, Choices::default()).unwrap();
    let m = &r.metrics;
    assert_eq!(m.status, RunStatus::Ok, "{}", m.status_detail);
    assert!(m.convergence_time_s.is_some());
    let a = m.robot.as_ref().expect("robot metrics");
    assert_eq!(a.model, "ur5e");
    assert!(a.min_joint_limit_margin_rad > 1.0, "{a:?}");
    assert!(a.peak_joint_speed_ratio > 0.0 && a.peak_joint_speed_ratio < 1.0);
    assert!(a.min_manipulability > robot.dls.damping_threshold);
    assert_eq!(a.scaled_command_fraction, 0.0);
    assert_eq!(a.damped_command_fraction, 0.0);
    assert!(a.max_twist_error < 1e-12, "{}", a.max_twist_error);

    // Every logged camera pose is the forward kinematics of the logged joints, and the
    // logged q̇ integrates to the next q (explicit Euler over the hold period).
    let (q, qdot, g) = (
        r.log.column("q").unwrap(),
        r.log.column("qdot").unwrap(),
        r.log.column("g_co").unwrap(),
    );
    assert_eq!((r.log.dof, q.len()), (6, 6 * r.log.len()));
    let dt = s.spec.simulation.period;
    for k in (0..r.log.len() - 1).step_by(97) {
        let qk = &q[6 * k..6 * k + 6];
        let fk = to_pose(&robot.arm.camera_pose(qk).unwrap())
            .inverse()
            .compose(&robot.g_bo);
        assert!((fk.to_matrix() - pose_at(g, k)).norm() < 1e-12, "row {k}");
        for i in 0..6 {
            let next = qk[i] + qdot[6 * k + i] * dt;
            assert!((next - q[6 * (k + 1) + i]).abs() < 1e-15);
        }
    }

    // Away from singularities and limits J q̇ = V_wc exactly, so the arm's camera
    // follows the free camera of the same scene up to the joint integration's
    // O(δ²) per step (Euler in q against the exact exp on SE(3)).
    let mut spec = s.spec.clone();
    spec.robot = None;
    let free = simulate(&Scenario::from_spec(spec).unwrap(), Choices::default()).unwrap();
    assert_eq!(free.metrics.status, RunStatus::Ok);
    assert!(free.metrics.robot.is_none() && free.log.dof == 0);
    assert!(free.log.column("q").unwrap().is_empty());
    assert!(free.log.column("manipulability").unwrap()[0].is_nan());
    let gf = free.log.column("g_co").unwrap();
    let worst = worst_position_gap(g, gf, r.log.len());
    assert!(worst > 0.0 && worst < 1e-4, "{worst}");
    assert!(
        (m.convergence_time_s.unwrap() - free.metrics.convergence_time_s.unwrap()).abs() < 0.05
    );
}

#[test]
fn a_singular_arm_stops_the_run_with_the_fault_and_its_time() {
    // The run's manipulability falls from 0.0458 to 0.0419 m³: a singular threshold in
    // between stops it; the damping (on below 0.05) was applied until then.
    let (s, r) = run_with(&[(
        "[robot.hand_eye]",
        "[robot.dls]\ndamping_threshold = 0.05\nsingular_threshold = 0.044\n\n[robot.hand_eye]",
    )]);
    let m = &r.metrics;
    assert_eq!(m.status, RunStatus::RobotFault);
    assert!(
        m.status_detail
            .starts_with("robot: singular configuration: manipulability")
            && m.status_detail.contains(" at t = "),
        "{}",
        m.status_detail
    );
    assert!(m.simulated_time_s > 0.1 && m.simulated_time_s < 6.0);
    assert!(m.convergence_time_s.is_none());
    let a = m.robot.as_ref().unwrap();
    assert_eq!((a.fault, a.fault_joint), (Some("singular"), None));
    // A resolve fault is found at the sample it was asked for, one period after the
    // last one logged.
    let last = *r.log.column("t").unwrap().last().unwrap();
    let at = a.fault_time_s.unwrap();
    assert!(
        (at - last - s.spec.simulation.period).abs() < 1e-12,
        "{at} vs {last}"
    );
    assert!(m.status_detail.ends_with(&format!("at t = {at:.4} s")));
    assert_eq!(a.damped_command_fraction, 1.0);
    assert!(a.min_manipulability >= 0.044 && a.max_twist_error > 0.0);
    assert!(r.log.column("q").unwrap().iter().all(|x| x.is_finite()));
}

#[test]
fn bad_robot_settings_are_one_line_errors_naming_the_field() {
    // (edits of the file, the field the error names, a fragment of its reason)
    type Case<'a> = (&'a [(&'a str, &'a str)], &'a str, &'a str);
    let cases: &[Case] = &[
        (&[("model = \"ur5e\"", "model = \"ur10\"")], "robot.model", "must be one of \"free\", \"ur5\", \"ur5e\" or \"panda\", got \"ur10\""),
        (&[("ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]", "ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57]")], "robot.ik_seed", "must have 6 entries"),
        (&[("ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]", "ik_seed = [0.0, -1.57, 7.0, -1.57, -1.57, 0.0]")], "robot.ik_seed[2]", "strictly inside joint 3's limits"),
        (&[("ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]", "initial_joints = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]")], "robot.initial_joints", "from the [initial] pose"),
        (&[("ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]", "initial_joints = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]\nik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]")], "robot.ik_seed", "not both"),
        (&[("ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]", "")], "robot", "needs initial_joints or ik_seed"),
        // 3 m away: out of the UR5e's reach (0.85 m).
        (&[("position = [0.4, 0.15, -0.0375]", "position = [3.4, 0.15, -0.0375]")], "robot.ik_seed", "is unreachable from the seed"),

        (&[("model = \"ur5e\"", "model = \"free\"")], "robot.hand_eye", "does not apply to model = \"free\""),
        (&[("[robot.hand_eye]", "[robot.dls]\nsingular_threshold = 0.5\n\n[robot.hand_eye]")], "robot.dls.singular_threshold", "must be below damping_threshold"),
        (&[("[robot.hand_eye]", "[robot.dls]\ndamping_max = -1.0\n\n[robot.hand_eye]")], "robot.dls.damping_max", "must be a finite number > 0"),
        (&[("rotation_vector = [3.141592653589793, 0.0, 0.0]", "rotation_vector = [nan, 0.0, 0.0]")], "robot.hand_eye.rotation_vector[0]", "finite"),
    ];
    for (edits, path, reason) in cases {
        let e = Scenario::from_toml_str(&with(edits)).unwrap_err();
        assert_eq!(e.path, *path, "{e}");
        assert!(e.reason.contains(reason), "{e}");
        assert!(!e.to_string().contains('\n'), "{e}");
    }
    // The table last in the file left out.
    let i = UR5E_SEED.find("[robot.target_in_base]").unwrap();
    let e = Scenario::from_toml_str(&UR5E_SEED[..i]).unwrap_err();
    assert_eq!(e.path, "robot.target_in_base");
    assert!(e.reason.contains("is required for model = \"ur5e\""), "{e}");
    // A start below the singular threshold is refused before the run.
    let e = Scenario::from_toml_str(&with(&[(
        "[robot.hand_eye]",
        "[robot.dls]\ndamping_threshold = 0.5\nsingular_threshold = 0.2\n\n[robot.hand_eye]",
    )]))
    .unwrap_err();
    assert_eq!(e.path, "robot.ik_seed");
    assert!(e.reason.contains("cannot move the camera: singular"), "{e}");
    // model = "free" alone is the free-flying camera (the default).
    let i = UR5E_SEED.find("[robot]").unwrap();
    let free = Scenario::from_toml_str(&format!("{}[robot]\nmodel = \"free\"\n", &UR5E_SEED[..i]))
        .unwrap();
    assert!(free.robot.is_none());
    assert_eq!(free.value_in_effect("robot.model").unwrap(), "free");
    let s = Scenario::from_toml_str(UR5E_SEED).unwrap();
    assert_eq!(s.value_in_effect("robot.dls.damping_max").unwrap(), 1e-2);
    assert_eq!(
        s.value_in_effect("robot.initial_joints")
            .unwrap()
            .as_array()
            .unwrap()
            .len(),
        6
    );
}

/// `J_c(q) q̇` for a 6-joint arm (the Jacobian read column-major from the arm).
fn jacobian_times(arm: &visrhc_core::robot::AnyArm, q: &[f64], qdot: &[f64]) -> [f64; 6] {
    let mut j = [0.0; 36];
    arm.camera_jacobian(q, &mut j).unwrap();
    let mut v = [0.0; 6];
    for (c, qd) in qdot.iter().enumerate() {
        for (r, vr) in v.iter_mut().enumerate() {
            *vr += j[6 * c + r] * qd;
        }
    }
    v
}

#[test]
fn with_sensor_visibility_the_arm_carries_out_the_coasted_command() {
    use visrhc_core::scenario::DesiredKind;
    // The previous method (constant g_cd) pushes a feature out of D on the way: with
    // visibility = "sensor" and min_visible = 4 the observer coasts while it is out.
    let s = scenario_with(&[("[simulation]\n", "[simulation]\nvisibility = \"sensor\"\n")]);
    let robot = s.robot.clone().unwrap();
    let constant = Choices {
        controller: None,
        desired: Some(DesiredKind::Constant),
    };
    let r = simulate(&s, constant).unwrap();
    let m = &r.metrics;
    assert_eq!(m.status, RunStatus::Ok, "{}", m.status_detail);
    assert!(
        m.features_lost_fraction > 0.0 && m.min_visible == 3,
        "{m:?}"
    );
    let a = m.robot.as_ref().unwrap();
    assert_eq!((a.fault, a.fault_time_s, a.fault_joint), (None, None, None));
    // Every sample with a feature outside D coasted (4 features, min_visible = 4); there
    // too the joints produce the (uniformly scaled) command: J_c(q) q̇ = scale · V_wc.
    let (q, qdot, v_wc, f, scale) = (
        r.log.column("q").unwrap(),
        r.log.column("qdot").unwrap(),
        r.log.column("V_wc").unwrap(),
        r.log.column("f").unwrap(),
        r.log.column("command_scale").unwrap(),
    );
    let cam = s.features.camera;
    let mut coasted = 0;
    for k in 0..r.log.len() {
        let hidden = (0..4).any(|i| {
            !cam.contains(&nalgebra::Vector2::new(
                f[8 * k + 2 * i],
                f[8 * k + 2 * i + 1],
            ))
        });
        if !hidden {
            continue;
        }
        coasted += 1;
        let v = jacobian_times(&robot.arm, &q[6 * k..6 * k + 6], &qdot[6 * k..6 * k + 6]);
        for i in 0..6 {
            let want = scale[k] * v_wc[6 * k + i];
            assert!((v[i] - want).abs() < 1e-12, "row {k}: {} vs {want}", v[i]);
        }
    }
    assert!(coasted > 50, "{coasted} coasting samples");

    // A short lost_timeout ends the run as target_lost on the arm too, every joint finite.
    let short = with(&[(
        "[simulation]\n",
        "[simulation]\nvisibility = \"sensor\"\nlost_timeout = 0.05\n",
    )]);
    let r = simulate(&Scenario::from_toml_str(&short).unwrap(), constant).unwrap();
    assert_eq!(r.metrics.status, RunStatus::TargetLost);
    assert!(r.metrics.target_lost_time_s.is_some() && r.metrics.robot.is_some());
    assert!(r.log.column("q").unwrap().iter().all(|x| x.is_finite()));
}

#[test]
fn joint_step_visible_coasts_with_u_e_zero_on_the_twist_the_joints_produce() {
    use nalgebra::Vector2;
    use visrhc_core::diagram::servo_loop;

    let s = Scenario::from_toml_str(UR5E_SEED).unwrap();
    let robot = s.robot.clone().unwrap();
    let mut servo = servo_loop(&s, Choices::default()).unwrap();
    let mut q = robot.q0.clone();
    let mut qdot = [0.0; 6];
    let mut f = vec![Vector2::zeros(); s.num_points()];
    let dt = s.spec.simulation.period;
    let (all, two) = ([true; 4], [true, false, false, true]);
    for k in 0..120 {
        let g_co = to_pose(&robot.arm.camera_pose(&q).unwrap())
            .inverse()
            .compose(&robot.g_bo);
        s.features.project_into(&g_co, &mut f).unwrap();
        let hide = (40..80).contains(&k);
        let mask: &[bool] = if hide { &two } else { &all };
        let before = *servo.observer().estimate();
        let out = *servo
            .joint_step_visible(k as f64 * dt, &f, mask, 4, &q, &mut qdot)
            .unwrap();
        assert_eq!(out.coasting, hide);
        assert_eq!(out.visible, if hide { 2 } else { 4 });
        let arm = out.arm.expect("the resolve's measures");
        // J_c q̇ is the twist the joints produce; undamped and unscaled here it is V_wc.
        let v = jacobian_times(&robot.arm, &q, &qdot);
        for i in 0..6 {
            assert!((v[i] - arm.applied_twist[i]).abs() < 1e-15);
            assert!(
                (v[i] - out.v_wc[i]).abs() < 1e-12,
                "{k}: {v:?} vs {}",
                out.v_wc
            );
        }
        servo.advance(dt).unwrap();
        if hide {
            // Coasting: e_e = 0 and eq. 4 with u_e = 0, ḡ ← exp(−V^ δ) ḡ, V = J_c q̇.
            assert!(out.e_e.iter().all(|x| *x == 0.0));
            let want = Pose::exp(&(arm.applied_twist * -dt)).compose(&before);
            let got = servo.observer().estimate();
            assert!((got.to_matrix() - want.to_matrix()).norm() < 1e-14, "{k}");
        }
        for i in 0..6 {
            q[i] += qdot[i] * dt;
        }
    }
}

#[test]
fn a_joint_reaching_its_limit_stops_the_run_with_the_joint_and_the_time() {
    // From the wrist-3 branch q6 ≈ 4.62 rad, a goal turned 1.65 rad about the optical
    // axis (the flange's z) drives joint 6 past its +2π limit.
    let s = scenario_with(&[
        (
            "ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]",
            "ik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 6.0]",
        ),
        (
            "rotation_vector = [0.0, 0.0, 1.5707963267948966]",
            "rotation_vector = [0.0, 0.0, 1.65]",
        ),
    ]);
    let upper = s.robot.as_ref().unwrap().arm.limits().1[5];
    let r = simulate(&s, Choices::default()).unwrap();
    let m = &r.metrics;
    assert_eq!(m.status, RunStatus::RobotFault);
    let a = m.robot.as_ref().unwrap();
    assert_eq!((a.fault, a.fault_joint), (Some("joint_limit"), Some(6)));
    // The fault is found at the end of the period whose motion left the limits: the last
    // logged q6 plus its q̇6 δ is past the limit, and the fault time is one period later.
    let dt = s.spec.simulation.period;
    let (q, qdot, t) = (
        r.log.column("q").unwrap(),
        r.log.column("qdot").unwrap(),
        r.log.column("t").unwrap(),
    );
    let k = r.log.len() - 1;
    assert!(q[6 * k + 5] < upper && q[6 * k + 5] + qdot[6 * k + 5] * dt >= upper);
    let at = a.fault_time_s.unwrap();
    assert!((at - (t[k] + dt)).abs() < 1e-12, "{at} vs {}", t[k]);
    assert_eq!(m.simulated_time_s, t[k]);
    assert!(
        m.status_detail.starts_with("robot: joint 6 at its limit")
            && m.status_detail.ends_with(&format!("at t = {at:.4} s")),
        "{}",
        m.status_detail
    );
    // Never a NaN: the log's joints and the arm's figures are finite up to the fault.
    assert!(q.iter().chain(qdot).all(|x| x.is_finite()));
    for x in [
        a.min_joint_limit_margin_rad,
        a.peak_joint_speed_ratio,
        a.min_manipulability,
        a.scaled_command_fraction,
        a.max_twist_error,
    ] {
        assert!(x.is_finite(), "{a:?}");
    }
    assert!(a.min_joint_limit_margin_rad > 0.0 && a.min_joint_limit_margin_rad < 1e-2);
}

#[test]
fn the_log_size_guard_counts_the_joint_channels() {
    use visrhc_core::sim::log::row_bytes;
    // A row of 4 features is 1080 bytes on the free camera and 6 · 2 · 8 = 96 more with
    // the UR5e's q and q̇; 1.95e6 samples (3900 s at 2 ms) fit 2 GiB only without the joints.
    assert_eq!(row_bytes(4, 0), 1080);
    assert_eq!(row_bytes(4, 6), row_bytes(4, 0) + 96);
    let long = with(&[("duration = 6.0", "duration = 3900.0")]);
    let e = Scenario::from_toml_str(&long).unwrap_err();
    assert_eq!(e.path, "simulation.log_every");
    assert!(e.reason.contains("log every k ≥ 2"), "{e}");
    let i = long.find("[robot]").unwrap();
    assert!(Scenario::from_toml_str(&long[..i]).is_ok());
    let sparse = with(&[
        ("duration = 6.0", "duration = 3900.0"),
        ("log_every = 1", "log_every = 2"),
    ]);
    assert!(Scenario::from_toml_str(&sparse).is_ok());
}

#[test]
fn with_latency_and_its_compensation_the_arm_still_follows_the_free_camera() {
    // 20 ms of image latency (10 periods), compensated: the observer runs at capture
    // time and replays the stored camera twists, on an arm the twists J_c q̇ its joints
    // produced. Undamped and unscaled, the arm's camera then follows the free camera of
    // the same scene with the same latency as closely as without latency.
    let (s, r) = run_with(&[(
        "[simulation]\n",
        "[simulation]\nlatency = 0.02\nlatency_compensation = true\n",
    )]);
    assert_eq!(
        r.metrics.status,
        RunStatus::Ok,
        "{}",
        r.metrics.status_detail
    );
    let a = r.metrics.robot.as_ref().unwrap();
    assert_eq!(a.scaled_command_fraction, 0.0);
    let mut spec = s.spec.clone();
    spec.robot = None;
    let free = simulate(&Scenario::from_spec(spec).unwrap(), Choices::default()).unwrap();
    assert_eq!(free.metrics.status, RunStatus::Ok);
    let (g, gf) = (
        r.log.column("g_co").unwrap(),
        free.log.column("g_co").unwrap(),
    );
    let worst = worst_position_gap(g, gf, r.log.len());
    assert!(worst > 0.0 && worst < 1e-4, "{worst}");
    let (tc, tf) = (
        r.metrics.convergence_time_s.unwrap(),
        free.metrics.convergence_time_s.unwrap(),
    );
    assert!((tc - tf).abs() < 0.05, "{tc} vs {tf}");
}
