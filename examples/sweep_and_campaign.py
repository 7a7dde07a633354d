"""A robustness sweep and a small random-start campaign.

The sweep draws variants of the seed scenario (the initial pose and the observer's initial
estimate perturbed) and runs each with the proposed and the previous method; the campaign
runs the shipped ``random_starts`` study from a few random initial poses on a Dask
LocalCluster and reports each method's success rate with its Wilson 95 % interval. The
campaign's worker processes are spawned, so the script keeps its work under
``if __name__ == "__main__"``. Needs the ``studies`` extra (Dask, pyarrow).

``VISRHC_EXAMPLE_RUNS`` (default 20) sets the number of variants and of starts.
"""

import os
import tomllib
from importlib.resources import files

from visrhc import Scenario
from visrhc.studies.campaign import CampaignSpec, run_campaign
from visrhc.studies.sweep import sweep


def main() -> None:
    runs = int(os.environ.get("VISRHC_EXAMPLE_RUNS", 20))

    result = sweep(
        Scenario.load("seed"),
        runs=runs,
        vary=["initial.position=normal:0.01", "initial.estimate_position=uniform:0.02"],
        desired=["navigation", "constant"],
    )
    result.write("out/sweep", force=True)
    for method, group in result.summary()["groups"].items():
        print("sweep", method, group["success_rate"])

    shipped = files("visrhc") / "campaigns" / "random_starts.toml"
    spec = tomllib.loads(shipped.read_text(encoding="utf-8"))
    spec.update(runs=runs, chunk_size=max(1, runs // 4))
    campaign = run_campaign(CampaignSpec.from_dict(spec), "out/campaign", workers=2, force=True, dashboard=False)
    for method, m in campaign.summary["methods"].items():
        print("campaign", method, m["success_interval"])


if __name__ == "__main__":
    main()
