"""Latency: ``simulation.latency`` delays every measurement by ⌈L/δ⌉
periods; ``latency_compensation`` runs the observer at the capture time and replays the
stored commands over the delay."""

from __future__ import annotations

import numpy as np
import pytest

import visrhc
from visrhc._core import ScenarioError


def estimation_errors(r: visrhc.SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """‖p‖ and the true angle θ of ḡ_co⁻¹ g_co per sample."""
    e = np.linalg.inv(r.arrays["g_co_est"]) @ r.arrays["g_co"]
    cos = np.clip((np.trace(e[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1)
    return np.linalg.norm(e[:, :3, 3], axis=1), np.arccos(cos)


@pytest.fixture(scope="module")
def base() -> visrhc.Scenario:
    return visrhc.Scenario.load("estimation_error")


def run(sc: visrhc.Scenario, **sim) -> visrhc.SimulationResult:
    return visrhc.simulate(sc.with_overrides({f"simulation.{k}": v for k, v in sim.items()}), controller="rhc",
                           desired="navigation")


def test_zero_latency_changes_nothing(base: visrhc.Scenario) -> None:
    plain = visrhc.simulate(base, controller="rhc", desired="navigation")
    for sim in ({"latency": 0.0}, {"latency": 0.0, "latency_compensation": True}):
        r = run(base, **sim)
        for k, v in plain.arrays.items():
            assert np.array_equal(v, r.arrays[k], equal_nan=True), (sim, k)


def test_the_loop_sees_the_image_of_n_periods_ago(base: visrhc.Scenario) -> None:
    """With the camera at rest before t = 0, the first command comes from the image of t = 0
    whatever the latency; from the next sample on, the delayed loop sees an older image. A
    latency between whole periods waits for the next sample: 1.5 δ acts as 2 δ."""
    dt = base.period
    for n in (1, 5):
        r = run(base, latency=n * dt)
        plain = run(base)
        # The command at t = 0 comes from the same image (the camera was at rest before).
        assert np.array_equal(r.arrays["V_wc"][0], plain.arrays["V_wc"][0])
        # From then on it differs: the delayed loop sees the old image.
        assert not np.array_equal(r.arrays["V_wc"][1], plain.arrays["V_wc"][1])
    a, b = run(base, latency=1.5 * dt), run(base, latency=2 * dt)
    assert np.array_equal(a.arrays["V_wc"], b.arrays["V_wc"])


def test_compensation_reduces_the_estimation_error(base: visrhc.Scenario) -> None:
    """40 ms (20 periods) of latency on the seed with an initial estimation error: without
    compensation the observer compares an old image with the current estimate and its error
    stays large while the camera moves; with the replay of the stored commands it is much
    smaller, over the run and at its largest."""
    plain = run(base)
    late = run(base, latency=0.04)
    comp = run(base, latency=0.04, latency_compensation=True)
    (p0, _), (p1, r1), (p2, r2) = (estimation_errors(x) for x in (plain, late, comp))
    moving = slice(int(0.5 / base.period), int(4.0 / base.period))  # while the camera travels
    assert p2[moving].mean() < 0.5 * p1[moving].mean(), (p2[moving].mean(), p1[moving].mean())
    assert r2[moving].mean() < 0.5 * r1[moving].mean()
    assert p2[moving].max() < p1[moving].max()
    # Compensated, the estimate is nearly as good as with no latency at all.
    assert p2[moving].mean() < 3 * p0[moving].mean() + 1e-4
    for r in (late, comp):
        assert r.metrics["status"] == "ok"


@pytest.mark.parametrize(("value", "why"), [
    (-0.01, "must be ≥ 0"),
    (float("nan"), "must be a finite number"),
    (2.0, "must be at most 1 s"),
])  # fmt: skip
def test_bad_latency_is_rejected_with_the_field_named(base: visrhc.Scenario, value: float, why: str) -> None:
    with pytest.raises(ScenarioError, match=rf"^simulation\.latency: .*{why}"):
        base.with_overrides({"simulation.latency": value})
    with pytest.raises(ScenarioError, match=r"^simulation\.latency_compensation"):
        base.with_overrides({"simulation.latency": 0.01, "simulation.latency_compensation": "yes"})


def test_uncompensated_latency_breaks_the_planners_view_guarantee_and_compensation_restores_it(
        base: visrhc.Scenario) -> None:
    """100 ms late, the uncompensated estimate lags the camera by centimetres and the planner,
    which plans from the estimate, lets the true features leave D; compensated, they stay in."""
    late = run(base, latency=0.1)
    comp = run(base, latency=0.1, latency_compensation=True)
    assert late.metrics["min_fov_margin"] < 0.0 < comp.metrics["min_fov_margin"]
    assert comp.metrics["fov_violation_fraction"] == 0.0 < late.metrics["fov_violation_fraction"]
