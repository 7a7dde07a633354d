//! The checks of the controllers' and the desired motion's tables: the cost weights
//! (Lemma 1), `[rhc]`, the planner, the target feed-forward, the baselines' `[ibvs]`,
//! `[pbvs]` and `[vpc]`, and `[limits]`. Each turns its [`super::spec`] type into the
//! checked settings the blocks use, or a [`FieldError`] naming the field.

use nalgebra::DMatrix;

use super::checks::*;
use super::spec::*;
use super::{ControllerKind, FeedforwardKind};
use crate::control::ibvs::{AdaptiveGain, IbvsSettings, SpeedCap};
use crate::control::limits::{LimitMode, TwistLimits, DEFAULT_DUMMY_WEIGHT, DEFAULT_PLANNER_SHARE};
use crate::control::pbvs::PbvsSettings;
use crate::control::rhc::RhcSettings;
use crate::control::vpc::VpcSettings;
use crate::control::vpc_problem::VPC_POINTS;
use crate::control::CostWeights;
use crate::error_system::Vector12;
use crate::field_error::{num, FieldError};
use crate::lie::Twist;
use crate::planner::NavigationSettings;
use crate::solver::cgmres::{CgmresSettings, Horizon, DEFAULT_GMRES_RTOL};
use crate::target_estimator::TargetEstimatorSettings;

const INPUT_NAMES: [&str; 12] = [
    "v_c,x", "v_c,y", "v_c,z", "ω_c,x", "ω_c,y", "ω_c,z", "v_e,x", "v_e,y", "v_e,z", "ω_e,x",
    "ω_e,y", "ω_e,z",
];
const STATE_WEIGHT_NAMES: [&str; 4] = ["q_pc", "q_rc", "q_pe", "q_re"];

pub(super) fn check_cost(
    c: &CostSpec,
    warnings: &mut Vec<String>,
) -> Result<CostWeights, FieldError> {
    for (name, v) in STATE_WEIGHT_NAMES
        .iter()
        .zip([c.q_pc, c.q_rc, c.q_pe, c.q_re])
    {
        nonnegative(&format!("cost.{name}"), v)?;
        if v != 0.0 {
            weight(&format!("cost.{name}"), v)?;
        }
    }
    let r = match &c.r {
        InputWeights::One(v) => Vector12::repeat(weight("cost.r", *v)?),
        InputWeights::Each(v) => {
            let r = Vector12::from_column_slice(&v.0);
            each("cost.r", r.as_slice(), weight)?;
            r
        }
    };
    let rho = weight("cost.rho", c.rho)?;
    let w = CostWeights {
        q_pc: c.q_pc,
        q_rc: c.q_rc,
        q_pe: c.q_pe,
        q_re: c.q_re,
        r,
        rho,
    };
    if let Some((i, q, ri, need)) = w.lemma1_violation() {
        let need = lemma1_suggestion(need, &w);
        let msg = format!(
            "Lemma 1 needs ρ² ≥ 4 q r for every weight pair; {} = {q} with r[{i}] ({}) = {ri} gives 4qr = {}, but ρ² = {}; the smallest ρ that passes, rounded up, is {need}",
            STATE_WEIGHT_NAMES[i / 3],
            INPUT_NAMES[i],
            4.0 * q * ri,
            rho * rho
        );
        if c.allow_lemma1_violation {
            warnings.push(format!("cost.rho: {msg} (allowed by cost.allow_lemma1_violation; stability is not guaranteed)"));
        } else {
            return Err(FieldError::new(
                "cost.rho",
                format!("{msg} (or set cost.allow_lemma1_violation = true)"),
            ));
        }
    }
    Ok(w)
}

