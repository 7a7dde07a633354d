//! What a Rust user needs for the quick start: `use visrhc_core::prelude::*;`.
//!
//! A scenario and its run ([`Scenario`], [`simulate`] and its [`SimulateOptions`]), the
//! servo loop and its builders ([`servo_loop`], [`ServoLoop`]), the statuses a run or a
//! step ends with, and the SE(3) vocabulary they speak.

pub use crate::diagram::{servo_loop, simulate, Choices, Record, SimulateOptions};
pub use crate::field_error::FieldError;
pub use crate::lie::{Pose, Twist};
pub use crate::planner::{DesiredMotion, PlannerStatus};
pub use crate::scenario::{ControllerKind, DesiredKind, FeedforwardKind, Scenario};
pub use crate::servo::{Controller, ServoFault, ServoLoop, ServoOutput};
pub use crate::sim::{Metrics, Proceed, RunStatus, SimResult};
pub use nalgebra::{Vector2, Vector3};
