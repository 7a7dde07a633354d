//! One evaluation of the optimality residual `F(U, x, t)` of the Euler-discretized
//! FHOCP (eqs. 17–19), the function C/GMRES differentiates and drives to zero:
//!
//! - forward Euler for the state: `x₀ = x`, `x_{i+1} = x_i + Δτ f(t_i, x_i, u_i)`;
//! - backward sweep for the costate: `λ_N = ∂φ_T/∂x(x_N)`,
//!   `λ_i = λ_{i+1} + Δτ H_x(t_i, x_i, u_i, λ_{i+1})`;
//! - `F_i = H_u(t_i, x_i, u_i, λ_{i+1})`.
//!
//! [`Sweep::generic`] is that sweep over any [`OcpProblem`]'s three functions; a problem
//! may replace it by a fused one of its own ([`OcpProblem::residual`]), which must give
//! the same numbers (the seed problem's is tested bitwise equal to this one).

use nalgebra::SVector;

use super::{OcpProblem, Stage, StageCache, STAGE_CACHE_LEN};

/// The workspace of one evaluation of `F` over `N` steps: the predicted states
/// `x_0 … x_N`, one [`StageCache`] per step for the backward sweep, and the
/// [`OcpProblem::SWEEP_SCRATCH`] `f64`s per step that a fused residual asks for.
/// Allocated once by the solver; evaluating `F` allocates nothing.
#[derive(Clone, Debug)]
pub struct Sweep<const NX: usize> {
    xs: Vec<SVector<f64, NX>>,
    cache: Vec<StageCache>,
    scratch: Vec<f64>,
}

impl<const NX: usize> Sweep<NX> {
    /// The workspace of `steps` steps with `scratch_per_step` `f64`s of scratch each.
    pub fn new(steps: usize, scratch_per_step: usize) -> Self {
        Self {
            xs: vec![SVector::zeros(); steps + 1],
            cache: vec![[0.0; STAGE_CACHE_LEN]; steps],
            scratch: vec![0.0; steps * scratch_per_step],
        }
    }

    /// The number of steps `N`.
    pub fn steps(&self) -> usize {
        self.cache.len()
    }

    /// The scratch of a fused residual, [`OcpProblem::SWEEP_SCRATCH`] `f64`s per step.
    pub fn scratch(&mut self) -> &mut [f64] {
        &mut self.scratch
    }

    /// `F(U, x₀, t)` into `out` (module doc) from the problem's state equation,
    /// terminal gradient and `H_x`, `H_u`, with `Δτ = dtau` and `t_i = t + i Δτ`.
    #[inline]
    pub fn generic<P, const NU: usize>(
        &mut self,
        p: &P,
        t: f64,
        dtau: f64,
        x0: &SVector<f64, NX>,
        u: &[f64],
        out: &mut [f64],
    ) where
        P: OcpProblem<NX, NU> + ?Sized,
    {
        let Self { xs, cache, .. } = self;
        let n = cache.len();
        xs[0] = *x0;
        let mut dx = SVector::<f64, NX>::zeros();
        let mut x = *x0;
        for (i, ((ui, ci), xn)) in u
            .chunks_exact(NU)
            .zip(cache.iter_mut())
            .zip(xs[1..].iter_mut())
            .enumerate()
        {
            let ui = SVector::<f64, NU>::from_column_slice(ui);
            p.state_eq(t + i as f64 * dtau, &x, &ui, &mut dx, ci);
            x += dx * dtau;
            *xn = x;
        }
        let mut lambda = SVector::<f64, NX>::zeros();
        p.terminal_grad(t + n as f64 * dtau, &x, &mut lambda);
        let mut hx = SVector::<f64, NX>::zeros();
        let mut hu = SVector::<f64, NU>::zeros();
        for (i, (((ui, oi), ci), xi)) in u
            .chunks_exact(NU)
            .zip(out.chunks_exact_mut(NU))
            .zip(cache.iter())
            .zip(xs.iter())
            .enumerate()
            .rev()
        {
            let uv = SVector::<f64, NU>::from_column_slice(ui);
            let s = Stage::new(t + i as f64 * dtau, xi, &uv, &lambda).with_cache(ci);
            p.hx_hu(&s, &mut hx, &mut hu);
            oi.copy_from_slice(hu.as_slice());
            lambda += hx * dtau;
        }
    }
}