/// `need` (the smallest ρ with ρ² ≥ 4qr for every pair) rounded up to six decimals, as
/// text, such that the rounded value itself passes Lemma 1 when written back.
pub(super) fn lemma1_suggestion(need: f64, w: &CostWeights) -> String {
    let mut micro = (need * 1e6).ceil();
    loop {
        let text = format!("{:.6}", micro / 1e6);
        let rho: f64 = text.parse().unwrap_or(f64::INFINITY);
        if (CostWeights { rho, ..*w }).lemma1_violation().is_none() || !rho.is_finite() {
            return text;
        }
        micro += 1.0;
    }
}

/// The checked settings of an `[rhc]` table at control period `period`.
pub(super) fn check_rhc(r: &RhcSpec, period: f64) -> Result<RhcSettings, FieldError> {
    let settings = RhcSettings {
        solver: CgmresSettings {
            horizon: Horizon {
                t_f: r.horizon,
                alpha: r.alpha,
            },
            steps: r.steps,
            zeta: r.zeta,
            fd_step: r.fd_step,
            kmax: r.kmax,
            gmres_rtol: r.gmres_rtol.unwrap_or(DEFAULT_GMRES_RTOL),
            sampling_period: period,
        },
        max_residual: r
            .max_residual
            .unwrap_or(RhcSettings::default().max_residual),
        newton_init: r.newton_init,
    };
    // The solver's own rules (N ≥ 1, 1 ≤ kmax ≤ 12N, 0 ≤ gmres_rtol < 1, ζ, h, T_f > 0,
    // all finite) …
    // (12 inputs: u = [u_c; u_e])
    settings.validate(12).map_err(|e| e.within("rhc"))?;
    // … and a bound on the memory a horizon may take.
    if r.steps > 1000 {
        return Err(FieldError::new(
            "rhc.steps",
            format!("must be ≤ 1000, got {}", r.steps),
        ));
    }
    Ok(settings)
}

/// The planner settings of a `[planner]` table; `K_s` rows are checked for shape here,
/// the values by [`NavigationSettings::validate`].
pub(super) fn navigation_settings(
    p: &PlannerSpec,
    m: usize,
) -> Result<NavigationSettings, FieldError> {
    let d = NavigationSettings::default();
    let k_s = match &p.k_s {
        None => None,
        Some(rows) => {
            let n = 2 * m;
            if rows.len() != n {
                return Err(FieldError::new(
                    "planner.K_s",
                    format!(
                        "must be {n}×{n} (2m × 2m for m = {m} features), got {} rows",
                        rows.len()
                    ),
                ));
            }
            for (i, r) in rows.iter().enumerate() {
                if r.len() != n {
                    return Err(FieldError::new(
                        format!("planner.K_s[{i}]"),
                        format!(
                            "must have {n} entries (2m for m = {m} features), got {}",
                            r.len()
                        ),
                    ));
                }
                finite_all(&format!("planner.K_s[{i}]"), r)?;
            }
            Some(DMatrix::from_fn(n, n, |i, j| rows[i][j]))
        }
    };
    let s = NavigationSettings {
        kappa: p.kappa.unwrap_or(d.kappa),
        k_cd: p.k_cd.unwrap_or(d.k_cd),
        k_s,
        stall_gradient_tol: p.stall_gradient_tol.unwrap_or(d.stall_gradient_tol),
        stall_phi_goal: p.stall_phi_goal.unwrap_or(d.stall_phi_goal),
        monotone_tol: p.monotone_tol.unwrap_or(d.monotone_tol),
        stall_window_s: p.stall_window_s.unwrap_or(d.stall_window_s),
        stall_min_decrease: p.stall_min_decrease.unwrap_or(d.stall_min_decrease),
        escape_tries: p.escape_tries.unwrap_or(d.escape_tries),
        escape_seed: p.escape_seed.unwrap_or(d.escape_seed),
    };
    s.validate(m)?;
    Ok(s)
}

/// `"a", "b" or "c"`.
pub(super) fn quoted<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let v: Vec<String> = names.map(|n| format!("{n:?}")).collect();
    match v.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

