"""Figures of runs (matplotlib, Agg backend: no display needed).

- :mod:`visrhc.figures.runs`: Figs. 4–5, every method in a panel per camera model and family, per-run and sweep figures.
- :mod:`visrhc.figures.rerun_export`: a run as a Rerun recording (the rerun extra).
- :mod:`visrhc.figures.arm`: the joints against their limits and the 3-D arm view.
- :mod:`visrhc.figures.video`: the animation of a run (``visrhc run … --video``);
  :mod:`visrhc.figures.frames`: the camera's images re-rendered from the logged poses for it.
"""
