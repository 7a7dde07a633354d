//! `Cgmres::update` and `RhcController::update` allocate nothing on the heap: a
//! counting global allocator (this test binary only) sees zero allocations across
//! many updates, fallbacks and re-seeds included.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector3;
use visrhc_core::control::rhc::{RhcController, RhcSettings};
use visrhc_core::control::rhc_problem::{prediction_state, RhcProblem};
use visrhc_core::control::CostWeights;
use visrhc_core::error_system::ErrorState;
use visrhc_core::lie::{Pose, Twist};
use visrhc_core::solver::cgmres::{Cgmres, CgmresSettings};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.load(Ordering::SeqCst)
}

fn weights() -> CostWeights {
    CostWeights::uniform(10.0, 1.0, 6.5)
}

fn seed_state() -> (Pose, Pose) {
    let g_co = Pose::from_parts(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    let g_cdf = Pose::from_parts(
        Vector3::new(-0.23, -0.3, -1.35),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    (
        g_cdf.inverse().compose(&g_co),
        Pose::from_parts(
            Vector3::new(0.01, -0.02, 0.03),
            Vector3::new(0.1, 0.0, -0.1),
        ),
    )
}

fn step(g: &Pose, u: &[f64], dt: f64) -> Pose {
    Pose::exp(&(Twist::from_column_slice(u) * -dt)).compose(g)
}

// One test function only: the counter is global to the binary.
#[test]
fn updates_allocate_nothing() {
    let dt = 0.002;
    // The generic solver. Its constructor does allocate (the counter works).
    let a0 = allocations();
    let mut solver = Cgmres::new(RhcProblem::new(weights()), CgmresSettings::default()).unwrap();
    assert!(allocations() > a0, "the counting allocator saw nothing");
    let (mut g_ec, mut g_ee) = seed_state();
    solver.init(0.0, &prediction_state(&ErrorState::from_poses(g_ec, g_ee)));
    let before = allocations();
    let mut iterations = 0;
    for k in 0..500 {
        let z = prediction_state(&ErrorState::from_poses(g_ec, g_ee));
        let rep = solver.update(k as f64 * dt, &z);
        iterations += rep.gmres_iterations;
        let u = solver.first_input();
        g_ec = step(&g_ec, &u.as_slice()[..6], dt);
        g_ee = step(&g_ee, &u.as_slice()[6..], dt);
    }
    let solver_allocs = allocations() - before;

    // The controller, including the fallback and re-seed paths (Newton init on).
    let settings = RhcSettings {
        newton_init: true,
        alpha: 0.0,
        ..Default::default()
    };
    let mut ctrl = RhcController::new(settings, weights(), dt).unwrap();
    let (mut g_ec, mut g_ee) = seed_state();
    ctrl.init(0.0, &ErrorState::from_poses(g_ec, g_ee));
    let before = allocations();
    let mut fallbacks = 0;
    for k in 0..500 {
        let mut s = ErrorState::from_poses(g_ec, g_ee);
        if k == 100 {
            s.x[0] = f64::NAN;
            s.g_ec.pos.x = f64::NAN;
        }
        let st = ctrl.update(k as f64 * dt, &s);
        fallbacks += st.fallback as usize;
        if k != 100 {
            g_ec = step(&g_ec, &st.u.as_slice()[..6], dt);
            g_ee = step(&g_ee, &st.u.as_slice()[6..], dt);
        }
    }
    let ctrl_allocs = allocations() - before;
    assert!(iterations > 0);
    assert_eq!(fallbacks, 1);
    assert_eq!(solver_allocs, 0, "Cgmres::update allocated");
    assert_eq!(ctrl_allocs, 0, "RhcController::update allocated");
}
