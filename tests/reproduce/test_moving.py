"""Moving targets: the estimated and known feed-forward of V_wo on the shipped
moving-target scenarios, the servo loop's estimate and known twist, and the static default."""

import numpy as np
import pytest

import visrhc
from visrhc.registry import is_ok
from visrhc.reproduce.moving import compare_feedforward, scenario_paths, table


@pytest.fixture(scope="module")
def comparison():
    return compare_feedforward([visrhc.Scenario.load(p) for p in scenario_paths()])


def test_estimated_feedforward_tracks_the_slow_target_below_a_third_of_a_millimetre(comparison):
    runs = comparison["moving_target"]
    for ff in ("none", "estimated", "known"):
        assert is_ok(runs[ff]["status"]), ff
        assert runs[ff]["fov_violation_fraction"] == 0.0, ff
    # Without the feed-forward the camera lags ~3 mm behind g_cdf.
    assert runs["none"]["final_tracking_error_m"] > 2e-3
    assert runs["estimated"]["final_tracking_error_m"] < 3e-4
    assert runs["known"]["final_tracking_error_m"] < 3e-4
    assert runs["estimated"]["rms_tracking_error_after_3s_m"] < runs["none"]["rms_tracking_error_after_3s_m"] / 5


def test_the_fast_target_stays_in_view(comparison):
    runs = comparison["fast_target"]
    print(table(comparison))
    for ff in ("estimated", "known"):
        assert is_ok(runs[ff]["status"]), ff
        assert runs[ff]["fov_violation_fraction"] == 0.0 and runs[ff]["min_fov_margin"] > 0.0, ff
        assert runs[ff]["rms_tracking_error_after_3s_m"] < runs["none"]["rms_tracking_error_after_3s_m"], ff


def test_servo_loop_exposes_the_estimate_and_takes_a_known_twist():
    s = visrhc.Scenario.load(scenario_paths()[0])
    assert visrhc.ServoLoop(s).target_estimate is None
    est = visrhc.ServoLoop(s.with_overrides({"target.feedforward": "estimated"}))
    assert est.feedforward == "estimated"
    np.testing.assert_array_equal(est.target_estimate, np.zeros(6))
    known = visrhc.ServoLoop(s.with_overrides({"target.feedforward": "known"}))
    f = visrhc.simulate(s, controller="rhc").arrays["f"][0]
    with pytest.raises(visrhc.ServoFaultError, match="set_target_twist"):
        known.step(0.0, f)
    twist = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    known.set_target_twist(twist)
    out = known.step(0.0, f)
    np.testing.assert_array_equal(out.V_wo, twist)
    with pytest.raises(ValueError, match="twist"):
        known.set_target_twist([0.0, 1.0])


def test_estimator_follows_the_simulated_truth_in_the_closed_loop():
    """V̂_wo against the plant's V_wo(t) along the estimated run of the fast target."""
    s = visrhc.Scenario.load(scenario_paths()[1])
    r = visrhc.simulate(s, controller="rhc")
    t, est, truth = r.arrays["t"], r.arrays["V_wo_est"], r.arrays["V_wo"]
    late = t >= 1.0
    err = np.abs(est[late] - truth[late]).max()
    assert err < 0.1 * np.abs(truth).max(), err


def test_bad_feedforward_settings_name_the_field():
    s = visrhc.Scenario.load(scenario_paths()[0])
    with pytest.raises(visrhc.ScenarioError, match=r"target\.feedforward"):
        s.with_overrides({"target.feedforward": "maybe"})
    with pytest.raises(visrhc.ScenarioError, match=r"target\.estimator\.measurement_std_v"):
        s.with_overrides({"target.feedforward": "estimated", "target.estimator.measurement_std_v": 0.0})
    # The filter's settings with a feed-forward that runs no filter would be unused: refused.
    unused = r'^target\.estimator: applies only with target\.feedforward = "estimated", got "none"$'
    with pytest.raises(visrhc.ScenarioError, match=unused):
        s.with_overrides({"target.estimator.measurement_std_v": 0.1})
