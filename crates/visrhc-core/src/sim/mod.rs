//! The closed-loop simulator (paper Sec. VI): the servo loop of [`crate::servo`]
//! around a kinematic eye-in-hand camera, with a zero-order hold of every input over
//! the control period δ.
//!
//! Per control sample `t_k = k δ`: the plant's camera measures `f` (eq. 3, plus seeded
//! noise), the servo loop computes `V_wc` (Figs. 2–3), the sample is logged and scored,
//! then plant (eq. 2), observer (eq. 4) and desired motion move over δ on the group.
//! A fault (a point reaching the image plane, a non-finite value) stops the run; the
//! result still carries the log and the metrics up to the fault, with the fault named
//! in `status`.

pub mod log;
pub mod metrics;
pub mod plant;

use std::time::Instant;

use nalgebra::Vector2;

use crate::camera::ProjectionFault;
use crate::control::passivity::PassivityController;
use crate::control::rhc::RhcController;
use crate::planner::{DesiredMotion, NavigationPlanner};
use crate::scenario::{ControllerKind, Scenario, ScenarioError};
use crate::servo::{Controller, ServoFault, ServoLoop};

pub use log::Log;
pub use metrics::{Metrics, MetricsAccumulator, PlannerMetrics, RunSummary};
use plant::{Measurement, Plant};

/// The desired-motion choice of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DesiredKind {
    /// The image-space navigation-function planner (Sec. V).
    Navigation,
    /// `g_cd ≡ g_cdf` (the paper's "previous method").
    Constant,
}

impl DesiredKind {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "navigation" => Some(Self::Navigation),
            "constant" => Some(Self::Constant),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Navigation => "navigation",
            Self::Constant => "constant",
        }
    }

    /// What the scenario asks for: its `[planner]` kind, else constant.
    pub fn of(s: &Scenario) -> Self {
        s.spec
            .planner
            .as_ref()
            .and_then(|p| Self::parse(&p.kind))
            .unwrap_or(Self::Constant)
    }
}

/// Overrides of a scenario's choices for one run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimOptions {
    pub controller: Option<ControllerKind>,
    pub desired: Option<DesiredKind>,
}

/// A finished (or faulted) run.
#[derive(Debug, Clone)]
pub struct SimResult {
    pub metrics: Metrics,
    pub log: Log,
}

/// How often the progress callback is called (control steps).
pub const PROGRESS_EVERY: usize = 250;

fn build_controller(s: &Scenario, kind: ControllerKind) -> Result<Controller, ScenarioError> {
    match kind {
        ControllerKind::Passivity => Ok(Controller::Passivity(PassivityController::new(
            s.passivity_gains,
        ))),
        ControllerKind::Rhc => {
            let settings = s.rhc_settings().ok_or_else(|| {
                ScenarioError::new("rhc", "the rhc controller needs an [rhc] table")
            })?;
            RhcController::new(settings, s.weights, s.spec.simulation.period)
                .map(|c| Controller::Rhc(Box::new(c)))
                .map_err(|e| ScenarioError::new(format!("rhc.{}", e.field), e.reason))
        }
    }
}

fn build_desired(s: &Scenario, kind: DesiredKind) -> Result<DesiredMotion, ScenarioError> {
    match kind {
        DesiredKind::Constant => Ok(DesiredMotion::Constant { g_cdf: s.g_cdf }),
        // g_cd(0) = ḡ_co(0) (SPEC.md, Sec. V).
        DesiredKind::Navigation => NavigationPlanner::new(
            s.camera,
            s.points.clone(),
            s.g_cdf,
            s.g_co0_estimate,
            s.navigation_settings(),
        )
        .map(DesiredMotion::Navigation)
        .map_err(|e| ScenarioError::new(e.field, e.message)),
    }
}

fn planner_metrics(d: &DesiredMotion) -> Option<PlannerMetrics> {
    d.status().map(|st| PlannerMetrics {
        stalled: st.stalled.is_some(),
        stall_time_s: st.stalled.map(|s| s.0),
        stall_phi: st.stalled.map(|s| s.1),
        final_phi: st.phi,
        phi_monotone: st.phi_monotone,
        desired_always_in_view: st.always_in_view,
    })
}

/// The servo loop of a scenario (Fig. 3 without the plant): what runs on a robot,
/// fed with measured features every control period.
pub fn servo_loop(s: &Scenario, opts: SimOptions) -> Result<ServoLoop, ScenarioError> {
    let controller_kind = opts.controller.unwrap_or(s.controller);
    let desired_kind = opts.desired.unwrap_or_else(|| DesiredKind::of(s));
    Ok(ServoLoop::new(
        s.camera,
        s.points.clone(),
        s.depth_sign,
        s.g_co0_estimate,
        build_desired(s, desired_kind)?,
        build_controller(s, controller_kind)?,
        s.weights,
    ))
}

