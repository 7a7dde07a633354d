"""Progress on a terminal: ``reproduce`` and ``campaign`` draw ``runs done/total`` and the time
left when stderr is a TTY (a pseudo-terminal here), and nothing when it is not."""

import io
import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import pytest

from visrhc.cli.common import progress_eta

from ..conftest import run_cli

LINE = re.compile(r"(reproduce|campaign): (\d+)/(\d+) runs, \d+ s(, about \d+ s left)?")


def _on_a_pty(*args: str) -> tuple[int, str]:
    """Runs the command with its stderr on a pseudo-terminal; its exit code and what it drew there."""
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "visrhc.cli", *args], stderr=slave, stdout=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the other end closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return p.wait(timeout=600), b"".join(chunks).decode(errors="replace")


def _draws(text: str) -> list[tuple[int, int, bool]]:
    return [(int(m[2]), int(m[3]), m[4] is not None) for m in LINE.finditer(text)]


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_display_counts_up_to_the_total_and_ends_its_line() -> None:
    term = _Terminal()
    cb = progress_eta("campaign", per=lambda c: min(20 * c, 50), stream=term)
    for done in (1, 2, 3):
        cb(done, 3)
    text = term.getvalue()
    draws = _draws(text)
    assert draws[0] == (20, 50, True) and draws[-1] == (50, 50, False)
    assert text.endswith("\n") and text.count("\n") == 1
    assert progress_eta("x", stream=io.StringIO()) is None  # not a terminal: no display


def test_reproduce_shows_its_progress_on_a_terminal_only(tmp_path: Path) -> None:
    code, text = _on_a_pty("reproduce", "seed", "--scenario", "estimation_error", "--out", str(tmp_path / "a"),
                           "--jobs", "1", "--set", "simulation.duration=4")
    assert code == 0, text
    draws = _draws(text)
    total = draws[-1][1]
    assert total == 16 and draws[-1] == (16, 16, False)
    assert [d for d, _, _ in draws] == sorted(d for d, _, _ in draws)
    assert any(left for _, _, left in draws[:-1])
    r = run_cli("reproduce", "seed", "--scenario", "estimation_error", "--out", str(tmp_path / "b"), "--jobs", "1",
                "--set", "simulation.duration=4")
    assert r.returncode == 0, r.stderr
    assert not LINE.search(r.stderr) and "\r" not in r.stderr


def test_campaign_shows_its_progress_on_a_terminal(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    pytest.importorskip("pyarrow")
    code, text = _on_a_pty("campaign", "random_starts", "--out", str(tmp_path / "c"), "--workers", "1",
                           "--no-plots", "--set", "runs=4", "--set", "chunk_size=2", "--set", "controllers=['rhc']",
                           "--set", "overrides.simulation.duration=0.3")
    assert code == 0, text
    draws = _draws(text)
    assert draws and draws[-1] == (4, 4, False), text
