//! When the camera's measurements reach the loop: its frame rate (`[camera] frame_rate`)
//! and its transport delay (`simulation.latency`).
//!
//! Capture times are control instants `t_j = jδ`. With a frame rate `r` (Hz, at most
//! `1/δ`) the frame `k` (instant `k/r`, `k` any integer) is captured at the first control
//! instant at or after it, `j_k = ⌈k/(rδ)⌉` (an instant within rounding of a control
//! instant is on it), so control step `j` captures a frame exactly when
//! `⌊j rδ⌋ > ⌊(j − 1) rδ⌋` ([`FrameClock::captures`]); without a frame rate every
//! step captures one. A latency `L` delays every capture by `n = ⌈L/δ⌉` periods: frame
//! `k` reaches the loop at step `j_k + n`, i.e. at time `⌈k/(rδ)⌉δ + ⌈L/δ⌉δ`, and the
//! loop at a step where none arrives runs on its observer's prediction
//! ([`crate::servo::ServoLoop::step_between_frames`]). Before `t = 0` the camera is
//! taken to be at rest, capturing at the same instants, so the first `n` samples see
//! the image of `t = 0` wherever a frame of a negative instant arrives.

use nalgebra::Vector2;

/// `simulation.latency` and `latency_compensation`, checked.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Latency {
    /// The latency as given (s).
    pub seconds: f64,
    /// The delay in control periods, [`delay_periods`].
    pub periods: usize,
    /// Compensate in the observer ([`crate::observer::DelayCompensation`]).
    pub compensate: bool,
}

/// The delay in control periods of a latency of `seconds` at period `dt`:
/// `⌈seconds/dt⌉`, with a whole number of periods given exactly (up to rounding).
pub fn delay_periods(seconds: f64, dt: f64) -> usize {
    let n = seconds / dt;
    let whole = n.round();
    if (n - whole).abs() <= 1e-9 * n.max(1.0) {
        whole as usize
    } else {
        n.ceil() as usize
    }
}

/// `x` to the integer below, an `x` within rounding of an integer counting as that
/// integer (the tolerance of [`delay_periods`]).
fn floor_within_rounding(x: f64) -> f64 {
    let whole = x.round();
    if (x - whole).abs() <= 1e-9 * x.abs().max(1.0) {
        whole
    } else {
        x.floor()
    }
}

/// Which control steps capture a camera frame (module doc): every one by default, or
/// those at or just after the instants `k/r` of a frame rate `r`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameClock {
    /// Frames per control period `rδ`, in (0, 1); `None`: a frame every step.
    per_period: Option<f64>,
}

impl FrameClock {
    /// A frame at every control step.
    pub fn every_step() -> Self {
        Self { per_period: None }
    }

    /// Frames at `frame_rate` Hz for the control period `dt`; a rate within rounding of
    /// `1/dt` (or above it) is every step. Taken checked (`camera.frame_rate`).
    pub fn new(frame_rate: f64, dt: f64) -> Self {
        let per_period = frame_rate * dt;
        Self {
            per_period: (per_period < 1.0 - 1e-9).then_some(per_period),
        }
    }

    /// The frame rate (Hz) at the control period `dt`: `1/dt` for every step.
    pub fn rate(&self, dt: f64) -> f64 {
        self.per_period.map_or(1.0 / dt, |r| r / dt)
    }

    /// A frame every control step.
    pub fn is_every_step(&self) -> bool {
        self.per_period.is_none()
    }

    /// Control step `step` (negative: before `t = 0`) captures a frame.
    pub fn captures(&self, step: i64) -> bool {
        match self.per_period {
            None => true,
            Some(r) => {
                let j = step as f64;
                floor_within_rounding(j * r) > floor_within_rounding((j - 1.0) * r)
            }
        }
    }

    /// A frame reaches the loop at step `step` through a delay of `delay` periods.
    pub fn arrives(&self, step: usize, delay: usize) -> bool {
        self.captures(step as i64 - delay as i64)
    }
}

/// A fixed ring of the last `n + 1` measurements (features and visibility mask),
/// allocated once; [`Self::push`] and the reads allocate nothing.
#[derive(Debug, Clone)]
pub struct DelayLine {
    features: Vec<Vec<Vector2<f64>>>,
    visible: Vec<Vec<bool>>,
    /// The slot of the newest measurement.
    newest: usize,
    filled: bool,
}

impl DelayLine {
    /// A delay of `periods` samples for `m` features.
    pub fn new(periods: usize, m: usize) -> Self {
        Self {
            features: vec![vec![Vector2::zeros(); m]; periods + 1],
            visible: vec![vec![true; m]; periods + 1],
            newest: 0,
            filled: false,
        }
    }

