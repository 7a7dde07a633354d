//! The visual motion observer (paper Sec. II-C, eqs. 4–8).
//!
//! It keeps the estimate `ḡ_co` of the camera-to-object pose. From the measured
//! features `f` it forms the estimation error vector `e_e = J_e†(ḡ_co)(f − f̄)`
//! (eq. 6, with `J_e = J_L` by Remark 2) and it moves as
//! `ḡ̇_co = ḡ_co V̄^`, `V̄ = −Ad(ḡ_co⁻¹) V_wc + u_e` (eq. 4), driven by the input
//! `u_e` (`u_e = K_e e_e` in the passivity variant, eq. 8, or the receding horizon law).

use nalgebra::Vector2;

use crate::camera::{FeatureModel, ProjectionFault};
use crate::lie::{Pose, Twist};

/// The observer state and its preallocated buffers.
#[derive(Clone, Debug)]
pub struct VisualMotionObserver {
    estimate: Pose,
    f_bar: Vec<Vector2<f64>>,
    residual: Vec<Vector2<f64>>,
}

impl VisualMotionObserver {
    /// An observer for `m` features starting from the estimate `ḡ_co(0)`.
    pub fn new(initial_estimate: Pose, m: usize) -> Self {
        Self {
            estimate: initial_estimate,
            f_bar: vec![Vector2::zeros(); m],
            residual: vec![Vector2::zeros(); m],
        }
    }

    /// The estimate `ḡ_co`.
    pub fn estimate(&self) -> &Pose {
        &self.estimate
    }

    /// The estimated features `f̄ = f(ḡ_co)` of the last [`Self::estimation_error`].
    pub fn estimated_features(&self) -> &[Vector2<f64>] {
        &self.f_bar
    }

    /// The predicted image `f̄ = f(ḡ_co)` alone, for a sample with no measurement (its
    /// innovation is zero); read it with [`Self::estimated_features`].
    pub fn predict_features(&mut self, model: &FeatureModel) -> Result<(), ProjectionFault> {
        model.project_into(&self.estimate, &mut self.f_bar)
    }

    /// Eq. 6: `e_e = J_L†(ḡ_co)(f − f̄)`, with a rank-safe pseudo-inverse.
    pub fn estimation_error(
        &mut self,
        model: &FeatureModel,
        measured: &[Vector2<f64>],
    ) -> Result<Twist, ProjectionFault> {
        model.project_into(&self.estimate, &mut self.f_bar)?;
        for ((r, f), fb) in self.residual.iter_mut().zip(measured).zip(&self.f_bar) {
            *r = f - fb;
        }
        Ok(model.pinv_apply(&self.estimate, &self.residual))
    }

    /// Eq. 6 from the visible features only (`visible[i]` false: feature `i` was not
    /// measured and its entry of `measured` is ignored).
    pub fn estimation_error_visible(
        &mut self,
        model: &FeatureModel,
        measured: &[Vector2<f64>],
        visible: &[bool],
    ) -> Result<Twist, ProjectionFault> {
        model.project_into(&self.estimate, &mut self.f_bar)?;
        for (((r, f), fb), &v) in self
            .residual
            .iter_mut()
            .zip(measured)
            .zip(&self.f_bar)
            .zip(visible)
        {
            *r = if v { f - fb } else { Vector2::zeros() };
        }
        Ok(model.pinv_apply_visible(&self.estimate, &self.residual, visible))
    }

    /// Eq. 4 over one hold period `dt` with `V_wc` and `u_e` constant:
    /// `ḡ̇ = −V_wc^ ḡ + ḡ u_e^`, whose left and right factors commute, so the exact
    /// solution is `ḡ ← exp(−V_wc^ dt) ḡ exp(u_e^ dt)`.
    pub fn propagate(&mut self, v_wc: &Twist, u_e: &Twist, dt: f64) {
        let left = Pose::exp(&(v_wc * -dt));
        let right = Pose::exp(&(u_e * dt));
        self.estimate = left.compose(&self.estimate).compose(&right);
        self.estimate.renormalize();
    }
}

