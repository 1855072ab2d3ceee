"""Replay many logs: read, replay, write ``<stem>.csv`` / ``<stem>.png`` per log, in parallel.

Each log is independent, so ``jobs > 1`` runs them in worker processes; results are collected in
input order, so the files written and ``summary.json`` are the same for any ``jobs``.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from eso_offboard.config import Config
from eso_offboard.replay.outputs import unique_stems, write_csv, write_summary

log = logging.getLogger(__name__)

STATUS_OK, STATUS_NO_POSITION, STATUS_UNREADABLE, STATUS_ERROR = "ok", "no_position", "unreadable", "error"


def replay_file(
    path: str,
    out_dir: Path,
    stem: str,
    cfg: Config,
    sysid: int | None = None,
    plot: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Replay one log and write its outputs; returns its summary (``status`` says how it went).

    ``progress(done, total)`` is called as samples are processed. A log without usable position
    gets a summary but no CSV or PNG.
    """
    from eso_offboard.replay.engine import replay
    from eso_offboard.replay.readers import LogError, read_log

    try:
        data = read_log(path, sysid)
    except LogError as exc:
        return {"file": path, "status": STATUS_UNREADABLE, "message": str(exc)}
    total = len(data.samples)
    result = replay(data, cfg, None if progress is None else lambda i: progress(i, total))
    summary = result.summary
    summary["outputs"] = {}
    if result.usable:
        write_csv(result, out_dir / f"{stem}.csv")
        summary["outputs"]["csv"] = f"{stem}.csv"
        if plot:
            from eso_offboard.replay.plot import write_png

            write_png(result, out_dir / f"{stem}.png", f"{Path(path).name}  ({summary['vehicle']}, {stem})")
            summary["outputs"]["png"] = f"{stem}.png"
    if progress is not None:
        progress(total, total)
    return summary


def _worker(
    args: tuple[str, Path, str, Config, int | None, bool], progress: Callable[[int, int], None] | None = None
) -> dict[str, Any]:
    path = args[0]
    try:
        return replay_file(*args, progress=progress)
    except Exception as exc:  # a bug on one log must not lose the others' results
        log.exception("replaying %s failed", path)
        return {"file": path, "status": STATUS_ERROR, "message": f"{type(exc).__name__}: {exc}"}


def replay_files(
    paths: Sequence[str],
    out_dir: Path,
    cfg: Config,
    sysid: int | None = None,
    jobs: int = 1,
    plot: bool = True,
    show_progress: bool = False,
) -> list[dict[str, Any]]:
    """Replay ``paths`` into ``out_dir`` (created), write ``summary.json``; summaries in input order."""
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    stems = unique_stems(paths)
    tasks = [(str(p), out_dir, s, cfg, sysid, plot) for p, s in zip(paths, stems, strict=True)]
    summaries: list[dict[str, Any]] = []
    if jobs <= 1 or len(tasks) <= 1:
        files_bar = tqdm(total=len(tasks), desc="logs", unit="log", file=sys.stderr,
                         disable=not show_progress or len(tasks) < 2)  # fmt: skip
        for task in tasks:
            bar = tqdm(desc=task[2], unit="sample", file=sys.stderr, disable=not show_progress, leave=False)

            def progress(done: int, total: int, bar: Any = bar) -> None:
                bar.total = total
                bar.update(done - bar.n)

            summaries.append(_worker(task, progress))
            bar.close()
            files_bar.update(1)
        files_bar.close()
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            bar = tqdm(total=len(tasks), desc="logs", unit="log", file=sys.stderr, disable=not show_progress)
            for summary in pool.map(_worker, tasks):
                summaries.append(summary)
                bar.update(1)
            bar.close()
    write_summary(summaries, {**asdict(cfg.replay), "gate": asdict(cfg.gate)}, out_dir / "summary.json")
    return summaries
