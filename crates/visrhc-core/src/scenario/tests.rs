use super::*;
use crate::target_estimator::TargetEstimatorSettings;

pub(crate) const SEED: &str = include_str!("../../../../scenarios/seed.toml");

fn with(replace: &str, by: &str) -> Result<Scenario, FieldError> {
    assert!(SEED.contains(replace), "seed.toml lacks {replace:?}");
    Scenario::from_toml_str(&SEED.replacen(replace, by, 1))
}

fn err_path(replace: &str, by: &str) -> String {
    with(replace, by).expect_err("expected an error").path
}

/// Each `(replace, by, path)`: the seed with `replace` swapped for `by` fails at `path`.
fn assert_paths(cases: &[(&str, &str, &str)]) {
    for (replace, by, path) in cases {
        assert_eq!(err_path(replace, by), *path, "{replace:?} -> {by:?}");
    }
}

/// `got` fails at `path` with a one-line reason that starts with `reason`; `case` names
/// the input in a failure.
pub(crate) fn assert_field_error(
    got: Result<Scenario, FieldError>,
    path: &str,
    reason: &str,
    case: &str,
) {
    let e = got.expect_err(case);
    assert_eq!(e.path, path, "{case}: {e}");
    assert!(e.reason.starts_with(reason), "{case}: {e}");
    assert!(!e.to_string().contains('\n'), "one line: {e}");
}

#[test]
fn seed_scenario_loads() {
    let s = Scenario::from_toml_str(SEED).unwrap();
    assert_eq!(s.num_points(), 4);
    assert_eq!(s.num_steps(), 3000);
    assert_eq!(s.features.depth_sign, -1.0);
    assert!(s.warnings.is_empty());
    assert_eq!(s.controller, ControllerKind::Rhc);
    // K = (ρ/2) R⁻¹.
    assert!((s.passivity_gains - Vector12::repeat(3.25)).norm() < 1e-15);
}

#[test]
fn toml_syntax_error_is_one_line() {
    let e = Scenario::from_toml_str("[camera\nfocal_length = 1").unwrap_err();
    assert_eq!(e.path, "toml");
    assert!(!e.to_string().contains('\n'));
}

#[test]
fn unknown_keys_are_rejected_with_their_table() {
    let e = with(
        "focal_length = 0.008",
        "focal_length = 0.008\nfocal_lenght = 1.0",
    )
    .unwrap_err();
    assert_eq!(e.path, "camera.focal_lenght");
    assert!(e.reason.contains("unknown field"), "{e}");
}

#[test]
fn wrong_types_and_ragged_arrays_name_the_field() {
    assert_paths(&[
        (
            "focal_length = 0.008",
            "focal_length = \"big\"",
            "camera.focal_length",
        ),
        (
            "fov_x = [-0.0023, 0.0023]",
            "fov_x = [-0.0023]",
            "camera.fov_x",
        ),
        ("[-0.1, 0.1, 0.0]", "[-0.1, 0.1]", "target.points[1]"),
        ("points = [", "points = [[],", "target.points[0]"),
    ]);
}

#[test]
fn non_finite_values_are_rejected() {
    assert_paths(&[
        (
            "focal_length = 0.008",
            "focal_length = nan",
            "camera.focal_length",
        ),
        ("rho = 6.5", "rho = inf", "cost.rho"),
        (
            "position = [0.2, 0.2, -1.35]",
            "position = [0.2, nan, -1.35]",
            "initial.position[1]",
        ),
        ("duration = 6.0", "duration = -inf", "simulation.duration"),
    ]);
}