/// The standard compensation of a measurement delay of `n` control periods: the
/// observer runs at the capture time `t − nδ` of the measurements it gets, and the
/// current estimate is predicted from it by replaying the camera commands `V_wc`
/// stored over the delay, with `u_e = 0` (eq. 4's flow with only the camera's motion):
/// `ḡ_co(t) = exp(−V_wc,k−1^ δ) ⋯ exp(−V_wc,k−n^ δ) ḡ_co(t − nδ)`.
///
/// Before `t = 0` the camera is taken to be at rest, so the history starts with `n`
/// zero commands. The buffer is allocated once, here; every call after is
/// allocation-free.
#[derive(Clone, Debug)]
pub struct DelayCompensation {
    /// The last `n` commands, oldest at `head`.
    commands: Vec<Twist>,
    head: usize,
    dt: f64,
    /// The current estimate predicted over the delay.
    current: Pose,
}

impl DelayCompensation {
    /// A compensation of `periods` control periods of `dt` each, the observer's estimate
    /// starting at `initial_estimate`.
    pub fn new(periods: usize, dt: f64, initial_estimate: Pose) -> Self {
        Self {
            commands: vec![Twist::zeros(); periods],
            head: 0,
            dt,
            current: initial_estimate,
        }
    }

    /// The delay in control periods.
    pub fn periods(&self) -> usize {
        self.commands.len()
    }

    /// The command applied at the capture time of the measurements now arriving, the one
    /// the delayed observer moves with (zero with no delay).
    pub fn oldest(&self) -> Twist {
        self.commands
            .get(self.head)
            .copied()
            .unwrap_or_else(Twist::zeros)
    }

    /// Predicts the current estimate from the delayed one by replaying the stored
    /// commands, oldest first.
    pub fn predict(&mut self, delayed: &Pose) -> &Pose {
        let n = self.commands.len();
        let mut g = *delayed;
        for i in 0..n {
            let v = self.commands[(self.head + i) % n];
            g = Pose::exp(&(v * -self.dt)).compose(&g);
        }
        g.renormalize();
        self.current = g;
        &self.current
    }

    /// The current estimate of the last [`Self::predict`].
    pub fn current(&self) -> &Pose {
        &self.current
    }

