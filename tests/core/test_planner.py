"""The navigation planner through the Python API and the CLI: a stall at a spurious
minimum is reported and never passed off as convergence, and bad planner input is a
one-line error naming the field."""

import re
from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc import cli


def _eta(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (2.0 * v - (hi + lo)) / (hi - lo)


def stalling_k_s(seed: visrhc.Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``K_s`` (8×8 SPD) that puts ``∇ϕ(f(g*))`` in ``NS(J_L(g*)ᵀ)`` at ``g* = g_cd(0)`` with
    ``ϕ = ½`` (κ = 1), the construction of the Rust test
    ``stall_is_reported_where_gradient_is_in_null_space_of_jacobian_transpose``.
    Returns ``K_s``, ``∇ϕ`` by the SPEC formula and ``J_L``."""
    cam, pts, g_star = seed.camera, seed.points, seed.initial_estimate
    f = cam.project(g_star, pts).ravel()  # x1, y1, x2, y2, … like the rows of J_L
    f_goal = cam.project(seed.goal_pose, pts).ravel()
    lo = np.array([cam.fov_x[0], cam.fov_y[0]] * len(pts))
    hi = np.array([cam.fov_x[1], cam.fov_y[1]] * len(pts))
    eta, eta_f = _eta(f, lo, hi), _eta(f_goal, lo, hi)
    s = (eta - eta_f) / np.sqrt(1.0 - eta**2)
    d = (1.0 - eta * eta_f) / (1.0 - eta**2) ** 1.5 * 2.0 / (hi - lo)  # ∂s_j/∂f_j, κ = 1
    jl = cam.image_jacobian(g_star, pts)
    r = np.array([1.0, -2.0, 0.5, 1.5, -1.0, 0.3, 2.0, -0.7])
    n = r - jl @ np.linalg.solve(jl.T @ jl, jl.T @ r)  # the part of r outside range(J_L)
    u = n / d
    u *= 2.0 / (u @ s)  # uᵀs = 2: ϕ̄ = ½ sᵀK_s s = 1, ϕ = ½
    k = np.outer(u, u) / (u @ s) + np.eye(8) - np.outer(s, s) / (s @ s)  # K_s s = u
    k = 0.5 * (k + k.T)
    # ∇ϕ_j = (K_s s)_j / (1 + ϕ̄)² · (1 − η_j η_fj) / (1 − η_j²)^{3/2} · 2 / (f_M − f_m)  (SPEC, κ = 1)
    phi_bar = 0.5 * s @ k @ s
    grad = (k @ s) / (1.0 + phi_bar) ** 2 * d
    return k, grad, jl


def test_stall_is_reported_where_gradient_is_in_null_space_of_jacobian_transpose(seed) -> None:
    k, grad, jl = stalling_k_s(seed)
    assert np.all(np.linalg.eigvalsh(k) > 0.0)
    assert np.linalg.norm(jl.T @ grad) < 1e-9 * np.linalg.norm(jl) * np.linalg.norm(grad)
    assert np.linalg.norm(grad) > 0.0

    stalled = seed.with_overrides({"planner.K_s": k, "planner.escape_tries": 0})
    r = visrhc.simulate(stalled, controller="passivity", desired="navigation")
    m = r.metrics
    assert m["status"] == "planner_stalled", m["status_detail"]
    assert m["planner"]["stall_cause"] == "gradient_in_null_space"
    p = m["planner"]
    assert p["stalled"] is True
    assert p["stall_time_s"] is not None and p["stall_time_s"] == pytest.approx(0.0, abs=1e-12)
    assert p["stall_phi"] == pytest.approx(0.5, abs=1e-9)
    # Held at the spurious minimum: ϕ stays at ½ and the camera never reaches g_cdf.
    assert p["final_phi"] == pytest.approx(0.5, abs=1e-9)
    assert np.allclose(r.nav_phi, 0.5, atol=1e-9)
    assert m["convergence_time_s"] is None
    assert m["final_position_error_m"] > 0.5


def _eye_rows(n: int, bad: tuple[int, int, float] | None = None) -> str:
    rows = []
    for i in range(n):
        row = [float(i == j) for j in range(n)]
        if bad is not None and bad[0] == i:
            row[bad[1]] = bad[2]
        rows.append("[" + ", ".join(repr(v) for v in row) + "]")
    return "[" + ", ".join(rows) + "]"


K_S_LINE = "k_cd = 2e-5"
BAD_INPUT = {
    "kappa_zero": ("kappa = 1.0", "kappa = 0.0", "planner.kappa"),
    "kappa_negative": ("kappa = 1.0", "kappa = -1.0", "planner.kappa"),
    "k_cd_zero": (K_S_LINE, "k_cd = 0.0", "planner.k_cd"),
    "k_cd_negative": (K_S_LINE, "k_cd = -2e-5", "planner.k_cd"),
    "K_s_indefinite": (K_S_LINE, f"{K_S_LINE}\nK_s = {_eye_rows(8, (3, 3, -1.0))}", "planner.K_s"),
    "K_s_not_symmetric": (K_S_LINE, f"{K_S_LINE}\nK_s = {_eye_rows(8, (0, 1, 0.5))}", "planner.K_s"),
    "K_s_wrong_size": (K_S_LINE, f"{K_S_LINE}\nK_s = {_eye_rows(6)}", "planner.K_s"),
    "K_s_ragged": (K_S_LINE, f"{K_S_LINE}\nK_s = {_eye_rows(8).replace('[1.0, 0.0, 0.0', '[1.0, 0.0', 1)}",
                   "planner.K_s"),
    "goal_image_outside_D": ("position = [-0.23, -0.3, -1.35]", "position = [-0.6, -0.3, -1.35]", "goal"),
    "initial_image_outside_D": ("position = [0.2, 0.2, -1.35]", "position = [0.5, 0.2, -1.35]", "initial"),
    # Without require_in_view the planner's own check still needs f_cd(0) inside D (Theorem 2).
    "initial_image_outside_D_planner_check": (
        "position = [0.2, 0.2, -1.35]\nrotation_vector = [0.0, 0.0, 0.0]\nrequire_in_view = true",
        "position = [0.5, 0.2, -1.35]\nrotation_vector = [0.0, 0.0, 0.0]\nrequire_in_view = false",
        "initial",
    ),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_planner_input_is_a_one_line_cli_error_naming_the_field(
    case: str, seed_text: str, tmp_path: Path, capsys
) -> None:
    old, new, field = BAD_INPUT[case]
    assert seed_text.count(old) == 1, old
    path = tmp_path / f"{case}.toml"
    path.write_text(seed_text.replace(old, new, 1))
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert re.match(rf"visrhc: error: {re.escape(field)}(\[\d+\])?: \S", lines[0]), lines[0]
    assert captured.out == ""
    assert not out.exists()