#[test]
fn every_value_is_range_checked() {
    assert_paths(&[
        (
            "focal_length = 0.008",
            "focal_length = 0.0",
            "camera.focal_length",
        ),
        (
            "fov_x = [-0.0023, 0.0023]",
            "fov_x = [0.0023, -0.0023]",
            "camera.fov_x",
        ),
        (
            "fov_y = [-0.0026, 0.0026]",
            "fov_y = [0.0026, 0.0026]",
            "camera.fov_y",
        ),
        ("period = 0.002", "period = 0.0", "simulation.period"),
        ("duration = 6.0", "duration = 0.001", "simulation.duration"),
        ("log_every = 1", "log_every = 0", "simulation.log_every"),
        (
            "image_noise_std = 0.0",
            "image_noise_std = -1e-6",
            "simulation.image_noise_std",
        ),
        ("q_pc = 10.0", "q_pc = -1.0", "cost.q_pc"),
        ("r = 1.0", "r = 0.0", "cost.r"),
        ("r = 1.0", "r = [1.0, 1.0]", "cost.r"),
        ("rho = 6.5", "rho = -6.5", "cost.rho"),
        (
            "[passivity]",
            "[passivity]\ngains = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0]",
            "passivity.gains[11]",
        ),
        ("controller = \"rhc\"", "controller = \"pid\"", "controller"),
        ("kind = \"navigation\"", "kind = \"astar\"", "planner.kind"),
    ]);
}

#[test]
fn runs_too_long_to_hold_are_rejected_before_they_start() {
    let e = with("duration = 6.0", "duration = 1e6").unwrap_err();
    assert_eq!(e.path, "simulation.duration");
    let e = with("duration = 6.0", "duration = 10000.0").unwrap_err();
    assert_eq!(e.path, "simulation.log_every");
    assert!(e.reason.contains("log every k ≥"), "{e}");
    assert!(Scenario::from_toml_str(
        &SEED
            .replacen("duration = 6.0", "duration = 10000.0", 1)
            .replacen("log_every = 1", "log_every = 10", 1)
    )
    .is_ok());
}

#[test]
fn fewer_than_four_points_are_rejected() {
    let e = with(
        "points = [[0.1, 0.1, -0.1], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]]",
        "points = [[0.1, 0.1, -0.1], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0]]",
    )
    .unwrap_err();
    assert_eq!(e.path, "target.points");
    assert_eq!(
        err_path("[-0.1, -0.1, 0.0]", "[-0.1, 0.1, 0.0]"),
        "target.points[2]"
    );
}

#[test]
fn images_are_checked_against_the_field_of_view() {
    // The goal pushed sideways: its image leaves D.
    let e = with(
        "position = [-0.23, -0.3, -1.35]",
        "position = [-0.6, -0.3, -1.35]",
    )
    .unwrap_err();
    assert_eq!(e.path, "goal");
    // The object behind the camera.
    let e = with(
        "position = [0.2, 0.2, -1.35]",
        "position = [0.2, 0.2, 0.05]",
    )
    .unwrap_err();
    assert_eq!(e.path, "initial");
    // The initial image outside D is rejected only where the scenario asks for it.
    let out = "position = [0.5, 0.2, -1.35]";
    assert_eq!(err_path("position = [0.2, 0.2, -1.35]", out), "initial");
    let relaxed = SEED
        .replacen("position = [0.2, 0.2, -1.35]", out, 1)
        .replacen("require_in_view = true", "require_in_view = false", 1);
    // The navigation planner still needs its initial image inside D (Theorem 2) …
    assert_eq!(
        Scenario::from_toml_str(&relaxed).unwrap_err().path,
        "initial"
    );
    // … constant desired motion does not.
    let constant = relaxed.replacen("kind = \"navigation\"", "kind = \"constant\"", 1);
    assert!(Scenario::from_toml_str(&constant).is_ok());
}

#[test]
fn lemma_1_violation_names_the_pair_and_the_smallest_rho() {
    let e = with("rho = 6.5", "rho = 6.0").unwrap_err();
    assert_eq!(e.path, "cost.rho");
    assert!(
        e.reason.contains("q_pc") && e.reason.contains("6.324556"),
        "{e}"
    );
    let s = with("rho = 6.5", "rho = 6.0\nallow_lemma1_violation = true").unwrap();
    assert_eq!(s.warnings.len(), 1);
}