/// Runs a scenario. `progress(step, total)` is called every [`PROGRESS_EVERY`] steps;
/// returning `false` cancels the run (status `cancelled`, results so far kept).
pub fn simulate_with_progress(
    s: &Scenario,
    opts: SimOptions,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<SimResult, ScenarioError> {
    let controller_kind = opts.controller.unwrap_or(s.controller);
    let desired_kind = opts.desired.unwrap_or_else(|| DesiredKind::of(s));
    let mut servo = servo_loop(s, opts)?;
    let sim = &s.spec.simulation;
    let dt = sim.period;
    let n = s.num_steps();
    let m = s.num_points();
    let log_every = sim.log_every;

    let mut plant = Plant::new(s.g_co0, s.target_motion.clone());
    let mut camera = Measurement::new(
        s.camera,
        s.points.clone(),
        s.depth_sign,
        sim.image_noise_std,
        sim.seed,
    );
    let mut log = Log::with_capacity(m, n / log_every + 2);
    let mut acc = MetricsAccumulator::new(s.camera, s.g_cdf, n + 1);
    let mut f_cd = vec![Vector2::zeros(); m];
    let has_solver = controller_kind == ControllerKind::Rhc;

    let mut status = ("ok", String::new());
    for k in 0..=n {
        let t = k as f64 * dt;
        if k > 0 && k % PROGRESS_EVERY == 0 && !progress(k, n) {
            status = ("cancelled", format!("cancelled at t = {t:.4} s"));
            break;
        }
        if let Err(fault) = camera.measure(plant.pose()) {
            status = match fault {
                ProjectionFault::ReachedImagePlane { index, z } => (
                    "image_plane",
                    format!("feature {index} reached or crossed the image plane at t = {t:.4} s (z = {z:.3e} m)"),
                ),
                ProjectionFault::NonFinite { index } => (
                    "non_finite",
                    format!("feature {index} is not finite at t = {t:.4} s"),
                ),
            };
            break;
        }
        let started = Instant::now();
        let out = match servo.step(t, camera.measured()) {
            Ok(o) => o,
            Err(ServoFault::Estimate(ProjectionFault::ReachedImagePlane { index, z })) => {
                status = (
                    "estimate_image_plane",
                    format!("the estimate put feature {index} on the image plane at t = {t:.4} s (z = {z:.3e} m)"),
                );
                break;
            }
            Err(ServoFault::Estimate(ProjectionFault::NonFinite { index })) => {
                status = (
                    "non_finite",
                    format!("estimated feature {index} is not finite at t = {t:.4} s"),
                );
                break;
            }
            Err(ServoFault::NonFinite(what)) => {
                status = (
                    "non_finite",
                    format!("{what} is not finite at t = {t:.4} s"),
                );
                break;
            }
        };
        let micros = started.elapsed().as_secs_f64() * 1e6;
        if has_solver {
            acc.solver_update(micros, out.control.residual, out.control.fallback);
        }
        let l = servo.weights().stage_cost(&out.error, &out.control.u);
        acc.sample(t, plant.pose(), servo.observer().estimate(), camera.truth());
        if k % log_every == 0 || k == n {
            let have_cd = s
                .camera
                .project_into(&out.g_cd, &s.points, s.depth_sign, &mut f_cd)
                .is_ok();
            if !have_cd {
                f_cd.iter_mut().for_each(|p| *p = Vector2::repeat(f64::NAN));
            }
            log.push(&log::Sample {
                t,
                f: camera.truth(),
                f_bar: servo.observer().estimated_features(),
                f_cd: &f_cd,
                g_co: plant.pose(),
                g_co_est: servo.observer().estimate(),
                out: &out,
                energy: out.error.energy(),
                stage_cost: l,
                phi: out.phi,
            });
        }
        if k == n {
            break;
        }
        acc.add_cost(l, dt);
        plant.advance(t, &out.v_wc, dt);
        servo.advance(&out, dt);
    }

    let metrics = acc.finish(RunSummary {
        status: status.0,
        status_detail: status.1,
        controller: controller_kind.name(),
        desired_motion: desired_kind.name(),
        steps: n,
        warnings: s.warnings.clone(),
        solver: has_solver,
        planner: planner_metrics(servo.desired()),
    });
    Ok(SimResult { metrics, log })
}

/// Runs a scenario to the end.
pub fn simulate(s: &Scenario, opts: SimOptions) -> Result<SimResult, ScenarioError> {
    simulate_with_progress(s, opts, &mut |_, _| true)
}
