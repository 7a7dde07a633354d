"""The report writer of every study: numbers as text, markdown and terminal tables, the command echo.

``visrhc reproduce`` (report.md, the terminal table) and ``visrhc sweep`` (summary.md, the
terminal table) write their figures through these functions, so that a number, a table and
the command that produced a file look the same in every report.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from visrhc.registry import is_ok, status_text


def is_real(v: Any) -> bool:
    """Whether ``v`` is a real number (an int or a float, not a boolean)."""
    return isinstance(v, float) or (isinstance(v, int) and not isinstance(v, bool))


def num(v: Any, digits: int = 4, none: str = "never") -> str:
    """A figure as text: floats to ``digits`` significant digits, booleans as yes/no, NaN as
    ``n/a`` and ``None`` as ``none`` ("never" for a time that never came, "—" for a figure
    that no run has)."""
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        return f"{v:.{digits}g}"
    return str(v)


def markdown_table(columns: Sequence[str], rows: Iterable[tuple[str, Sequence[str]]]) -> str:
    """A markdown table with an empty corner, one column per key (in code font) and one row
    per ``(label, cells)``."""
    head = "| | " + " | ".join(f"`{k}`" for k in columns) + " |"
    rule = "| --- |" + " --- |" * len(columns)
    body = [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
    return "\n".join([head, rule, *body])


def cell_rows(entries: Mapping[str, Any], columns: Sequence[tuple[str, Any]]) -> list[list[str]]:
    """One row per ``(key, entry)`` of ``entries``: each column's ``cell(key, entry)``, or ``—``
    where the entry lacks the figure (a ``KeyError`` or ``TypeError`` from its cell)."""
    rows = []
    for key, e in entries.items():
        row = []
        for _, cell in columns:
            try:
                row.append(cell(key, e))
            except (KeyError, TypeError):
                row.append("—")
        rows.append(row)
    return rows


def text_table(rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table for the terminal: the first row is the header, columns padded to
    their widest cell, two spaces apart, no trailing blanks."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows)


def command_line(words: Iterable[str | Path | int]) -> str:
    """The shell command that reruns a study, quoted for copy and paste."""
    return shlex.join(str(w) for w in words)


def command_section(command: str | None) -> list[str]:
    """The closing ``## Command`` section of a report (nothing without a command)."""
    if not command:
        return []
    return ["## Command", "", "```", command, "```", ""]


def convergence_phrase(m: dict[str, Any]) -> str:
    """How a run ended, for a report's sentences, from its metrics ``m``: its fault, or that
    it does not converge (with the final error), or when it converges."""
    if not is_ok(m["status"]):
        return f"stopped with status {status_text(m['status'])} ({m.get('status_detail', '')})"
    t = m["convergence_time_s"]
    if t is None:
        return f"does not converge to g_cdf (final error {m['final_position_error_m']:.2e} m)"
    return f"converges at t = {t:.3f} s"
