"""The bounded receding horizon controller (``[limits]``) against CasADi +
IPOPT: the same discretized problem (dummy inputs eliminated: the barrier ``−r_d √(m² − y²)``)
and the problem with the bounds as hard constraints."""


import numpy as np
import pytest

import visrhc
from visrhc import _core
from visrhc.reference import rhc as reference

from ..conftest import SEED_BOUNDED, error_step, optimum, pose, rel_diff

pytestmark = pytest.mark.skipif(not reference.available(), reason="casadi is not installed")

DT = 0.002


@pytest.fixture(scope="module")
def bounded():
    return visrhc.Scenario.load(SEED_BOUNDED)


G_CD = {
    "camera frame = desired frame": (np.eye(4), np.zeros(6)),
    "tilted desired frame, moving": (
        pose([0.1, -0.2, -1.3], [0.2, -0.1, 0.4]), np.array([0.02, 0.0, -0.01, 0.0, 0.03, 0.05])),
}


def _started(s, desired):
    """The bounded solver of ``s`` on the command map ``G_CD[desired]``, started at the
    scenario's initial error poses (returned), and its two CasADi references on the
    solver's own bounds: the same problem, and the bounds as hard constraints."""
    solver = _core.BoundedRhcSolver(s._core)
    m, r_d = solver.limits()
    n = np.array(solver.norm_limits())  # (inf, inf), the reference's default, without norm bounds
    g_cd, v_cd = G_CD[desired]
    solver.set_command_map(0.0, g_cd, v_cd, np.zeros(6))
    w = reference.Weights.of(s)
    same = reference.CasadiBoundedRhc(w, solver.steps, m, r_d, norm_bounds=n)
    hard = reference.CasadiBoundedRhc(w, solver.steps, m, r_d, hard=True, norm_bounds=n)
    g_ec = np.linalg.solve(s.goal_pose, s.initial_pose)
    g_ee = pose([0.05, -0.03, 0.1], [0.2, 0.1, -0.3])
    solver.init(0.0, g_ec, g_ee)
    return solver, same, hard, (g_ec, g_ee)


def _closed_loop(solver, g_ec, g_ee, samples=1001):
    """The solver's closed loop from the error poses: every sample's index, time, input
    (asserted not the fallback) and the error poses one period on, where the solver's
    sequence is compared with IPOPT's."""
    for k in range(samples):
        t = k * DT
        step = solver.update(t, g_ec, g_ee)
        assert not step["fallback"], t
        g_ec, g_ee = error_step(g_ec, g_ee, step["u"], DT)
        yield k, t, step["u"], (g_ec, g_ee)


@pytest.mark.parametrize("name", list(G_CD))
def test_bounded_cgmres_tracks_the_ipopt_optimum(bounded, name):
    """The C/GMRES sequence of the bounded problem is IPOPT's optimum of the same
    discretized problem, with the bounds active; and the dummy-input optimum is close to
    the hard-constrained one (the penalty r_d is small).

    Measured: the camera half agrees to 1e-6 (first case) and 1.3e-4 (second); the
    observer half, unconstrained, settles more slowly than without bounds (rel 3e-3 at
    t = 0.1 s, 2e-5 from t = 0.5 s): GMRES(5) runs on the joint system, whose camera block
    the barrier makes stiff. So the whole sequence is compared once settled."""
    solver, same, hard, start = _started(bounded, name)
    m, _ = solver.limits()
    a, b = solver.command_map()
    found = []
    for k, t, u, (g_ec, g_ee) in _closed_loop(solver, *start):
        y = a @ u[:6] + b
        assert np.all(np.abs(y) < m), (t, y / m)
        if k in (50, 250, 500, 1000):
            z = _core.RhcSolver.prediction_state(g_ec, g_ee)
            horizon = solver.horizon(t + DT)
            mine = solver.inputs()
            ratio = np.max(np.abs(mine[:, :6] @ a.T + b) / m)
            best = optimum(same.solve(z, horizon, a, b, mine))
            rel = rel_diff(mine, best)
            j_mine, j_best = same.cost(mine, z, horizon, a, b), same.cost(best, z, horizon, a, b)
            strict = optimum(hard.solve(z, horizon, a, b, mine))
            rel_hard = rel_diff(mine, strict)
            hard_ratio = np.max(np.abs(strict[:, :6] @ a.T + b) / m)
            rel_c = rel_diff(mine[:, :6], best[:, :6])
            found.append((t, ratio, rel_c, rel, rel_hard, hard_ratio))
            assert rel_c < 1e-3, (t, rel_c)
            assert rel < (1e-2 if k < 250 else 1e-3), (t, rel)
            assert j_best <= j_mine * (1 + 1e-12) and j_mine - j_best <= 1e-6 * abs(j_best)
            # While the bounds are strongly active the two optima are close (measured 4e-3 and
            # 4e-2 at t = 0.1 s); away from them r_d = 0.1 against m = 0.3 m/s biases the
            # interior (the r_d y/m term of the barrier is r_d/(2 R m) ≈ 17 % of the input
            # cost's gradient, control::limits): measured 5 % at t = 1 s, 10 % at t = 2 s.
            assert rel_hard < (0.05 if k <= 50 else 0.15), (t, rel_hard)
            # Feasible for the hard problem, and nearly optimal there too.
            jh_mine, jh_best = hard.cost(mine, z, horizon, a, b), hard.cost(strict, z, horizon, a, b)
            assert jh_best - 1e-12 <= jh_mine, (t, jh_mine, jh_best)
            if k <= 50:
                assert jh_mine <= jh_best * (1 + 1e-3), (t, jh_mine, jh_best)
    print(name, [tuple(round(float(v), 7) for v in f) for f in found])
    # The bounds are active where the comparison is made: the hard optimum touches them.
    assert found[0][5] > 1 - 1e-6 and found[0][1] > 0.99


