"""Replay outputs: ``<stem>.csv`` per log and ``summary.json`` for a whole run.

Deterministic by construction: floats are written with ``repr`` (shortest round-trip form), rows
in log order, JSON keys in a fixed order, nothing from the wall clock or the machine.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from eso_offboard.replay.engine import ReplayResult

SUMMARY_VERSION = 1


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(result: ReplayResult, path: Path) -> None:
    """One row per accepted position sample; columns as :data:`~eso_offboard.replay.engine.BASE_COLUMNS`
    (plus the reference columns with ``replay.reference``)."""
    names = list(result.columns)
    cols = [result.columns[n] for n in names]
    rows = len(cols[0]) if cols else 0
    with path.open("w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(names) + "\n")
        for i in range(rows):
            f.write(",".join(_cell(c[i]) for c in cols) + "\n")


def unique_stems(paths: Sequence[str | Path]) -> list[str]:
    """Output stems for ``paths``: the file stem, with ``-2``, ``-3``, ... for repeats (in order)."""
    seen: dict[str, int] = {}
    out = []
    for p in paths:
        stem = Path(p).stem or "log"
        n = seen.get(stem, 0) + 1
        seen[stem] = n
        out.append(stem if n == 1 else f"{stem}-{n}")
    return out


def write_summary(logs: list[dict[str, Any]], replay_config: dict[str, Any], path: Path) -> None:
    doc = {"version": SUMMARY_VERSION, "replay_config": replay_config, "logs": logs}
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
