//! The passivity-based law `u = K x`, `K > 0` (paper eq. 15), which drives both the
//! pose control error and, through `u_e = K_e e_e` (eq. 8), the observer.

use crate::error_system::Vector12;

/// `u = K x` with a positive diagonal gain `K` (12 entries).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivityController {
    pub gains: Vector12,
}

impl PassivityController {
    pub fn new(gains: Vector12) -> Self {
        Self { gains }
    }

    /// Eq. 15.
    #[inline]
    pub fn control(&self, x: &Vector12) -> Vector12 {
        x.component_mul(&self.gains)
    }
}
