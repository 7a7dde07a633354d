"""visrhc.studies.stats: the Wilson interval against closed forms and published values, outcomes, quantiles."""

import math
from statistics import NormalDist

import numpy as np
import pytest

from visrhc.studies import stats

Z = NormalDist().inv_cdf(0.975)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        # Newcombe (1998), "Two-sided confidence intervals for the single proportion", Table I,
        # method 3 (Wilson score, no continuity correction), to the 4 decimals printed there.
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_interval_matches_newcombes_published_values(k: int, n: int, lo: float, hi: float) -> None:
    a, b = stats.wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=5e-5)
    assert b == pytest.approx(hi, abs=5e-5)


@pytest.mark.parametrize("n", [1, 7, 20, 1000])
def test_wilson_interval_edges_and_half_have_their_closed_forms(n: int) -> None:
    z2 = Z * Z
    # k = 0: [0, z²/(n + z²)]; k = n: [n/(n + z²), 1].
    assert stats.wilson_interval(0, n) == (0.0, pytest.approx(z2 / (n + z2), rel=1e-12))
    assert stats.wilson_interval(n, n) == (pytest.approx(n / (n + z2), rel=1e-12), 1.0)
    if n % 2 == 0:
        # p̂ = 1/2: centred on 1/2 with half-width z / (2 √(n + z²)).
        lo, hi = stats.wilson_interval(n // 2, n)
        assert (lo + hi) / 2 == pytest.approx(0.5, abs=1e-15)
        assert (hi - lo) / 2 == pytest.approx(Z / (2 * math.sqrt(n + z2)), rel=1e-12)


@pytest.mark.parametrize(("k", "n"), [(3, 10), (17, 50), (981, 1000), (1, 3)])
def test_wilson_bounds_are_the_roots_of_the_score_equation(k: int, n: int) -> None:
    # The Wilson bounds are the p with |p̂ − p| = z √(p(1 − p)/n): the roots of
    # (n + z²) p² − (2 n p̂ + z²) p + n p̂² = 0, found here by numpy's polynomial roots.
    p = k / n
    roots = np.sort(np.roots([n + Z * Z, -(2 * n * p + Z * Z), n * p * p]).real)
    assert stats.wilson_interval(k, n) == (pytest.approx(roots[0], rel=1e-10), pytest.approx(roots[1], rel=1e-10))


def test_wilson_interval_agrees_with_statsmodels_when_it_is_installed() -> None:
    proportion = pytest.importorskip("statsmodels.stats.proportion")
    for k, n in [(0, 5), (3, 10), (50, 80), (999, 1000)]:
        assert stats.wilson_interval(k, n) == pytest.approx(
            proportion.proportion_confint(k, n, alpha=0.05, method="wilson"), abs=1e-12)


@pytest.mark.parametrize(("k", "n"), [(-1, 10), (11, 10), (0, 0), (1.5, 3), (True, 3)])
def test_wilson_interval_rejects_bad_counts(k, n) -> None:
    with pytest.raises(ValueError, match=r"^(n|successes): "):
        stats.wilson_interval(k, n)


def rec(**kw):
    base = {"controller": "rhc", "desired": "navigation", "status": "ok", "convergence_time_s": 2.0,
            "min_fov_margin": 0.03, "planner.stalled": False, "simulated_time_s": 6.0}
    base.update(kw)
    return base


def test_outcome_follows_the_documented_order() -> None:
    assert stats.outcome(rec()) == "success"
    assert stats.outcome(rec(status="no_start")) == "no_start"
    assert stats.outcome(rec(status="invalid")) == "invalid"
    # A fault wins over everything else, then a stall, then leaving D, then no convergence.
    assert stats.outcome(rec(status="image_plane", min_fov_margin=-0.1, convergence_time_s=None)) == "fault:image_plane"
    assert stats.outcome(rec(**{"planner.stalled": True}, min_fov_margin=-0.1)) == "stalled"
    assert stats.outcome(rec(min_fov_margin=-0.01, convergence_time_s=None)) == "left_view"
    assert stats.outcome(rec(min_fov_margin=0.0)) == "left_view"  # on the border is not strictly inside
    assert stats.outcome(rec(convergence_time_s=None)) == "not_converged"
    # Without the view requirement, leaving D is no failure by itself.
    assert stats.outcome(rec(min_fov_margin=-0.01), require_in_view=False) == "success"
    # A run without a planner (constant desired motion) has no stall to report.
    r = rec()
    del r["planner.stalled"]
    assert stats.outcome(r) == "success"


def test_quantiles_read_the_empirical_cdf_and_never_converged_counts_as_infinite() -> None:
    assert stats.quantile([3.0, 1.0, 2.0], 0.5) == 2.0
    assert stats.quantile([4.0, 1.0, 3.0, 2.0], 0.5) == 2.0  # smallest value with ECDF ≥ 0.5
    assert stats.quantile([4.0, 1.0, 3.0, 2.0], 0.9) == 4.0
    assert stats.quantile([None, math.nan], 0.5) is None
    assert stats.quantile_with_never([1.0, 2.0, None, None], 0.5) == 2.0
    assert stats.quantile_with_never([1.0, 2.0, None, None], 0.51) is None  # not reached
    assert stats.quantile_with_never([None, 5.0, 1.0, 2.0, 3.0], 0.9) is None
    assert stats.quantile_with_never([None, 5.0, 1.0, 2.0, 3.0], 0.8) == 5.0
    assert stats.quantile_with_never([], 0.5) is None


def test_summarize_counts_rates_causes_and_excludes_runs_that_did_not_start() -> None:
    records = (
        [rec(convergence_time_s=t) for t in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)]
        + [rec(min_fov_margin=-0.02, convergence_time_s=3.5), rec(convergence_time_s=None)]
        + [rec(status="non_finite", convergence_time_s=None), rec(status="no_start", convergence_time_s=None)]
        + [rec(desired="constant", min_fov_margin=-0.1, **{"solver.fallbacks": 2})]
    )
    s = stats.summarize(records)
    assert list(s) == ["rhc/navigation", "rhc/constant"]
    m = s["rhc/navigation"]
    assert m["records"] == 10 and m["valid"] == 9 and m["not_run"] == {"no_start": 1}
    assert m["successes"] == 6
    assert m["success_rate"] == pytest.approx(6 / 9)
    assert m["success_interval"] == list(stats.wilson_interval(6, 9))
    assert m["failures"] == {"fault:non_finite": 1, "left_view": 1, "not_converged": 1}
    assert m["left_view"] == 1
    assert m["converged"] == 7
    # Sorted times over the 9 valid runs: 1 2 3 3.5 4 5 6 ∞ ∞ → p50 = 5th = 4, p90 = 9th = ∞.
    assert m["convergence_time_s"] == {"p50": 4.0, "p90": None}
    assert m["convergence_time_s_converged"] == {"n": 7, "p50": 3.5, "p90": 6.0}
    c = s["rhc/constant"]
    assert c["successes"] == 0 and c["failures"] == {"left_view": 1}
    assert c["fallbacks_total"] == 2 and c["runs_with_fallbacks"] == 1
    assert c["stalls"] == 0


