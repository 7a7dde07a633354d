"""Benchmarks: the timing distributions of ``visrhc bench``.

- :mod:`visrhc.bench.timing`: the controller's update (C/GMRES, Sec. IV), the planner (Sec. V) and
  whole runs, as distributions with their spread.
- :mod:`visrhc.bench.engine`: seed-length runs per second through the study engine.
"""
