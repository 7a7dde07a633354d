//! Time of one C/GMRES update on the seed problem (N = 10, kmax = 5, 12 states and
//! inputs) over the states of a real closed loop (the seed's "previous" case, 6 s at
//! δ = 2 ms). Prints p50/p99 of per-update wall times measured one by one, then runs
//! criterion on the same replay.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use visrhc_core::control::rhc::RhcController;
use visrhc_core::diagram;
use visrhc_core::error_system::ErrorState;
use visrhc_core::lie::{Pose, Twist};
use visrhc_core::scenario::Scenario;

const SEED: &str = include_str!("../../../scenarios/seed.toml");
const DELTA: f64 = 0.002;

/// The seed scenario's controller (q = 10, r = 1, ρ = 6.5, the C/GMRES numbers of `scenarios/seed.toml`).
fn controller() -> RhcController {
    diagram::rhc_controller(&Scenario::from_toml_str(SEED).unwrap()).unwrap()
}

/// The error states of the closed loop under the RHC.
fn closed_loop_states() -> Vec<ErrorState> {
    let g_co = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    let g_cdf = Pose::from_parts(
        Vector3::new(-0.23, -0.3, -1.35),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    let mut g_ec = g_cdf.inverse().compose(&g_co);
    let mut g_ee = Pose::identity();
    let mut ctrl = controller();
    let mut states = Vec::new();
    ctrl.init(0.0, &ErrorState::from_poses(g_ec, g_ee));
    for k in 0..3000 {
        let s = ErrorState::from_poses(g_ec, g_ee);
        states.push(s);
        let u = ctrl.update(k as f64 * DELTA, &s).u;
        g_ec = Pose::exp(&(Twist::from_column_slice(&u.as_slice()[..6]) * -DELTA)).compose(&g_ec);
        g_ee = Pose::exp(&(Twist::from_column_slice(&u.as_slice()[6..]) * -DELTA)).compose(&g_ee);
    }
    states
}

fn percentiles(states: &[ErrorState]) {
    let mut times = Vec::with_capacity(states.len() * 10);
    for _pass in 0..10 {
        let mut ctrl = controller();
        ctrl.init(0.0, &states[0]);
        for (k, s) in states.iter().enumerate() {
            let t0 = Instant::now();
            let step = ctrl.update(k as f64 * DELTA, black_box(s));
            times.push(t0.elapsed().as_nanos() as f64 * 1e-3);
            black_box(step);
        }
    }
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!(
        "rhc update, {} samples: p50 {:.2} µs, p90 {:.2} µs, p99 {:.2} µs, max {:.2} µs",
        times.len(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
}

fn bench(c: &mut Criterion) {
    let states = closed_loop_states();
    percentiles(&states);
    let mut ctrl = controller();
    let mut k = 0;
    c.bench_function("rhc_update_seed_closed_loop", |b| {
        b.iter(|| {
            if k == states.len() {
                k = 0;
            }
            if k == 0 {
                ctrl.init(0.0, &states[0]);
            }
            let step = ctrl.update(k as f64 * DELTA, black_box(&states[k]));
            k += 1;
            black_box(step)
        })
    });
}

/// One evaluation of `F(U, x, t)` (forward pass, costate sweep, `H_u`) on the seed
/// problem, N = 10, at the prediction states of the closed loop: the unit an update
/// spends `kmax + 2 = 7` of (`OcpProblem::shared_base_point`; autogenu's spends
/// `kmax + 3 = 8`, and the anchor times its F the same way).
fn bench_residual(c: &mut Criterion) {
    use visrhc_core::control::rhc_problem::{prediction_state, RhcProblem};
    use visrhc_core::solver::{OcpProblem, Sweep};
    let zs: Vec<_> = closed_loop_states().iter().map(prediction_state).collect();
    // The seed's weights and horizon (the full one, `T_f / N`), as its controller has them.
    let seed = controller();
    let solver = seed.settings().solver;
    let dtau = solver.horizon.t_f / solver.steps as f64;
    let p = RhcProblem::new(*seed.weights());
    let n = solver.steps * 12;
    let u: Vec<f64> = (0..n).map(|i| 0.1 * ((i * 7 % 13) as f64 - 6.0)).collect();
    let mut out = vec![0.0; n];
    let mut sweep = Sweep::new(solver.steps, RhcProblem::SWEEP_SCRATCH);
    let mut k = 0;
    c.bench_function("rhc_residual_seed_states", |b| {
        b.iter(|| {
            k = (k + 1) % zs.len();
            p.residual(
                &mut sweep,
                0.0,
                dtau,
                black_box(&zs[k]),
                black_box(&u),
                &mut out,
            );
            black_box(out[0])
        })
    });
}

criterion_group!(benches, bench, bench_residual);
criterion_main!(benches);