/// `target.feedforward` and `[target.estimator]`: the kind, and the filter's noise
/// settings (defaults where silent), each field finite and positive.
pub(super) fn check_feedforward(
    t: &TargetSpec,
) -> Result<(FeedforwardKind, TargetEstimatorSettings), FieldError> {
    let kind = t.feedforward.unwrap_or(FeedforwardKind::None);
    // The filter runs only when its estimate is fed forward: its settings would be
    // silently unused with any other kind.
    if t.estimator.is_some() && kind != FeedforwardKind::Estimated {
        return Err(FieldError::new(
            "target.estimator",
            format!(
                "applies only with target.feedforward = \"estimated\", got {:?}",
                kind.name()
            ),
        ));
    }
    let d = TargetEstimatorSettings::default();
    let settings = match &t.estimator {
        None => d,
        Some(e) => TargetEstimatorSettings {
            jerk_std_v: e.jerk_std_v.unwrap_or(d.jerk_std_v),
            jerk_std_w: e.jerk_std_w.unwrap_or(d.jerk_std_w),
            measurement_std_v: e.measurement_std_v.unwrap_or(d.measurement_std_v),
            measurement_std_w: e.measurement_std_w.unwrap_or(d.measurement_std_w),
        },
    };
    settings
        .validate()
        .map_err(|e| e.within("target.estimator"))?;
    Ok((kind, settings))
}

/// The VPC's prediction model is written for four points (its state is their
/// camera-frame positions, 12 numbers): with `controller = "vpc"` any other count of
/// feature points (`m`; from `target.tags` when `tags`) cannot run and is refused.
pub(super) fn check_vpc_points(
    controller: ControllerKind,
    m: usize,
    tags: bool,
) -> Result<(), FieldError> {
    if controller == ControllerKind::Vpc && m != VPC_POINTS {
        let field = if tags { "target.tags" } else { "target.points" };
        return Err(FieldError::new(
            field,
            format!("controller = \"vpc\" predicts exactly {VPC_POINTS} feature points, got {m}"),
        ));
    }
    Ok(())
}

/// The checked `[ibvs]` table; the defaults of [`IbvsSettings`] where it is absent or silent.
pub(super) fn check_ibvs(spec: Option<&IbvsSpec>) -> Result<IbvsSettings, FieldError> {
    let d = IbvsSettings::default();
    let Some(t) = spec else { return Ok(d) };
    let settings = IbvsSettings {
        gain: t.gain.unwrap_or(d.gain),
        interaction: t.interaction.unwrap_or(d.interaction),
        adaptive: t.adaptive.as_ref().map(|a| AdaptiveGain {
            at_zero: a.at_zero,
            at_infinity: a.at_infinity,
            slope_at_zero: a.slope_at_zero,
        }),
        cap: SpeedCap {
            max_linear_speed: t.max_linear_speed,
            max_angular_speed: t.max_angular_speed,
            max_per_axis: None,
        },
    };
    settings.validate().map_err(|e| e.within("ibvs"))?;
    Ok(settings)
}

/// The checked `[pbvs]` table; the defaults of [`PbvsSettings`] where it is absent or silent.
pub(super) fn check_pbvs(spec: Option<&PbvsSpec>) -> Result<PbvsSettings, FieldError> {
    let d = PbvsSettings::default();
    let Some(t) = spec else { return Ok(d) };
    let settings = PbvsSettings {
        gain: t.gain.unwrap_or(d.gain),
        cap: SpeedCap {
            max_linear_speed: t.max_linear_speed,
            max_angular_speed: t.max_angular_speed,
            max_per_axis: None,
        },
        pose: t.pose.unwrap_or(d.pose),
    };
    settings.validate().map_err(|e| e.within("pbvs"))?;
    Ok(settings)
}

