"""Figures of runs and comparisons (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from visrhc.result import SimulationResult

MM = 1e3
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray"]


def _fov(ax: Axes, camera: Any) -> None:
    (x0, x1), (y0, y1) = camera.fov_x, camera.fov_y
    ax.add_patch(
        Rectangle((x0 * MM, y0 * MM), (x1 - x0) * MM, (y1 - y0) * MM, fill=False, lw=1.5, ec="k",
                  label="field of view D")
    )


def image_plane(
    result: SimulationResult,
    ax: Axes | None = None,
    linestyle: str = "-",
    label: str | None = None,
    fov: bool = True,
    marks: bool = True,
) -> Axes:
    """Feature trajectories ``f(t)`` in mm, ``f(0)`` as circles and the last sample as crosses."""
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 6))
    f = result.arrays["f"] * MM
    if fov and result.scenario is not None:
        _fov(ax, result.scenario.camera)
    for i in range(f.shape[1]):
        ax.plot(f[:, i, 0], f[:, i, 1], linestyle, color=COLORS[i % len(COLORS)], lw=1.4,
                label=(label if i == 0 else None))
        if marks:
            ax.plot(f[0, i, 0], f[0, i, 1], "o", color=COLORS[i % len(COLORS)], ms=6, mfc="none")
            ax.plot(f[-1, i, 0], f[-1, i, 1], "x", color=COLORS[i % len(COLORS)], ms=7)
    ax.set_xlabel("$f_x$ (mm)")
    ax.set_ylabel("$f_y$ (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    return ax


def errors(result: SimulationResult, axes: Sequence[Axes] | None = None) -> Sequence[Axes]:
    """Position error components and norm (m) and rotation error (rad) against g_cdf."""
    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    t = result.arrays["t"]
    pe = result.position_error()
    for k, name in enumerate("xyz"):
        axes[0].plot(t, pe[:, k], label=f"$p_{name}$ error")
    axes[0].plot(t, np.linalg.norm(pe, axis=1), "k--", lw=1, label="‖p error‖")
    axes[0].set_ylabel("position error (m)")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].grid(alpha=0.3)
    axes[1].semilogy(t, np.maximum(result.rotation_error(), 1e-16), color="tab:purple")
    axes[1].semilogy(t, np.maximum(np.linalg.norm(pe, axis=1), 1e-16), color="k", lw=0.8, alpha=0.6,
                     label="‖p error‖ (m)")
    axes[1].set_ylabel("rotation error (rad)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(loc="best", fontsize=8)
    axes[1].grid(alpha=0.3, which="both")
    return axes


def save_run_figures(result: SimulationResult, out: Path) -> None:
    fig, ax = plt.subplots(figsize=(5.5, 6))
    image_plane(result, ax=ax)
    m = result.metrics
    ax.set_title(f"{m['controller']} / {m['desired_motion']}: features, ○ start, × end", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "image_plane.png", dpi=130)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    errors(result, axes=axes)
    axes[0].set_title(f"{m['controller']} / {m['desired_motion']}: error against $g_{{cdf}}$", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=130)
    plt.close(fig)
