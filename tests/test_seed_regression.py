"""Bitwise regression of the seed reproduction.

The four runs of ``visrhc reproduce seed`` ({rhc, passivity} × {navigation, constant}) are
pinned by a SHA-256 of every logged array, taken before the architecture rework: a
restructuring of the code must leave each trajectory identical to the last bit. A change
that is meant to alter the numbers updates the pin in the same commit and says why.

The two RHC pins were updated once, for issue 12 (speed): the angle series by Estrin's
scheme (rounding only: |Δu| ≤ 5.7e-12) and the products with F_U differenced from the base
point F(U, x, t) (kmax + 2 evaluations of F, not kmax + 3). Against the pins before:
|Δu| ≤ 2.7e-7 (rhc/constant, max |u| 3.3; 8e-8 relative), less than halving or doubling
the forward-difference step h moves u (5.5e-7, 1.1e-6); the navigation runs' applied twist
V_wc is unchanged to the bit. The passivity pins are untouched.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import visrhc

#: Channels pinned: every logged array of a run (the list as it stood when pinned), each
#: hashed under its name at pinning time: the navigation function's ``phi`` is now
#: ``nav_phi`` (renamed apart from the rotation potential φ(R)).
CHANNELS = (
    "t", "f", "f_bar", "f_cd", "g_co", "g_co_est", "g_cd", "x", "u",
    "V_wc", "V_cd", "V", "stage_cost", "residual", "fallback", "phi",
)  # fmt: skip
#: Pinned name → the channel that carries it today.
RENAMED = {"phi": "nav_phi"}

PINNED = {
    "rhc/navigation": "1227a36fdeeb183c1f89fe5332028a72fe54fcdc73b08b0f117fa8441faa3adf",
    "rhc/constant": "f7728e3117e111ae5e67dcbf566e3db0020e6e05f66794763639416659fff1bc",
    "passivity/navigation": "3cc98a922f82573b58bdeb970ece8b2fdcfda3f9f0725861774ab3c49e1c3bb0",
    "passivity/constant": "635608bd5580a24cab87263d97b6a60dd35dca300baa9cdf08fe20f051918c91",
}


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


@pytest.mark.parametrize("key", sorted(PINNED))
def test_seed_reproduction_trajectories_are_bitwise_pinned(key: str) -> None:
    controller, desired = key.split("/")
    result = visrhc.simulate(visrhc.Scenario.seed(), controller=controller, desired=desired)
    assert result.status == "ok"
    assert trajectory_digest(result) == PINNED[key], key
