//! Run-time choice of the hot path's arithmetic: the shipped build targets
//! plain x86-64 (SSE2), and the seed problem's sweep carries a second build of itself for
//! CPUs with AVX2 and FMA, taken when the CPU has both. The two round differently (FMA
//! rounds `a b + c` once), so they agree to ~1e-15 relative, not to the bit; the portable
//! one is the generic stage functions' arithmetic to the bit.
//!
//! `VISRHC_SIMD=portable` forces the portable path (the numbers of a CPU without FMA, on
//! one with it); `auto` or unset: detect. Read once, at the first use; `visrhc` rejects
//! any other value at start ([`forced_portable`]).

use std::sync::OnceLock;

use crate::field_error::FieldError;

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

/// The values [`ENV`] takes (any case, surrounding spaces ignored).
pub const CHOICES: [&str; 2] = ["auto", "portable"];

static PATH: OnceLock<Path> = OnceLock::new();

/// Whether [`ENV`] forces the portable path: `false` when it is unset or `auto`, `true`
/// for `portable`, an error naming it for any other value.
pub fn forced_portable() -> Result<bool, FieldError> {
    let Ok(value) = std::env::var(ENV) else {
        return Ok(false);
    };
    match value.trim().to_ascii_lowercase().as_str() {
        "auto" => Ok(false),
        "portable" => Ok(true),
        _ => Err(FieldError::new(
            ENV,
            format!("must be one of {}, got '{value}'", CHOICES.join(", ")),
        )),
    }
}

/// What the CPU offers, unless [`ENV`] forces the portable path. A bad value detects
/// (the hot path cannot report it; `visrhc` refuses it at start).
fn detect() -> Path {
    if !forced_portable().unwrap_or(false) && cpu_has_fma() {
        Path::Fma
    } else {
        Path::Portable
    }
}

/// Whether this CPU has AVX2 and FMA, what the FMA build needs, whatever [`ENV`] says.
pub fn cpu_has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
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

/// Runs `f`, a test body compiled for AVX2 and FMA, where the CPU has both; elsewhere says
/// that it skipped.
#[cfg(all(test, target_arch = "x86_64"))]
pub(crate) fn run_where_fma(f: unsafe fn()) {
    if !cpu_has_fma() {
        eprintln!("skipped: this CPU has no AVX2 and FMA");
        return;
    }
    // SAFETY: the CPU has AVX2 and FMA (checked above), all that `f` requires.
    unsafe { f() }
}