    /// Stores the command held over the period now starting (dropping the oldest).
    pub fn push(&mut self, v_wc: &Twist) {
        let n = self.commands.len();
        if n > 0 {
            self.commands[self.head] = *v_wc;
            self.head = (self.head + 1) % n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_fixtures::{seed_camera, seed_points};
    use nalgebra::Vector3;

    /// The plant's own flow of eq. 2 with a still target, `ġ_co = −V_wc^ g_co`, held
    /// over each period: `g ← exp(−V δ) g`.
    fn plant_step(g: &Pose, v: &Twist, dt: f64) -> Pose {
        Pose::exp(&(v * -dt)).compose(g)
    }

    /// Replaying the stored commands from the pose at the capture time gives the pose
    /// now, to rounding: the compensation is exact when the delayed estimate is, and the
    /// first `n` samples see the camera at rest (zero commands).
    #[test]
    fn compensation_replays_the_delay_exactly() {
        let (n, dt) = (7, 0.002);
        let mut truth = vec![Pose::from_parts(
            Vector3::new(0.2, 0.2, -1.35),
            Vector3::new(0.1, -0.2, 0.3),
        )];
        let mut comp = DelayCompensation::new(n, dt, truth[0]);
        assert_eq!(comp.periods(), n);
        for k in 0..40usize {
            let delayed = truth[k.saturating_sub(n)];
            let now = *comp.predict(&delayed);
            let err = now.inverse().compose(&truth[k]);
            assert!(
                err.translation().norm() < 1e-12 && err.rotation_vector().norm() < 1e-12,
                "k = {k}: {err:?}"
            );
            // Before the delay has passed, the command of the capture time is zero.
            let old = comp.oldest();
            assert_eq!(old == Twist::zeros(), k < n, "k = {k}");
            let kf = k as f64;
            let v = Twist::new(0.1 * kf.sin(), -0.05, 0.2 * kf.cos(), 0.3, -0.1 * kf, 0.05);
            comp.push(&v);
            truth.push(plant_step(&truth[k], &v, dt));
        }
        let mut none = DelayCompensation::new(0, dt, truth[0]);
        none.push(&Twist::repeat(1.0));
        assert_eq!(*none.predict(&truth[3]), truth[3]);
        assert_eq!(none.oldest(), Twist::zeros());
    }

    /// The seed's true pose `g_co(0)`, the seed features seen from it and their exact image.
    fn seen_from_the_seed_pose() -> (Pose, FeatureModel, Vec<Vector2<f64>>) {
        let (cam, pts) = (seed_camera(), seed_points());
        let truth = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
        let mut f = vec![Vector2::zeros(); pts.len()];
        cam.project_into(&truth, &pts, -1.0, &mut f).unwrap();
        (truth, FeatureModel::seen_from(cam, pts, &truth), f)
    }

    /// With the true pose fixed, u_e = K_e e_e drives ḡ_co to g_co (eq. 8).
    #[test]
    fn observer_converges_from_an_initial_error_with_the_camera_still() {
        let (truth, model, f) = seen_from_the_seed_pose();
        let start = Pose::from_parts(
            Vector3::new(0.25, 0.15, -1.2),
            Vector3::new(0.05, -0.08, 0.2),
        );
        let mut obs = VisualMotionObserver::new(start, model.len());
        assert_eq!(model.depth_sign, -1.0);
        for _ in 0..3000 {
            let e_e = obs.estimation_error(&model, &f).unwrap();
            obs.propagate(&Twist::zeros(), &(e_e * 3.25), 0.002);
        }
        let err = obs.estimate().inverse().compose(&truth);
        assert!(
            err.translation().norm() < 1e-9 && err.rotation_vector().norm() < 1e-9,
            "{err:?}"
        );
    }

    /// The same with one, then two features hidden (their measurements garbage): the
    /// visible rows of J_L still determine the pose (3 points: J_L is 6×6 of full rank
    /// here; 2 points: rank 4, so the estimate converges only on what they show).
    #[test]
    fn observer_converges_with_features_hidden() {
        let (truth, model, mut f) = seen_from_the_seed_pose();
        let start = Pose::from_parts(
            Vector3::new(0.23, 0.17, -1.3),
            Vector3::new(0.02, -0.03, 0.05),
        );
        f[3] = Vector2::new(1e3, -1e3); // never used
        let mut obs = VisualMotionObserver::new(start, model.len());
        let visible = [true, true, true, false];
        for _ in 0..5000 {
            let e_e = obs.estimation_error_visible(&model, &f, &visible).unwrap();
            obs.propagate(&Twist::zeros(), &(e_e * 3.25), 0.002);
        }
        let err = obs.estimate().inverse().compose(&truth);
        assert!(
            err.translation().norm() < 1e-8 && err.rotation_vector().norm() < 1e-8,
            "{err:?}"
        );
        // Two hidden: the two visible image points are matched exactly.
        let mut obs = VisualMotionObserver::new(start, model.len());
        f[2] = Vector2::new(f64::NAN, f64::NAN);
        let visible = [true, true, false, false];
        let e0 = obs.estimation_error_visible(&model, &f, &visible).unwrap();
        assert!(e0.iter().all(|v| v.is_finite()));
        for _ in 0..5000 {
            let e_e = obs.estimation_error_visible(&model, &f, &visible).unwrap();
            obs.propagate(&Twist::zeros(), &(e_e * 3.25), 0.002);
        }
        for (i, (fb, fi)) in obs.estimated_features().iter().zip(&f).take(2).enumerate() {
            assert!((fb - fi).norm() < 1e-10, "feature {i}: {fb} vs {fi}");
        }
    }
}
