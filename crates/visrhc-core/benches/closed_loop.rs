//! Whole seed runs (6 s, 3000 control steps) and the planner step, on the seed scenario.
//! Targets: passivity run < 20 ms, RHC run < 50 ms, four-way reproduction
//! < 1 s of compute.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use visrhc_core::diagram::{self, simulate, Choices, Record, SimulateOptions};
use visrhc_core::scenario::DesiredKind;
use visrhc_core::scenario::{ControllerKind, Scenario};

const SEED: &str = include_str!("../../../scenarios/seed.toml");

fn opts(c: ControllerKind, d: DesiredKind) -> Choices {
    Choices {
        controller: Some(c),
        desired: Some(d),
    }
}

fn whole_runs(c: &mut Criterion) {
    let s = Scenario::from_toml_str(SEED).unwrap();
    let mut g = c.benchmark_group("seed_run");
    g.sample_size(20);
    for (name, o) in [
        (
            "passivity_constant",
            opts(ControllerKind::Passivity, DesiredKind::Constant),
        ),
        (
            "passivity_navigation",
            opts(ControllerKind::Passivity, DesiredKind::Navigation),
        ),
        (
            "rhc_constant",
            opts(ControllerKind::Rhc, DesiredKind::Constant),
        ),
        (
            "rhc_navigation",
            opts(ControllerKind::Rhc, DesiredKind::Navigation),
        ),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| black_box(simulate(&s, o).unwrap().metrics.integrated_cost))
        });
    }
    // A study's run: the metrics only, no log.
    let rhc_nav = opts(ControllerKind::Rhc, DesiredKind::Navigation);
    g.bench_function("rhc_navigation_metrics_only", |b| {
        b.iter(|| {
            black_box(
                simulate(
                    &s,
                    SimulateOptions {
                        record: Record::MetricsOnly,
                        ..rhc_nav.into()
                    },
                )
                .unwrap()
                .metrics
                .integrated_cost,
            )
        })
    });
    g.finish();
}

fn planner_step(c: &mut Criterion) {
    let s = Scenario::from_toml_str(SEED).unwrap();
    let fresh = || diagram::navigation_planner(&s).unwrap();
    let mut p = fresh();
    let mut k = 0;
    c.bench_function("planner_step", |b| {
        b.iter(|| {
            // Stay on the first 6 s of the path, where V_cd is far from zero.
            if k == 3000 {
                p = fresh();
                k = 0;
            }
            p.advance(s.spec.simulation.period);
            k += 1;
            black_box(p.current().1[0])
        })
    });
}

criterion_group!(benches, whole_runs, planner_step);
criterion_main!(benches);
