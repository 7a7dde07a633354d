"""``visrhc scenarios`` and ``visrhc campaigns``: the shipped files, loadable by name, each
with its one-line description (the file's first comment line)."""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

from visrhc.cli.common import add_command
from visrhc.files import read_bounded_text


def shipped(folder: str) -> list[tuple[str, str]]:
    """``(name, description)`` of each TOML file shipped in ``visrhc/<folder>``, sorted by name."""
    root = Path(str(resources.files("visrhc") / folder))
    what = "scenario file" if folder == "scenarios" else "campaign file"
    return [(p.stem, description(p, what)) for p in sorted(root.glob("*.toml"))]


def description(path: Path, what: str = "scenario file") -> str:
    """The first comment line of a TOML file, without its ``#`` (empty when it has none)."""
    for line in read_bounded_text(path, what).splitlines():
        text = line.strip()
        if text.startswith("#") and text.strip("# "):
            return text.lstrip("#").strip()
        if text and not text.startswith("#"):
            break
    return ""


def _print(rows: list[tuple[str, str]]) -> int:
    width = max((len(name) for name, _ in rows), default=0)
    for name, text in rows:
        print(f"{name:<{width}}  {text}".rstrip())
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    """List the shipped scenarios, each with its description.

    The names print one a line with the file's description; each name is loadable anywhere
    in place of a path: visrhc run NAME, Scenario.load("NAME").
    """
    return _print(shipped("scenarios"))


def cmd_campaigns(args: argparse.Namespace) -> int:
    """List the shipped campaigns, each with its description.

    The names print one a line with the file's description; each name is loadable anywhere
    in place of a path: visrhc campaign NAME, CampaignSpec.load("NAME").
    """
    return _print(shipped("campaigns"))


def register(sub: argparse._SubParsersAction) -> None:
    """Adds ``visrhc scenarios`` and ``visrhc campaigns``."""
    add_command(sub, "scenarios", cmd_scenarios)
    add_command(sub, "campaigns", cmd_campaigns)
