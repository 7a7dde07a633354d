"""The navigation-function planner alone, offline (Sec. V, eqs. 29–41): the desired path
g_cd(t) from the seed's start to its goal, with the navigation function ϕ falling along it and
every planned image inside the field of view D. Writes ``out/offline_plan.png``.

``VISRHC_EXAMPLE_DURATION`` (seconds, default 6) shortens the plan.
"""

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import visrhc  # noqa: E402

duration = float(os.environ.get("VISRHC_EXAMPLE_DURATION", 6.0))
path = visrhc.plan_path(visrhc.Scenario.load("seed"), duration=duration)

print(f"{len(path.t)} samples; ϕ from {path.nav_phi[0]:.3f} to {path.nav_phi[-1]:.2e}; "
      f"smallest margin to the border of D {path.margin.min():+.4f}; {path.status}")

fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
a.plot(path.t, path.nav_phi)
a.set(xlabel="t (s)", ylabel="ϕ(f_cd)", title="navigation function along the plan", yscale="log")
b.plot(path.t, path.g_cd[:, :3, 3], label=["x", "y", "z"])
b.set(xlabel="t (s)", ylabel="position of g_cd (m)", title="planned camera position")
b.legend()
fig.tight_layout()
Path("out").mkdir(exist_ok=True)
fig.savefig("out/offline_plan.png", dpi=120)
