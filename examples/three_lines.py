"""Three lines from import to a saved figure: the seed scenario (the paper's Section VI) with
the proposed method, its metrics, trajectory and figures written to ``out/three_lines/``
(``image_plane.png``: every feature's path inside the field of view D; ``errors.png``)."""

import visrhc

result = visrhc.simulate(visrhc.Scenario.load("seed"))
result.save("out/three_lines", force=True)

print(result.status, "converged at", result.metrics["convergence_time_s"], "s; files in out/three_lines/")