#[test]
fn rhc_parameters_are_range_checked() {
    assert_paths(&[
        ("steps = 10", "steps = 0", "rhc.steps"),
        ("kmax = 5", "kmax = 0", "rhc.kmax"),
        ("kmax = 5", "kmax = 121", "rhc.kmax"),
        ("zeta = 500.0", "zeta = 0.0", "rhc.zeta"),
        ("fd_step = 1e-6", "fd_step = -1e-6", "rhc.fd_step"),
        ("horizon = 0.02", "horizon = 0.0", "rhc.horizon"),
        ("alpha = 100.0", "alpha = nan", "rhc.alpha"),
        ("steps = 10", "steps = -3", "rhc.steps"),
    ]);
}

#[test]
fn planner_parameters_are_range_checked() {
    assert_paths(&[
        ("kappa = 1.0", "kappa = 0.0", "planner.kappa"),
        ("kappa = 1.0", "kappa = -1.0", "planner.kappa"),
        ("k_cd = 2e-5", "k_cd = 0.0", "planner.k_cd"),
        ("k_cd = 2e-5", "k_cd = nan", "planner.k_cd"),
        (
            "k_cd = 2e-5",
            "k_cd = 2e-5\nK_s = [[1.0, 0.0], [0.0, 1.0]]",
            "planner.K_s",
        ),
    ]);
    let eye = |n: usize, bad: Option<(usize, usize, f64)>| {
        let rows: Vec<String> = (0..n)
            .map(|i| {
                let r: Vec<String> = (0..n)
                    .map(|j| {
                        let v = match bad {
                            Some((a, b, v)) if (a, b) == (i, j) => v,
                            _ => f64::from(u8::from(i == j)),
                        };
                        format!("{v:?}")
                    })
                    .collect();
                format!("[{}]", r.join(", "))
            })
            .collect();
        format!("k_cd = 2e-5\nK_s = [{}]", rows.join(", "))
    };
    let ragged = eye(8, None).replacen("[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]", "[1.0, 0.0]", 1);
    assert_paths(&[
        // Not symmetric.
        ("k_cd = 2e-5", &eye(8, Some((0, 1, 0.5))), "planner.K_s"),
        // Not positive definite.
        ("k_cd = 2e-5", &eye(8, Some((3, 3, -1.0))), "planner.K_s"),
        // A ragged row.
        ("k_cd = 2e-5", &ragged, "planner.K_s[0]"),
    ]);
    assert!(with("k_cd = 2e-5", &eye(8, None)).is_ok());
    // Non-integer κ is fine.
    assert!(with("kappa = 1.0", "kappa = 1.5").is_ok());
}

#[test]
fn target_motion_kinds_are_checked() {
    let base = "[simulation]";
    let m = |body: &str| format!("[target.motion]\n{body}\n\n{base}");
    assert_paths(&[
        (base, &m("kind = \"wobbly\""), "target.motion.kind"),
        (base, &m("kind = \"constant\""), "target.motion.twist"),
        (
            base,
            &m("kind = \"static\"\ntwist = [0,0,0,0,0,0]"),
            "target.motion.twist",
        ),
        (
            base,
            &m("kind = \"piecewise\"\ntimes = [0.0, 1.0]\ntwists = [[0,0,0,0,0,0]]"),
            "target.motion.twists",
        ),
        (
            base,
            &m("kind = \"piecewise\"\ntimes = [0.0, 0.0]\ntwists = [[0,0,0,0,0,0],[0,0,0,0,0,0]]"),
            "target.motion.times[1]",
        ),
    ]);
    let s = with(
        base,
        &m("kind = \"piecewise\"\ntimes = [0.0, 1.0]\ntwists = [[0,0,0,0,0,0],[0.01,0,0,0,0,0]]"),
    )
    .unwrap();
    assert_eq!(s.target_motion.velocity(0.5)[0], 0.0);
    assert_eq!(s.target_motion.velocity(1.5)[0], 0.01);
    let s = with(
        base,
        &m("kind = \"sinusoidal\"\namplitude = [0.01,0,0,0,0,0]\nfrequency_hz = 0.5"),
    )
    .unwrap();
    assert!((s.target_motion.velocity(0.5)[0] - 0.01).abs() < 1e-15);
}

