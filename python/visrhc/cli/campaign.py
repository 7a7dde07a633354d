"""``visrhc campaign CAMPAIGN --out DIR``: a random-start campaign (issue 11) on Dask, resumable,
summarized per method with Wilson intervals (see :mod:`visrhc.campaign`, :mod:`visrhc.engine`)."""

from __future__ import annotations

import argparse
import sys

from visrhc.cli.common import EXIT_CHUNK_FAILED, EXIT_INTERRUPTED, UserError, add_command, add_out
from visrhc.report import command_line, text_table


def _command(args: argparse.Namespace) -> str:
    """The command echoed in summary.md: the options that change what is computed or where.
    ``--scheduler``/``--workers`` do not change the results, so they are left out."""
    parts = ["visrhc", "campaign", args.campaign, "--out", args.out]
    if args.chunk_size is not None:
        parts += ["--chunk-size", str(args.chunk_size)]
    return command_line(parts)


def _table(summary: dict) -> str:
    rows = [["method", "valid", "success [95 % CI]", "left D", "conv. p50 / p90 (s)", "failures"]]
    for key, m in summary["methods"].items():
        lo, hi = m["success_interval"]
        rate = "—" if m["success_rate"] is None else f"{100 * m['success_rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
        left = "—" if m["left_view_share"] is None else f"{100 * m['left_view_share']:.1f} %"
        ct = m["convergence_time_s"]
        conv = " / ".join("never" if v is None else f"{v:.2f}" for v in (ct["p50"], ct["p90"]))
        failures = ", ".join(f"{k}: {v}" for k, v in m["failures"].items()) or "none"
        rows.append([key, str(m["valid"]), rate, left, conv, failures])
    return text_table(rows)


def cmd_campaign(args: argparse.Namespace) -> int:
    """Run a random-start campaign on Dask and summarize how often each method works.

    Sample the initial poses of CAMPAIGN (a campaign TOML file, or the name of a shipped one such
    as random_starts), run each with every controller x desired motion on Dask (a LocalCluster of
    one worker process per core unless --scheduler or DASK_SCHEDULER_ADDRESS names a cluster),
    write each finished chunk as DIR/chunks/chunk-NNNNNN.parquet, then DIR/summary.json,
    DIR/summary.md and the figures. Rerunning the same command resumes: finished chunks are
    skipped. Exit code 0 when the summary is written; 2 on a user error (bad campaign file, a DIR
    holding another study, no scheduler at ADDR); 1 when a chunk raised; 130 on Ctrl-C (finished
    chunks kept).
    """
    from visrhc.campaign import CampaignError, run_campaign
    from visrhc.engine import ChunkFailed, EngineError, StudyInterrupted
    from visrhc.store import StoreError

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: must be ≥ 1, got {args.workers}")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UserError(f"--chunk-size: must be ≥ 1, got {args.chunk_size}")
    echo = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    try:
        result = run_campaign(
            args.campaign, args.out, args.scheduler, workers=args.workers, chunk_size=args.chunk_size,
            figures=not args.no_plots, dashboard=not args.quiet, echo=echo or (lambda _line: None),
            command=_command(args),
        )
    except (CampaignError, StoreError) as e:
        raise UserError(str(e)) from None
    except ChunkFailed as e:
        print(f"visrhc: error: {e} (finished chunks kept in {args.out})", file=sys.stderr)
        return EXIT_CHUNK_FAILED
    except EngineError as e:  # no scheduler at that address, bad --workers, no dask
        raise UserError(str(e)) from None
    except StudyInterrupted as e:
        print(f"visrhc: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not args.quiet:
        print(_table(result.summary))
        print(f"wrote {result.report.out_dir}/" + ", ".join(p.name for p in result.paths))
    return 0


EXAMPLES = """\
example:
  visrhc campaign random_starts --out results/campaign
  visrhc campaign random_starts --out results/campaign --scheduler tcp://10.0.0.5:8786
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Adds ``visrhc campaign CAMPAIGN --out DIR [--scheduler ADDR] [--workers N] ...``."""
    p = add_command(sub, "campaign", cmd_campaign, epilog=EXAMPLES)
    p.add_argument("campaign", help="campaign TOML file or shipped campaign name (random_starts)")
    add_out(p)
    p.add_argument("--scheduler", metavar="ADDR",
                   help="address of a running Dask scheduler, tcp://HOST:PORT (default: $DASK_SCHEDULER_ADDRESS, "
                        "else a LocalCluster)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the LocalCluster (default: one per core; ignored with --scheduler)")
    p.add_argument("--chunk-size", type=int, metavar="N",
                   help="starts per task (default: the campaign's chunk_size; the results do not depend on it, "
                        "but a directory keeps the chunk size it was started with)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