def test_flatten_names_nested_tables_by_dotted_path_and_spreads_lists() -> None:
    d = {"status": "ok", "solver": {"fallbacks": 2, "timing": {"p50": 1.5}}, "depth_range_m": [0.9, 1.4],
         "warnings": ["a", "b"]}
    assert stats.flatten(d) == {"status": "ok", "solver.fallbacks": 2, "solver.timing.p50": 1.5,
                                "depth_range_m": [0.9, 1.4], "warnings": ["a", "b"]}
    assert stats.flatten(d, lists=True, skip=("status", "solver.timing")) == {
        "solver.fallbacks": 2, "depth_range_m[0]": 0.9, "depth_range_m[1]": 1.4, "warnings": "a; b"}


@pytest.mark.parametrize("stalled, margin, conv, expected", [
    (False, 0.1, 1.0, True), (True, 0.1, 1.0, False), (False, 0.0, 1.0, False), (False, 0.1, None, False)])
def test_a_sweep_judges_success_by_the_study_outcome(stalled, margin, conv, expected) -> None:
    from visrhc.studies.sweep import RunRecord

    metrics = {"status": "ok", "min_fov_margin": margin, "convergence_time_s": conv,
               "planner": {"stalled": stalled}}
    r = RunRecord(0, "rhc", "navigation", {}, "ok", "", metrics)
    assert r.success is expected
    assert r.success == (stats.outcome({"status": "ok", **stats.flatten(metrics)}) == stats.SUCCESS)


def test_a_sweeps_quantiles_read_the_empirical_cdf() -> None:
    from visrhc.studies.sweep import distribution

    values = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, float("nan"), None]
    d = distribution(values)
    finite = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0])
    for p in (5, 50, 95):
        assert d[f"p{p}"] == float(np.quantile(finite, p / 100, method="inverted_cdf"))
        assert d[f"p{p}"] in finite  # a value some run really had
    assert (d["n"], d["min"], d["max"]) == (8, 1.0, 9.0)
    assert d["p50"] == stats.quantile(values, 0.5) == 3.0


def test_the_convergence_thresholds_are_the_cores() -> None:
    import visrhc
    from visrhc.mujoco import run as mujoco_run

    assert visrhc.CONVERGED_POSITION_M == 1e-3 and visrhc.CONVERGED_ROTATION_RAD == 1e-3
    assert mujoco_run.CONVERGED_POSITION_M is visrhc._core.CONVERGED_POSITION_M
    assert mujoco_run.CONVERGED_ROTATION_RAD is visrhc._core.CONVERGED_ROTATION_RAD