#[test]
fn a_scenario_survives_a_round_trip_through_toml() {
    let s = Scenario::from_toml_str(SEED).unwrap();
    let back = Scenario::from_toml_str(&s.to_toml_string()).unwrap();
    assert_eq!(back.spec, s.spec);
    // Every shipped scenario: the written spec reads back the same and is written the
    // same again, with no key the file left out (an absent key is `None`, not written).
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let s = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        let written = s.to_toml_string();
        let back = Scenario::from_toml_str(&written).unwrap();
        assert_eq!(back.spec, s.spec, "{path:?}");
        assert_eq!(back.to_toml_string(), written, "{path:?}");
        n += 1;
    }
    assert!(n >= 10, "{n} scenarios in {dir}");
    // The seed names no pixel key, no estimator and no limits: none is written back.
    let written = Scenario::from_toml_str(SEED).unwrap().to_toml_string();
    for absent in [
        "fx",
        "margin_px",
        "calibration_file",
        "estimator",
        "limits",
        "latency",
    ] {
        assert!(!written.contains(absent), "{absent} in {written}");
    }
    // A required key left out is still serde's error at that key.
    let e = with("horizon = 0.02\n", "").unwrap_err();
    assert_eq!(e.to_string(), "rhc.horizon: is required");
}

#[test]
fn values_in_effect_apply_the_checks_defaults() {
    let s = Scenario::from_toml_str(SEED).unwrap();
    let v = |p: &str| s.value_in_effect(p).unwrap();
    // The estimate falls back to the true initial pose.
    assert_eq!(v("initial.estimate_position"), v("initial.position"));
    assert_eq!(v("initial.position[2]"), serde_json::json!(-1.35));
    assert_eq!(v("rhc.max_residual"), serde_json::json!(1.0));
    assert_eq!(v("passivity.gains[11]"), serde_json::json!(3.25));
    assert_eq!(v("planner.K_s[3][3]"), serde_json::json!(1.0));
    assert_eq!(v("planner.K_s[3][2]"), serde_json::json!(0.0));
    assert_eq!(v("controller"), serde_json::json!("rhc"));
    let given = with(
        "position = [0.2, 0.2, -1.35]",
        "position = [0.2, 0.2, -1.35]\nestimate_position = [0.1, 0.2, -1.3]",
    )
    .unwrap();
    assert_eq!(
        given.value_in_effect("initial.estimate_position").unwrap(),
        serde_json::json!([0.1, 0.2, -1.3])
    );
    for bad in [
        "camera.focal_lenght",
        "target.points[9]",
        "cost.r[0]",
        "x.y",
        "initial.position[a]",
    ] {
        let e = s.value_in_effect(bad).unwrap_err();
        assert_eq!(e.path, bad);
        assert!(e.reason.contains("is not a field"), "{e}");
    }
}

#[test]
fn target_motion_errors_speak_of_keys_and_kinds() {
    let base = "[simulation]";
    let m = |body: &str| format!("[target.motion]\n{body}\n\n{base}");
    let e = with(base, &m("kind = \"wobbly\"")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "target.motion.kind: must be one of \"static\", \"constant\", \"piecewise\" or \"sinusoidal\", got \"wobbly\""
    );
    let e = with(base, &m("kind = \"constant\"")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "target.motion.twist: is required for kind = \"constant\""
    );
    let e = with(base, &m("kind = \"static\"\ntwist = [0,0,0,0,0,0]")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "target.motion.twist: does not apply to kind = \"static\""
    );
    let e = with(base, &m("twist = [0,0,0,0,0,0]")).unwrap_err();
    assert_eq!(e.path, "target.motion.kind");
    assert!(e.reason.starts_with("is required"), "{e}");
    let s = with(
        base,
        &m("kind = \"sinusoidal\"\namplitude = [0.01,0,0,0,0,0]\nfrequency_hz = 0.5\nphase = 0.25"),
    )
    .unwrap();
    let back = Scenario::from_toml_str(&s.to_toml_string()).unwrap();
    assert_eq!(back.spec, s.spec);
}

const SEED_PIXELS: &str = include_str!("../../../../scenarios/seed_pixels.toml");

