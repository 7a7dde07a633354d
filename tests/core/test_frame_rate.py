"""A camera frame rate (``[camera] frame_rate``): measurements only at frame instants, the
observer predicting in between by eq. 4 with no innovation, checked against numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

import visrhc


def hat(v: np.ndarray) -> np.ndarray:
    """The 4×4 matrix of the twist [v; ω]."""
    p, w = v[:3], v[3:]
    return np.array([
        [0.0, -w[2], w[1], p[0]],
        [w[2], 0.0, -w[0], p[1]],
        [-w[1], w[0], 0.0, p[2]],
        [0.0, 0.0, 0.0, 0.0],
    ])  # fmt: skip


def predict(g: np.ndarray, v_wc: np.ndarray, dt: float, sub: int = 8) -> np.ndarray:
    """Eq. 4 with no innovation (u_e = 0) over ``dt``: dḡ/dt = −V_wc^ ḡ, by RK4."""
    a, h = -hat(v_wc), dt / sub
    for _ in range(sub):
        k1 = a @ g
        k2 = a @ (g + 0.5 * h * k1)
        k3 = a @ (g + 0.5 * h * k2)
        k4 = a @ (g + h * k3)
        g = g + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return g


def at_rate(name: str, frame_rate: float) -> visrhc.Scenario:
    return visrhc.Scenario.load(name).with_overrides({"camera.frame_rate": frame_rate})


def first_step_at_or_after(k: int, rate: float, dt: float) -> int:
    x = k / (rate * dt)
    return round(x) if abs(x - round(x)) <= 1e-9 * max(abs(x), 1.0) else math.ceil(x)


@pytest.mark.parametrize("name,rate", [("seed_30hz", 30.0), ("seed_60hz", 60.0)])
def test_shipped_frame_rate_scenarios_measure_at_frame_instants_and_predict_between(name: str, rate: float) -> None:
    s = visrhc.Scenario.load(name)
    r = visrhc.simulate(s, desired="constant")
    assert r.status == "ok"
    dt = r.setup.period
    frame_t = r.frame_t
    want = np.full(frame_t.shape, np.nan)
    for k in range(int(6.0 * rate) + 2):
        j = first_step_at_or_after(k, rate, dt)
        if j < len(want):
            want[j] = j * dt
    np.testing.assert_array_equal(np.isfinite(frame_t), np.isfinite(want))
    np.testing.assert_allclose(frame_t[np.isfinite(frame_t)], want[np.isfinite(want)], rtol=0, atol=1e-12)
    # Between frames the logged estimate moves by eq. 4 with the logged command alone.
    between = np.flatnonzero(~np.isfinite(frame_t[:-1]))
    assert len(between) > 0.85 * len(frame_t)  # 8⅓ control steps a frame at 60 Hz
    g = r.g_co_est
    for k in between:
        np.testing.assert_allclose(g[k + 1], predict(g[k], r.V_wc[k], dt), rtol=0, atol=1e-13)


def test_servo_loop_steps_without_a_frame() -> None:
    """``step(t, None)``: e_e = 0, no frame, and ``advance`` moves the estimate by
    exp(−V_wc^ δ) only; a frame after it corrects again."""
    s = visrhc.Scenario.load("estimation_error")
    loop = visrhc.ServoLoop(s)
    dt = s.period
    f = visrhc.simulate(s).f[0]  # the true image at t = 0
    out = loop.step(0.0, f)
    assert out.frame and out.visible == 4 and np.any(out.e_e != 0)
    loop.advance()
    for k in range(1, 30):
        before = loop.estimate
        out = loop.step(k * dt, None)
        assert not out.frame and out.visible == 0 and not out.coasting
        np.testing.assert_array_equal(out.e_e, np.zeros(6))
        np.testing.assert_array_equal(out.x[6:], np.zeros(6))
        loop.advance()
        np.testing.assert_allclose(loop.estimate, predict(before, out.V_wc, dt), rtol=0, atol=1e-13)
    out = loop.step(30 * dt, f)
    assert out.frame and np.any(out.e_e != 0)
    with pytest.raises(ValueError, match=r"^visible: must be None without features"):
        loop.step(31 * dt, None, visible=[True] * 4)
    with pytest.raises(ValueError, match=r"^t: must be later than"):
        loop.step(29 * dt, None)


@pytest.mark.parametrize("controller", ["rhc", "passivity"])
def test_the_control_rate_is_the_default_to_the_bit(controller: str) -> None:
    a = visrhc.simulate(visrhc.Scenario.load("estimation_error"), controller=controller)
    b = visrhc.simulate(at_rate("estimation_error", 500.0), controller=controller)
    for name in ("g_co", "g_co_est", "u", "V_wc", "x", "frame_t"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    np.testing.assert_array_equal(a.frame_t, a.t)


@pytest.mark.parametrize("rate", [30.0, 60.0])
@pytest.mark.parametrize("desired", ["navigation", "constant"])
def test_an_initial_estimation_error_converges_later_at_camera_rates(rate: float, desired: str) -> None:
    """The observer corrects only at frames (its input u_e held over one period of each),
    so an initial estimation error takes longer to go than with a frame every step; it
    still goes, and the run converges, within 30 s."""
    every = visrhc.simulate(visrhc.Scenario.load("estimation_error"), desired=desired).metrics
    s = at_rate("estimation_error", rate).with_overrides({"simulation.duration": 30.0})
    m = visrhc.simulate(s, desired=desired).metrics
    assert m["status"] == "ok", m["status_detail"]
    assert m["convergence_time_s"] is not None
    assert m["convergence_time_s"] > every["convergence_time_s"]
    assert m["final_estimation_position_error_m"] < 1e-3
    # The proposed method keeps every feature in view at the camera's rate too.
    assert (m["min_fov_margin"] > 0) == (desired == "navigation")


@pytest.mark.parametrize("edit,reason", [
    ("frame_rate = 600.0\n", "must be at most the control rate 1/simulation.period = 500 Hz, got 600 Hz"),
    ("frame_rate = 0.0\n", "must be > 0, got 0"),
    ("frame_rate = nan\n", "must be a finite number, got NaN"),
])  # fmt: skip
def test_bad_frame_rates_name_the_field(edit: str, reason: str) -> None:
    text = visrhc.Scenario.seed().to_toml().replace("[camera]\n", "[camera]\n" + edit, 1)
    with pytest.raises(visrhc.ScenarioError, match=r"^camera\.frame_rate: " + reason.replace(".", r"\.")):
        visrhc.Scenario.from_toml(text)