def test_bounded_run_reports_the_bounds_and_the_terminal_region(bounded):
    """metrics.json's limits block: the bounded RHC's own command never breaks a bound; the
    saturated unconstrained command does and leaves the field of view; Lemma 1's terminal
    law is outside the bounds from t = 0."""
    b = visrhc.simulate(bounded, controller="rhc", desired="constant").metrics
    s = visrhc.simulate(bounded.with_overrides({"limits.mode": "saturate"}), controller="rhc",
                        desired="constant").metrics
    keys = ("integrated_cost", "convergence_time_s", "min_fov_margin")
    print({k: (b[k], s[k]) for k in keys}, b["limits"], s["limits"])
    assert b["limits"]["enforced_by"] == "problem" and s["limits"]["enforced_by"] == "saturation"
    assert b["limits"]["max_command_ratio"] < 1.0 < s["limits"]["max_command_ratio"]
    assert b["limits"]["terminal_law_first_outside_time_s"] == 0.0
    assert b["integrated_cost"] < s["integrated_cost"]
    assert b["min_fov_margin"] > 0.0 > s["min_fov_margin"]


def _norm_scenario(bounded, axes_too):
    text = SEED_BOUNDED.read_text()
    bounds = "v_norm_max = 0.4\nw_norm_max = 1.2"
    if axes_too:
        bounds = "v_max = 0.3\nw_max = 1.0\n" + bounds
    assert "v_max = 0.3\nw_max = 1.0" in text
    return visrhc.Scenario.from_toml(text.replace("v_max = 0.3\nw_max = 1.0", bounds, 1))


@pytest.mark.parametrize("axes_too", [False, True], ids=["norm", "norm and box"])
def test_norm_bounded_cgmres_tracks_the_ipopt_optimum(bounded, axes_too):
    """Norm bounds ``‖v‖ ≤ 0.4``, ``‖ω‖ ≤ 1.2`` (alone, and with the box): the C/GMRES
    sequence is IPOPT's optimum of the same discretized problem (the norm dummies
    eliminated: ``−r_d √(n² − ‖w‖²)``), the norm bounds active, never broken; and it is
    close to the optimum with the bounds as hard constraints while they are active."""
    s = _norm_scenario(bounded, axes_too)
    solver, same, hard, start = _started(s, "tilted desired frame, moving")
    m, _ = solver.limits()
    n = np.array(solver.norm_limits())
    assert np.all(n == [0.4, 1.2]) and (np.all(np.isinf(m)) != axes_too)
    a, b = solver.command_map()

    def ratios(inputs):
        y = inputs[:, :6] @ a.T + b
        return np.maximum(np.max(np.abs(y) / m, axis=1),
                          np.max(np.linalg.norm(y.reshape(-1, 2, 3), axis=2) / n, axis=1))

    found = []
    for k, t, u, (g_ec, g_ee) in _closed_loop(solver, *start):
        assert ratios(u[None, :])[0] < 1.0, t
        if k in (50, 100, 250, 500, 1000):
            z = _core.RhcSolver.prediction_state(g_ec, g_ee)
            horizon = solver.horizon(t + DT)
            mine = solver.inputs()
            best = optimum(same.solve(z, horizon, a, b, mine))
            strict = optimum(hard.solve(z, horizon, a, b, mine))
            rel_c = rel_diff(mine[:, :6], best[:, :6])
            rel = rel_diff(mine, best)
            rel_hard = rel_diff(mine, strict)
            j_mine, j_best = same.cost(mine, z, horizon, a, b), same.cost(best, z, horizon, a, b)
            found.append((t, ratios(mine).max(), ratios(strict).max(), rel_c, rel, rel_hard))
            # Measured: camera half 5.6e-3 at t = 0.1 s settling to 1e-3 at 0.2 s, 2e-4 from
            # 0.5 s (norm bounds alone; 3e-5 to 7e-5 with the box), whole sequence 3e-3 at
            # 0.5 s, 1e-4 from 1 s; the hard optimum 0.7–8 % away.
            assert rel_c < (1e-2 if k <= 50 else 2e-3 if k <= 100 else 1e-3), (t, rel_c)
            assert rel < (1e-2 if k <= 250 else 1e-3), (t, rel)
            assert j_best <= j_mine * (1 + 1e-12) and j_mine - j_best <= 1e-6 * abs(j_best)
            assert rel_hard < (0.05 if k <= 50 else 0.15), (t, rel_hard)
    print(axes_too, [tuple(round(float(v), 7) for v in f) for f in found])
    # The bounds are active where the comparison is made: the hard optimum touches them.
    assert found[0][2] > 1 - 1e-6 and found[0][1] > 0.99