fn pixels_with(replace: &str, by: &str) -> Result<Scenario, FieldError> {
    assert!(
        SEED_PIXELS.contains(replace),
        "seed_pixels.toml lacks {replace:?}"
    );
    Scenario::from_toml_str(&SEED_PIXELS.replacen(replace, by, 1))
}

#[test]
fn the_pixel_seed_is_the_metric_seed_in_normalized_coordinates() {
    let metric = Scenario::from_toml_str(SEED).unwrap();
    let pixel = Scenario::from_toml_str(SEED_PIXELS).unwrap();
    assert!(metric.intrinsics.is_none());
    assert!(pixel.intrinsics.is_some());
    let (cm, cp) = (metric.features.camera, pixel.features.camera);
    let l = cm.focal_length;
    assert_eq!(cp.focal_length, 1.0);
    for (a, b) in [(cm.fov_x, cp.fov_x), (cm.fov_y, cp.fov_y)] {
        assert!((a.0 / l - b.0).abs() < 1e-12 && (a.1 / l - b.1).abs() < 1e-12);
    }
    let (fm, fp) = (
        metric.image(&metric.g_co0).unwrap(),
        pixel.image(&pixel.g_co0).unwrap(),
    );
    for (a, b) in fm.iter().zip(&fp) {
        assert!((a / l - b).norm() < 1e-12, "{a} / λ vs {b}");
    }
    // k_cd,norm = k_cd,metric / λ² (the planner's k_cd J_L† ∇ϕ scales as 1/λ²).
    assert!((pixel.navigation.k_cd - metric.navigation.k_cd / (l * l)).abs() < 1e-12);
    // A pixel's noise is 1/fx (1/fy) in normalized coordinates.
    let noisy = pixels_with("image_noise_std = 0.0", "image_noise_std = 2.0").unwrap();
    let (sx, sy) = noisy.image_noise_xy();
    assert!((sx - 2.0 / 1113.0434782608697).abs() < 1e-15);
    assert!((sy - 2.0 / 738.4615384615386).abs() < 1e-15);
}

#[test]
fn pixel_camera_errors_name_the_field() {
    let e = pixels_with("cx = 319.5\n", "").unwrap_err();
    assert_eq!(e.path, "camera.cx");
    assert!(e.reason.contains("required for a pixel camera"), "{e}");
    let e = pixels_with("fx = 1113.0434782608697", "fx = -3.0").unwrap_err();
    assert_eq!(e.path, "camera.fx");
    let e = pixels_with("width = 640", "width = 640\nfocal_length = 0.008").unwrap_err();
    assert_eq!(e.path, "camera");
    assert!(
        e.reason.contains("not both") && e.reason.contains("focal_length"),
        "{e}"
    );
    let e = pixels_with("width = 640", "width = 640\nmargin_px = 300.0").unwrap_err();
    assert_eq!(e.path, "camera.margin_px");
    // Barrel distortion so strong that the polynomial folds back inside the sensor.
    let e = pixels_with("width = 640", "width = 640\nk1 = -1.0").unwrap_err();
    assert_eq!(e.path, "camera");
    assert!(e.reason.starts_with("the distortion"), "{e}");
    let e = pixels_with("width = 640", "width = 640\ncalibration_file = \"c.yaml\"").unwrap_err();
    assert_eq!(e.path, "camera.calibration_file");
    let e = with("focal_length = 0.008\n", "").unwrap_err();
    assert_eq!(e.path, "camera.focal_length");
    // A margin shrinks D: 10 px on each side of 640 leaves 620/640 of the width.
    let s = pixels_with("width = 640", "width = 640\nmargin_px = 10.0").unwrap();
    let full = Scenario::from_toml_str(SEED_PIXELS)
        .unwrap()
        .features
        .camera;
    let (a, b) = (s.features.camera.fov_x, full.fov_x);
    assert!(((a.1 - a.0) / (b.1 - b.0) - 620.0 / 640.0).abs() < 1e-12);
}