    /// Stores the measurement captured now. The first one also stands for every
    /// sample before `t = 0` (the camera at rest).
    pub fn push(&mut self, features: &[Vector2<f64>], visible: &[bool]) {
        let slots = self.features.len();
        if !self.filled {
            for k in 0..slots {
                self.features[k].copy_from_slice(features);
                self.visible[k].copy_from_slice(visible);
            }
            self.filled = true;
            self.newest = 0;
            return;
        }
        self.newest = (self.newest + 1) % slots;
        self.features[self.newest].copy_from_slice(features);
        self.visible[self.newest].copy_from_slice(visible);
    }

    /// The slot of the measurement that arrives now (captured `periods` samples ago).
    fn arriving(&self) -> usize {
        (self.newest + 1) % self.features.len()
    }

    /// The features that reach the loop now.
    pub fn features(&self) -> &[Vector2<f64>] {
        &self.features[self.arriving()]
    }

    /// Which of them were measured.
    pub fn visible(&self) -> &[bool] {
        &self.visible[self.arriving()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_periods_are_exact_and_fractions_wait_for_the_next_sample() {
        assert_eq!(delay_periods(0.0, 0.002), 0);
        assert_eq!(delay_periods(0.01, 0.002), 5); // 0.01/0.002 = 4.999999999999999
        assert_eq!(delay_periods(0.003, 0.002), 2);
        assert_eq!(delay_periods(0.0021, 0.002), 2);
        assert_eq!(delay_periods(0.0019, 0.002), 1);
    }

    /// The step of frame `k`: the first control step at or after `k/r` (module doc),
    /// the closed form the clock is checked against.
    fn first_step_at_or_after(k: i64, rate: f64, dt: f64) -> i64 {
        let x = k as f64 / (rate * dt);
        let whole = x.round();
        if (x - whole).abs() <= 1e-9 * x.abs().max(1.0) {
            whole as i64
        } else {
            x.ceil() as i64
        }
    }

    #[test]
    fn frames_fall_on_the_first_control_step_at_or_after_their_instant() {
        let dt = 0.002;
        for rate in [30.0, 60.0, 7.0, 125.0, 250.0, 499.0] {
            let clock = FrameClock::new(rate, dt);
            assert!(!clock.is_every_step());
            assert!((clock.rate(dt) - rate).abs() < 1e-9 * rate);
            let want: Vec<i64> = (-60..3100)
                .map(|k| first_step_at_or_after(k, rate, dt))
                .filter(|j| (-50..3000).contains(j))
                .collect();
            let got: Vec<i64> = (-50..3000).filter(|&j| clock.captures(j)).collect();
            assert_eq!(got, want, "rate {rate}");
        }
        // 30 Hz at 500 Hz: 16 2/3 periods a frame, so steps 0, 17, 34, 50, 67, 84, 100.
        let clock = FrameClock::new(30.0, dt);
        let first: Vec<usize> = (0..101).filter(|&j| clock.captures(j as i64)).collect();
        assert_eq!(first, [0, 17, 34, 50, 67, 84, 100]);
        // A latency of 5 periods moves each arrival 5 steps later; before t = 0 the frames
        // of -1/30 s (step -16) and earlier are the ones that arrive.
        let arrive: Vec<usize> = (0..60).filter(|&j| clock.arrives(j, 5)).collect();
        assert_eq!(arrive, [5, 22, 39, 55]);
        let arrive: Vec<usize> = (0..30).filter(|&j| clock.arrives(j, 20)).collect();
        assert_eq!(arrive, [4, 20]);
        // 125 Hz divides 500 Hz: every fourth step.
        let clock = FrameClock::new(125.0, dt);
        assert!((0..400).all(|j| clock.captures(j) == (j % 4 == 0)));
        // The control rate itself, and a rate above it within rounding, are every step.
        for rate in [500.0, 1.0 / dt, 500.0 * (1.0 + 1e-12)] {
            assert!(FrameClock::new(rate, dt).is_every_step(), "{rate}");
        }
        assert!((0..100).all(|j| FrameClock::every_step().captures(j - 50)));
    }

    #[test]
    fn the_line_gives_the_measurement_of_n_samples_ago() {
        let mut d = DelayLine::new(3, 1);
        let f = |k: usize| [Vector2::new(k as f64, 0.0)];
        for k in 0..10 {
            d.push(&f(k), &[k % 2 == 0]);
            let want = k.saturating_sub(3);
            assert_eq!(d.features()[0].x, want as f64, "k = {k}");
            assert_eq!(d.visible()[0], want % 2 == 0);
        }
        let mut none = DelayLine::new(0, 1);
        none.push(&f(7), &[true]);
        assert_eq!(none.features()[0].x, 7.0);
        none.push(&f(8), &[false]);
        assert_eq!((none.features()[0].x, none.visible()[0]), (8.0, false));
    }
}
