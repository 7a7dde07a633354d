"""`visrhc bench`: the command runs and reports well-formed distributions (no timing is asserted)."""

import json
import math
import signal
import subprocess

import pytest

from visrhc import cli
from visrhc.bench import timing as bench
from visrhc.reference import rhc as reference
from visrhc.registry import CONTROLLERS, DESIRED

from ..conftest import one_error_line, run_cli


def _well_formed(d):
    assert d["n"] > 0
    assert 0 < d["p50"] <= d["p90"] <= d["p99"] <= d["max"]


def test_bench_json_reports_every_distribution(capsys):
    assert cli.main(["bench", "--json", "--passes", "1", "--repeats", "1", "--no-ipopt"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["deadline_us"] == pytest.approx(2000.0)
    assert r["rhc_update"]["n"] == 3001  # one replay of the seed's closed loop
    _well_formed(r["rhc_update"])
    _well_formed(r["planner_step"])
    assert set(r["simulation"]) == {f"{c}/{d}" for c in CONTROLLERS for d in DESIRED}
    for d in r["simulation"].values():
        _well_formed(d)
    _well_formed(r["reproduction"])
    _well_formed(r["study_run"])
    assert 0 <= r["rhc_update_over_deadline"] <= r["rhc_update"]["n"]
    assert r["vpc_update"]["n"] == 3001  # one replay of the seed's VPC loop
    _well_formed(r["vpc_update"])
    assert 0 <= r["vpc_update_over_deadline"] <= r["vpc_update"]["n"]


def test_steady_bench_reports_the_median_and_range_over_processes(seed):
    r = bench.steady_bench(seed, processes=2, passes=1, repeats=1, with_ipopt=False)
    assert r["processes"] == 2
    for d in (r["rhc_update"], r["planner_step"], r["reproduction"], *r["simulation"].values()):
        a = d["across_processes"]
        assert a["n"] == 2
        for stat in ("p50", "p99"):
            lo, mid, hi = a[stat]["min"], a[stat]["median"], a[stat]["max"]
            assert 0 < lo <= mid <= hi and mid == pytest.approx((lo + hi) / 2)  # the median of two
        assert a["p50"]["min"] <= d["p50"] <= a["p50"]["max"]  # the first process is one of them
    assert "median and range over 2 processes" in bench.table(r)
    with pytest.raises(ValueError, match="^processes: must be an integer"):
        bench.steady_bench(seed, processes=0)


def test_ctrl_c_keeps_the_bench_processes_that_finished(seed, monkeypatch, capsys):
    """Ctrl-C during the third of four processes: the figures are over the two that
    finished, and say so; during the first, the interrupt propagates (nothing to keep)."""
    one = json.dumps(bench.run_bench(seed, passes=1, repeats=1, with_ipopt=False))
    calls = []

    def fake_run(cmd, interrupt_at, child_rc=None):
        calls.append(cmd)
        if len(calls) == interrupt_at:
            if child_rc is None:
                raise KeyboardInterrupt
            return subprocess.CompletedProcess(cmd, child_rc, "", "visrhc: interrupted\n")
        return subprocess.CompletedProcess(cmd, 0, one, "")

    for child_rc in (None, 130, -signal.SIGINT):  # ours first, or the child's exit first
        calls.clear()
        monkeypatch.setattr(subprocess, "run", lambda cmd, rc=child_rc, **_: fake_run(cmd, 3, rc))
        r = bench.steady_bench(seed, processes=4, passes=1, repeats=1, with_ipopt=False)
        assert len(calls) == 3
        assert r["processes"] == 2 and r["interrupted"] == {"processes_requested": 4, "processes_done": 2}
        assert r["rhc_update"]["across_processes"]["n"] == 2
        assert "median and range over 2 processes" in bench.table(r)
    calls.clear()
    assert cli.main(["bench", "--processes", "4", "--passes", "1", "--repeats", "1", "--no-ipopt"]) == 130
    out, err = capsys.readouterr()
    assert "median and range over 2 processes" in out
    assert err.strip() == "visrhc: interrupted after 2 of 4 processes; the figures above are over those"
    calls.clear()
    monkeypatch.setattr(subprocess, "run", lambda cmd, **_: fake_run(cmd, 1))
    with pytest.raises(KeyboardInterrupt):
        bench.steady_bench(seed, processes=4, passes=1, repeats=1, with_ipopt=False)
    calls.clear()
    assert cli.main(["bench", "--processes", "4", "--no-ipopt"]) == 130
    out, err = capsys.readouterr()
    assert out == "" and err.strip() == "visrhc: interrupted"


@pytest.mark.skipif(not reference.available(), reason="casadi is not installed")
def test_ipopt_timing_runs_on_the_same_problem(seed):
    d = bench.ipopt_warm_started(seed, states=3)
    assert d is not None and d["n"] == 3
    _well_formed(d)


def test_bench_engine_times_the_same_runs_three_ways_and_finds_them_identical() -> None:
    pytest.importorskip("distributed")
    r = run_cli("bench", "--engine", "3", "--workers", "1", "--chunk-size", "2", "--json", timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["identical_records"] is True and (out["runs"], out["workers"], out["chunk_size"]) == (3, 1, 2)
    for k in ("sequential_runs_per_s", "threads_runs_per_s", "engine_runs_per_s", "engine_steady_runs_per_s"):
        assert math.isfinite(out[k]) and out[k] > 0.0
    assert one_error_line(run_cli("bench", "--engine", "0")) == "visrhc: error: --engine: must be ≥ 1, got 0"


def test_bench_engine_campaign_option_errors_are_one_line() -> None:
    from pathlib import Path

    import visrhc

    shipped = ", ".join(sorted(p.stem for p in (Path(visrhc.__file__).parent / "campaigns").glob("*.toml")))
    for argv, line in [
        (["--campaign", "random_starts_rendered"], "visrhc: error: --campaign: needs --engine RUNS"),
        (["--engine", "2", "--campaign", "nope"],
         f"visrhc: error: --campaign: nope: no such campaign file, nor a shipped campaign (shipped: {shipped})"),
    ]:
        assert one_error_line(run_cli("bench", *argv)) == line


def test_bench_times_the_bounded_rhc_only_with_limits():
    """`[limits]` adds the bounded RHC's update distribution (one replay of the same loop)
    and the bounded/saturate comparison; the binding alone, without `[limits]`, is a
    ScenarioError naming the field."""
    from visrhc import ScenarioError, _core
    from visrhc.reproduce.bounded import LIMITS_SCENARIO
    from visrhc.scenario import Scenario

    r = bench.run_bench(Scenario.load(LIMITS_SCENARIO), passes=1, repeats=1, with_ipopt=False)
    assert r["rhc_bounded_update"]["n"] == r["rhc_update"]["n"] == 3001
    _well_formed(r["rhc_bounded_update"])
    assert set(r["limits_comparison"]) == {"bounded", "saturate"}
    with pytest.raises(ScenarioError, match=r"^limits: the bounded RHC needs a \[limits\] table$"):
        _core.bench_bounded_rhc_updates(Scenario.seed()._core, 1)