#[test]
fn target_feedforward_and_estimator_settings_are_checked() {
    let base = "[simulation]";
    let t = |body: &str| format!("[target.estimator]\n{body}\n\n{base}");
    assert_paths(&[
        (
            base,
            &t("measurement_std_v = -0.1"),
            "target.estimator.measurement_std_v",
        ),
        (base, &t("jerk_std_w = 0.0"), "target.estimator.jerk_std_w"),
    ]);
    assert!(err_path(base, &t("jerk_stdv = 1.0")).starts_with("target.estimator"));
    let pts = "[target]\n";
    let e = with(pts, "[target]\nfeedforward = \"guessed\"\n").unwrap_err();
    assert_eq!(e.path, "target.feedforward");
    assert!(
        e.reason.contains("\"none\", \"estimated\" or \"known\""),
        "{e}"
    );
    // Default: none, and the estimator's defaults in effect.
    let s = Scenario::from_toml_str(SEED).unwrap();
    assert_eq!(s.feedforward, FeedforwardKind::None);
    assert_eq!(
        s.value_in_effect("target.feedforward").unwrap(),
        serde_json::json!("none")
    );
    let s = with(pts, "[target]\nfeedforward = \"known\"\n").unwrap();
    assert_eq!(s.feedforward, FeedforwardKind::Known);
    let s = with(base, &t("jerk_std_v = 2.5")).unwrap();
    assert_eq!(s.target_estimator.jerk_std_v, 2.5);
    assert_eq!(
        s.value_in_effect("target.estimator.measurement_std_w")
            .unwrap(),
        serde_json::json!(TargetEstimatorSettings::default().measurement_std_w)
    );
}

/// `[limits]` (issue 13, item 1): a number bounds each axis alike, three bound them one
/// by one; a bad value gets one line naming the field.
#[test]
fn limits_are_read_and_checked() {
    use crate::control::limits::LimitMode;
    let lim = |body: &str| {
        let text = format!(
            "{}\n[limits]\n{body}\n",
            include_str!("../../../../scenarios/seed.toml")
        );
        Scenario::from_toml_str(&text)
    };
    let s = lim("v_max = 0.3\nw_max = [1.0, 2.0, 0.5]").unwrap();
    let l = s.limits.unwrap();
    assert_eq!(l.max.as_slice(), &[0.3, 0.3, 0.3, 1.0, 2.0, 0.5]);
    assert_eq!(l.mode, LimitMode::Bounded);
    assert_eq!(l.dummy_weight, crate::control::limits::DEFAULT_DUMMY_WEIGHT);
    assert_eq!(
        l.planner_share,
        crate::control::limits::DEFAULT_PLANNER_SHARE
    );
    let l = lim("v_max = 0.3\nplanner_share = 0.25").unwrap().limits;
    assert_eq!(l.unwrap().planner_share, 0.25);
    assert!(with("", "").unwrap().limits.is_none());
    let s = lim("v_max = 0.3\nw_max = 1\nmode = \"saturate\"\ndummy_weight = 0.5").unwrap();
    assert_eq!(s.limits.unwrap().mode, LimitMode::Saturate);
    for (body, path, reason) in [
        (
            "v_max = 0.0\nw_max = 1.0",
            "limits.v_max",
            "must be finite and positive, got 0",
        ),
        (
            "v_max = 0.3\nw_max = [1.0, -2.0, 1.0]",
            "limits.w_max[1]",
            "must be finite and positive, got -2",
        ),
        (
            "v_max = [0.3, 0.3]\nw_max = 1.0",
            "limits.v_max",
            "must be a number or 3 numbers (x, y, z), got 2 numbers",
        ),
        (
            "v_max = 0.3\nw_max = 1.0\nmode = \"clip\"",
            "limits.mode",
            "must be \"bounded\" or \"saturate\", got \"clip\"",
        ),
        (
            "v_max = 0.3\nw_max = 1.0\ndummy_weight = 0.0",
            "limits.dummy_weight",
            "must be positive, got 0",
        ),
        ("v_max = 1e400\nw_max = 1.0", "limits.v_max", ""),
        (
            "v_max = 0.3\nw_max = 1.0\nplanner_share = 0.0",
            "limits.planner_share",
            "must be in (0, 1], got 0",
        ),
        (
            "v_max = 0.3\nplanner_share = 1.5",
            "limits.planner_share",
            "must be in (0, 1], got 1.5",
        ),
        (
            "v_norm_max = -0.4",
            "limits.v_norm_max",
            "must be finite and positive, got -0.4",
        ),
        (
            "v_max = 0.3\nw_norm_max = nan",
            "limits.w_norm_max",
            "must be finite and positive, got NaN",
        ),
        (
            "w_norm_max = inf",
            "limits.w_norm_max",
            "must be finite and positive, got inf",
        ),
        (
            "v_max = [0.3, inf, 0.3]",
            "limits.v_max[1]",
            "must be finite and positive, got inf",
        ),
        (
            "mode = \"saturate\"",
            "limits",
            "needs at least one bound: v_max, w_max, v_norm_max or w_norm_max",
        ),
    ] {
        assert_field_error(lim(body), path, reason, body);
    }
    // Either kind alone, or both: an absent bound is infinite.
    let l = lim("w_max = 1.0").unwrap().limits.unwrap();
    assert_eq!(l.max[0], f64::INFINITY);
    assert_eq!(l.norm_max, [f64::INFINITY; 2]);
    let l = lim("v_norm_max = 0.4").unwrap().limits.unwrap();
    assert!(l.max.iter().all(|m| *m == f64::INFINITY));
    assert_eq!(l.norm_max, [0.4, f64::INFINITY]);
    let l = lim("v_max = 0.3\nv_norm_max = 0.4\nw_norm_max = 1.5")
        .unwrap()
        .limits
        .unwrap();
    assert_eq!(
        (l.max[2], l.max[3], l.norm_max),
        (0.3, f64::INFINITY, [0.4, 1.5])
    );
    let e = lim("v_max = 1.0\nw_max = 1.0\nv_norm = 2.0").unwrap_err();
    assert!(e.to_string().contains("v_norm"), "{e}");
}

