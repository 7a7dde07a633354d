//! Run-time choice of the hot path's arithmetic (issue 12): the shipped build targets
//! plain x86-64 (SSE2), and the seed problem's sweep carries a second build of itself for
//! CPUs with AVX2 and FMA, taken when the CPU has both. The two round differently (FMA
//! rounds `a b + c` once), so they agree to ~1e-15 relative, not to the bit; the portable
//! one is the generic stage functions' arithmetic to the bit.
//!
//! `VISRHC_SIMD=portable` forces the portable path (the numbers of a CPU without FMA, on
//! one with it); `auto` or unset: detect. Read once, at the first use; `visrhc` rejects
//! any other value at start.

use std::sync::OnceLock;

/// The arithmetic the hot path runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// SSE2, products and sums rounded separately: every x86-64 CPU, and other targets.
    Portable,
    /// AVX2 with fused multiply-adds.
    Fma,
}

impl Path {
    /// `"portable"` or `"fma"`, as `VISRHC_SIMD` and the benches spell it.
    pub fn name(self) -> &'static str {
        match self {
            Path::Portable => "portable",
            Path::Fma => "fma",
        }
    }
}

/// The environment variable that can force the portable path.
pub const ENV: &str = "VISRHC_SIMD";

static PATH: OnceLock<Path> = OnceLock::new();

/// What the CPU offers, unless `VISRHC_SIMD=portable`.
fn detect() -> Path {
    if std::env::var(ENV).is_ok_and(|v| v.trim().eq_ignore_ascii_case("portable")) {
        return Path::Portable;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        return Path::Fma;
    }
    Path::Portable
}

/// The path in use (detected once per process).
#[inline]
pub fn path() -> Path {
    *PATH.get_or_init(detect)
}

/// Whether the hot path uses the AVX2/FMA build: true only on a CPU that has both.
#[inline]
pub fn fused() -> bool {
    path() == Path::Fma
}
