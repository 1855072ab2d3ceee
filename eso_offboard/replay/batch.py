"""Replay many logs: read, replay, write ``<stem>.csv`` / ``<stem>.png`` per log, in parallel.

Each log is independent, so ``jobs > 1`` runs them in worker processes; results are collected in
input order, so the files written and ``summary.json`` are the same for any ``jobs``. Every
output goes through a temporary file renamed when complete; a log whose outputs cannot be
written gets the status ``unwritable`` (and none of its files), and ``summary.json`` is written
the same way: complete, or not at all with the reason returned.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from eso_offboard.config import Config
from eso_offboard.replay.outputs import OutputError, unique_stems, write_summary

log = logging.getLogger(__name__)

STATUS_OK, STATUS_NO_POSITION, STATUS_UNREADABLE, STATUS_ERROR = "ok", "no_position", "unreadable", "error"
STATUS_UNWRITABLE = "unwritable"
# the command's exit status for each log status (the highest over all logs is returned)
EXIT_STATUS = {
    STATUS_OK: 0,
    STATUS_NO_POSITION: 3,
    STATUS_UNREADABLE: 4,
    STATUS_UNWRITABLE: 5,
    STATUS_ERROR: 5,
}


def _damage(info: Any) -> dict[str, Any]:
    return {
        "issue_counts": dict(sorted(info.issue_counts.items())),
        "issues": [
            {"kind": x.kind, "offset": x.offset, "length": x.length, "detail": x.detail} for x in info.issues
        ],
    }


def _drain(data: Any) -> None:
    for _ in data.samples:
        pass


def replay_file(
    path: str,
    out_dir: Path,
    stem: str,
    cfg: Config,
    sysid: int | None = None,
    plot: bool = True,
    progress: Callable[[int, int | None], None] | None = None,
) -> dict[str, Any]:
    """Replay one log and write its outputs; returns its summary (``status`` says how it went,
    ``exit_status`` what it means for the command).

    ``progress(done, expected)`` is called as samples are processed. A log without usable
    position gets a summary but no CSV or PNG; so does a log whose outputs cannot be written.
    """
    from eso_offboard.replay.engine import replay
    from eso_offboard.replay.readers import LogError, read_log
    from eso_offboard.replay.sinks import CsvSink, PlotSink, TeeSink

    try:
        data = read_log(path, sysid)
    except LogError as exc:
        out = {"file": path, "status": STATUS_UNREADABLE, "exit_status": 4, "message": str(exc)}
        if exc.damage is not None:
            d = exc.damage
            out["integrity"] = {
                "issue_counts": {d.kind: 1},
                "issues": [{"kind": d.kind, "offset": d.offset, "length": d.length, "detail": d.detail}],
            }
        return out
    csv = CsvSink(out_dir / f"{stem}.csv")
    plots = PlotSink() if plot else None
    sink = TeeSink(csv, plots) if plots is not None else csv
    expected = data.expected
    try:
        result = replay(data, cfg, sink, None if progress is None else lambda i: progress(i, expected))
    except OutputError as exc:
        _drain(data)  # the reader's damage report is still wanted
        return {"file": path, "status": STATUS_UNWRITABLE, "exit_status": 5, "message": str(exc),
                "integrity": _damage(data.info)}  # fmt: skip
    summary = result.summary
    summary["outputs"] = {}
    if data.info.messages == 0:
        sink.abort()
        summary["status"] = STATUS_UNREADABLE
        summary["message"] = (
            f"{path}: no complete {data.info.format} message in the file; not a log or all damaged"
        )
    elif result.usable:
        try:
            sink.close()
            summary["outputs"]["csv"] = f"{stem}.csv"
            if plots is not None:
                from eso_offboard.replay.plot import write_png

                title = f"{Path(path).name}  ({summary['vehicle']}, {stem})"
                write_png(result, out_dir / f"{stem}.png", title, plots.columns)
                summary["outputs"]["png"] = f"{stem}.png"
        except OutputError as exc:
            for name in summary["outputs"].values():  # all of a log's outputs or none
                (out_dir / name).unlink(missing_ok=True)
            summary["outputs"] = {}
            summary["status"], summary["message"] = STATUS_UNWRITABLE, str(exc)
    else:
        sink.abort()
    summary["exit_status"] = EXIT_STATUS[summary["status"]]
    if progress is not None:
        progress(expected or 0, expected)
    return summary


def _worker(
    args: tuple[str, Path, str, Config, int | None, bool],
    progress: Callable[[int, int | None], None] | None = None,
) -> dict[str, Any]:
    path = args[0]
    try:
        return replay_file(*args, progress=progress)
    except Exception as exc:  # a bug on one log must not lose the others' results
        log.exception("replaying %s failed", path)
        return {
            "file": path,
            "status": STATUS_ERROR,
            "exit_status": 5,
            "message": f"{type(exc).__name__}: {exc}",
        }


@dataclass
class BatchResult:
    """The per-log summaries in input order, and why ``summary.json`` is missing (or "")."""

    logs: list[dict[str, Any]]
    summary_error: str = ""


def replay_files(
    paths: Sequence[str],
    out_dir: Path,
    cfg: Config,
    sysid: int | None = None,
    jobs: int = 1,
    plot: bool = True,
    show_progress: bool = False,
) -> BatchResult:
    """Replay ``paths`` into ``out_dir`` (created), write ``summary.json``."""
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

            def progress(done: int, total: int | None, bar: Any = bar) -> None:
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
    result = BatchResult(summaries)
    try:
        write_summary(summaries, asdict(cfg.replay), out_dir / "summary.json")
    except OSError as exc:
        result.summary_error = str(exc)
    return result