/// Every named choice is a serde enum: an unknown name is serde's error at the key,
/// with the names the enum knows (no table of them kept beside it).
#[test]
fn choices_name_the_key_and_every_name_the_enum_knows() {
    let reason = |replace: &str, by: &str| {
        let e = with(replace, by).expect_err("expected an error");
        format!("{}: {}", e.path, e.reason)
    };
    assert_eq!(
        reason("controller = \"rhc\"", "controller = \"pid\""),
        "controller: must be one of \"rhc\", \"passivity\", \"ibvs\", \"pbvs\" or \"vpc\", got \"pid\""
    );
    assert_eq!(
        reason("kind = \"navigation\"", "kind = \"astar\""),
        "planner.kind: must be \"navigation\" or \"constant\", got \"astar\""
    );
    assert_eq!(
        reason("kind = \"navigation\"", ""),
        "planner.kind: is required"
    );
    assert_eq!(
        reason("[target]\n", "[target]\nfeedforward = \"guessed\"\n"),
        "target.feedforward: must be one of \"none\", \"estimated\" or \"known\", got \"guessed\""
    );
    assert_eq!(
        reason("[rhc]", "[ibvs]\ninteraction = \"median\"\n\n[rhc]"),
        "ibvs.interaction: must be one of \"current\", \"desired\" or \"mean\", got \"median\""
    );
    assert_eq!(
        reason("[rhc]", "[pbvs]\npose = \"gps\"\n\n[rhc]"),
        "pbvs.pose: must be \"observer\" or \"pnp\", got \"gps\""
    );
    // `constant` still takes (and checks) the navigation keys.
    let constant = SEED.replacen("kind = \"navigation\"", "kind = \"constant\"", 1);
    let s = Scenario::from_toml_str(&constant.replacen("kappa = 1.0", "kappa = 3.0", 1)).unwrap();
    assert_eq!(s.desired, DesiredKind::Constant);
    assert_eq!(s.navigation.kappa, 3.0);
    let e = Scenario::from_toml_str(&constant.replacen("kappa = 1.0", "kappa = -1.0", 1));
    assert_eq!(e.unwrap_err().path, "planner.kappa");
}
