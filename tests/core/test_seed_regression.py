"""Bitwise regression of the seed reproduction.

The four runs of ``visrhc reproduce seed`` ({rhc, passivity} × {navigation, constant}) are
pinned by a SHA-256 of every logged array: a restructuring of the code must leave each
trajectory identical to the last bit. A change that is meant to alter the numbers updates
the pin in the same commit and says why. The portable build and the AVX2/FMA build of the
sweep have pins of their own.

The pins fix these arithmetic choices of the hot path, each of which rounds differently
from its textbook form; the largest differences from that form on the seed runs are given
against the scale of the quantity (max |u| 3.3 on rhc/constant, max |V_wc| 1.3), and on
rhc/constant halving h moves u by 5.5e-7, far above every one of them:

- the angle series by Estrin's scheme and the Givens radius without libm's ``hypot``:
  |Δu| ≤ 7.1e-12, |Δx| ≤ 4.0e-14 (the passivity runs do not use them);
- the navigation function's powers for κ = 1 by multiplication and ``sqrt`` instead of
  ``powf``: |Δg_cd| ≤ 5.3e-15, |Δg_co| ≤ 3.6e-15, |ΔV_wc| ≤ 5.2e-14;
- in the FMA build, GMRES's vector passes in AVX2 with fused multiply-adds
  (``solver/kernels.rs``), which round and sum in another order: |Δu| ≤ 5.1e-12,
  |Δx| ≤ 3.1e-14, |Δg_co| ≤ 3.2e-14;
- the RHC's C/GMRES update differencing its products with F_U from the right-hand side's
  base point F(U + h U̇, x_h, t_h) rather than a third one
  (``OcpProblem::shared_base_point``, kmax + 2 evaluations of F rather than kmax + 3):
  |Δu| ≤ 2.4e-11, |Δx|, |Δg_co| ≤ 1.2e-13;
- GMRES stopping before kmax once its residual is 1e-8 of the warm start's
  (``gmres_rtol``; 3.26 iterations per update on rhc/constant, 3.0 on rhc/navigation,
  rather than 5): |Δu| ≤ 2.6e-11, |Δx|, |Δg_co| ≤ 1.4e-13;
- the planner's and the observer's rank-safe solve of ``J_Lᵀ J_L`` (eqs. 34 and 6) by
  ``L D Lᵀ`` rather than Cholesky (``linalg::ldlt6``), without square roots and with one
  division a pivot: |Δg_cd|, |Δg_co| ≤ 3.1e-15 (max 2.9), |ΔV_wc| ≤ 6.4e-14,
  |ΔV_cd| ≤ 4.5e-14. The constant-goal runs do not depend on it: with an ideal sensor the
  observer's residual, and so its solve, is zero.

On rhc/navigation the control u is itself ~1e-14, and its differences stay below 4e-23.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc import _core

#: Channels pinned: every logged array of a run that the pins cover, each hashed under the
#: pin's name for it; the navigation function's ``phi`` is the channel ``nav_phi`` (a name
#: apart from the rotation potential φ(R)).
CHANNELS = (
    "t", "f", "f_bar", "f_cd", "g_co", "g_co_est", "g_cd", "x", "u",
    "V_wc", "V_cd", "V", "stage_cost", "residual", "fallback", "phi",
)  # fmt: skip
#: Pinned name → the channel that carries it.
RENAMED = {"phi": "nav_phi"}

PINNED = {
    "rhc/navigation": "1522c81136b3f8201e5e42ab889927929103aebce302e3ae85acb64e298141b9",
    "rhc/constant": "3b652cd119a21f3d7c8e8c4767f51ff822a54ef610f7e466ce954169bd72db88",
    "passivity/navigation": "5965ae0505b6e7f18dd360366aa3df9a147a7ca81c40475f47452daf942cabd3",
    "passivity/constant": "635608bd5580a24cab87263d97b6a60dd35dca300baa9cdf08fe20f051918c91",
}
#: The RHC runs on the AVX2/FMA build of the seed problem's sweep (``_core.simd_path()``
#: is ``"fma"``), which rounds ``a b + c`` once: |Δu| ≤ 2.0e-11 against the portable pins.
PINNED_FMA = PINNED | {
    "rhc/navigation": "40bee42c560df5bdfefe67bbc24b335eeae88b0bef42e2e197e69b2531abe778",
    "rhc/constant": "78cbdc4e43c288ada82c142e7c73de6603957662826c45b545c916ec313ea0c3",
}
PINS = {"portable": PINNED, "fma": PINNED_FMA}


def trajectory_digest(result: visrhc.SimulationResult) -> str:
    """SHA-256 over each channel's name, dtype, shape and raw bytes, in a fixed order."""
    h = hashlib.sha256()
    for name in CHANNELS:
        a = np.ascontiguousarray(getattr(result, RENAMED.get(name, name)))
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def run_digest(key: str) -> str:
    """The digest of the seed run ``key`` (``controller/desired``), asserted to end ok."""
    controller, desired = key.split("/")
    result = visrhc.simulate(visrhc.Scenario.seed(), controller=controller, desired=desired)
    assert result.status == "ok", key
    return trajectory_digest(result)


@pytest.mark.parametrize("key", sorted(PINNED))
def test_seed_reproduction_trajectories_are_bitwise_pinned(key: str) -> None:
    """This process's arithmetic (the FMA build where the CPU has it) against its pin."""
    assert run_digest(key) == PINS[_core.simd_path()][key], key


def test_portable_arithmetic_is_pinned_too() -> None:
    """``VISRHC_SIMD=portable`` (a fresh process: the core reads it once) reproduces the
    portable pins, the numbers of a CPU without FMA, on any machine."""
    script = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); from visrhc import _core; "
        "from test_seed_regression import run_digest; "
        "print(json.dumps({'path': _core.simd_path(), **{k: run_digest(k) for k in sys.argv[2:]}}))"
    )
    env = dict(os.environ, VISRHC_SIMD="portable")
    keys = sorted(PINNED)
    done = subprocess.run(
        [sys.executable, "-c", script, str(Path(__file__).parent), *keys],
        env=env, capture_output=True, text=True, check=True, timeout=300,
    )
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got.pop("path") == "portable"
    assert got == PINNED