/// The checked `[vpc]` table at control period `period`; the defaults of
/// [`VpcSettings`] where it is absent or silent.
pub(super) fn check_vpc(spec: Option<&VpcSpec>, period: f64) -> Result<VpcSettings, FieldError> {
    let mut s = VpcSettings::default();
    s.guard.solver.sampling_period = period;
    let Some(t) = spec else {
        s.validate().map_err(|e| e.within("vpc"))?;
        return Ok(s);
    };
    let o = &mut s.guard.solver;
    o.horizon.t_f = t.horizon.unwrap_or(o.horizon.t_f);
    o.horizon.alpha = t.alpha.unwrap_or(o.horizon.alpha);
    o.steps = t.steps.unwrap_or(o.steps);
    o.zeta = t.zeta.unwrap_or(o.zeta);
    o.fd_step = t.fd_step.unwrap_or(o.fd_step);
    o.kmax = t.kmax.unwrap_or(o.kmax);
    o.gmres_rtol = t.gmres_rtol.unwrap_or(o.gmres_rtol);
    let w = &mut s.weights;
    w.q = t.q.unwrap_or(w.q);
    if let Some(r) = &t.r {
        w.r = nalgebra::Vector6::from_column_slice(&r.0);
    }
    w.terminal = t.terminal_weight.unwrap_or(w.terminal);
    w.pose_stage = t.pose_weight.unwrap_or(w.pose_stage);
    w.pose_terminal = t.pose_terminal_weight.unwrap_or(w.pose_terminal);
    w.barrier = t.barrier_weight.unwrap_or(w.barrier);
    w.relaxation = t.relaxation.unwrap_or(w.relaxation);
    let g = &mut s.guard;
    g.max_residual = t.max_residual.unwrap_or(g.max_residual);
    g.newton_init = t.newton_init.unwrap_or(g.newton_init);
    s.validate().map_err(|e| e.within("vpc"))?;
    if s.guard.solver.steps > 1000 {
        return Err(FieldError::new(
            "vpc.steps",
            format!("must be ≤ 1000, got {}", s.guard.solver.steps),
        ));
    }
    Ok(s)
}

/// The checked `[limits]` table (`None` without one): at least one of `v_max`,
/// `w_max`, `v_norm_max`, `w_norm_max`; an absent bound is infinite.
pub(super) fn check_limits(spec: Option<&LimitsSpec>) -> Result<Option<TwistLimits>, FieldError> {
    let Some(t) = spec else { return Ok(None) };
    let positive = |name: &str, m: f64| {
        if m.is_finite() && m > 0.0 {
            Ok(m)
        } else {
            Err(FieldError::new(
                format!("limits.{name}"),
                format!("must be finite and positive, got {}", num(m)),
            ))
        }
    };
    let mut max = Twist::repeat(f64::INFINITY);
    for (o, name, b) in [(0, "v_max", &t.v_max), (3, "w_max", &t.w_max)] {
        match b {
            None => {}
            Some(AxisBound::One(m)) => {
                max.fixed_rows_mut::<3>(o).fill(positive(name, *m)?);
            }
            Some(AxisBound::Each(v)) => {
                for (j, m) in v.iter().enumerate() {
                    max[o + j] = positive(&format!("{name}[{j}]"), *m)?;
                }
            }
        }
    }
    let mut norm_max = [f64::INFINITY; 2];
    for (k, name, b) in [
        (0, "v_norm_max", t.v_norm_max),
        (1, "w_norm_max", t.w_norm_max),
    ] {
        if let Some(m) = b {
            norm_max[k] = positive(name, m)?;
        }
    }
    if t.v_max.is_none() && t.w_max.is_none() && t.v_norm_max.is_none() && t.w_norm_max.is_none() {
        return Err(FieldError::new(
            "limits",
            "needs at least one bound: v_max, w_max, v_norm_max or w_norm_max",
        ));
    }
    let mode = t.mode.unwrap_or(LimitMode::Bounded);
    let limits = TwistLimits {
        max,
        norm_max,
        mode,
        dummy_weight: t.dummy_weight.unwrap_or(DEFAULT_DUMMY_WEIGHT),
        planner_share: t.planner_share.unwrap_or(DEFAULT_PLANNER_SHARE),
    };
    limits.validate().map_err(|e| e.within("limits"))?;
    Ok(Some(limits))
}
