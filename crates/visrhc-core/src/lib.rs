//! visrhc-core: the math, the solver and the simulator of visual motion
//! observer-based stabilizing receding horizon control with an image-space
//! navigation-function planner (the seed paper; conventions in SPEC.md).
//!
//! The modules follow the paper's block diagram (Figs. 2–3):
//! [`lie`] (SE(3) vocabulary), [`camera`] (eq. 3, eq. 33), [`observer`] (eqs. 4–8),
//! [`error_system`] (eqs. 9–16), [`control`] (eq. 15, eqs. 17–28), [`solver`] (C/GMRES),
//! [`planner`] (eqs. 29–41), [`servo`] (the loop of Fig. 3) and [`sim`] (the closed loop
//! around a kinematic plant).

// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bench;
pub mod camera;
mod choices;
pub mod control;
pub mod diagram;
pub mod error;
pub mod error_system;
pub mod intrinsics;
pub mod lie;
pub mod linalg;
pub mod observer;
pub mod planner;
pub mod pnp;
pub mod robot;
pub mod scenario;
pub mod servo;
mod settings;
pub mod sim;
pub mod simd;
pub mod solver;
pub mod target_estimator;
#[cfg(test)]
mod test_fixtures;
