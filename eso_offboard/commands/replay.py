"""``eso-offboard replay``: the observer (and the controller, open loop) over recorded logs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from eso_offboard.commands import add_set_option
from eso_offboard.extras import available, hint

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_NO_POSITION = 3
EXIT_UNREADABLE = 4
EXIT_ERROR = 5

EPILOG = """\
outputs (in --out DIR; each written to a temporary file and renamed when complete):
  <stem>.csv     one row per accepted position sample: time, position, velocity, sigma^ (m/s^2)
                 and the disturbance force M sigma^ (N), observer residuals, the applied-force
                 input and where it came from, flight mode; with --reference also the
                 controller's open-loop command against the configured trajectory
  <stem>.png     position and disturbance force per axis, flight modes shaded
  summary.json   per log: status, samples used and rejected by reason, gaps, resets, reboots,
                 damaged bytes with offsets, thrust source or assumption, the mass used,
                 disturbance statistics per mode
  --dataset DIR  one Parquet table over all logs, one row per accepted sample, partitioned by
                 log (DIR/log_id=<stem>/part-0.parquet): pandas, polars and Dask read DIR as is
  A repeated stem gets -2, -3, ... in command-line order. Logs without usable position get a
  summary entry but no CSV/PNG/partition. Columns are <quantity>_<axis>_<unit> (docs/replay.md).

damaged logs (bad CRC, garbage, truncated tail) are replayed from every complete message; the
damage is printed with its byte offset and recorded in summary.json; it does not change the
exit status. The format is told from the content, not the suffix.

exit status:
  0  every log replayed
  2  usage error or bad configuration (the message names the file and key)
  3  at least one log has no usable position (nothing to replay); the others are written
  4  at least one file could not be read as a log (missing, empty, unknown format)
  5  an output could not be written (that log gets status "unwritable" and no files; a
     summary.json that cannot be written is absent, never partial), the --scheduler cluster
     could not be reached, or an internal error while replaying a log (a bug: please report
     the message)
  With several problems the highest status is returned.
  130 / 143  stopped by SIGINT (Ctrl-C) / SIGTERM: the logs replayed in full keep their files,
     the log in progress gets none, no temporary file is left, and summary.json lists the
     completed logs with "interrupted"
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="run the observer over .tlog / .bin / .ulg logs offline",
        description=(
            "Replay logs offline: read .tlog (MAVLink), ArduPilot .bin (DataFlash) or PX4 .ulg files,\n"
            "run the plausibility gate and the extended state observer on the vehicle's own clock,\n"
            "and write what disturbance the flight felt. Same input, same output (bit for bit)."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "files", nargs="+", metavar="DIR_OR_FILE",
        help="log files (format told by content), or folders: their .tlog/.bin/.ulg files, recursively",
    )  # fmt: skip
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--config", metavar="YAML", help="configuration file (default: built-in defaults)")
    add_set_option(p, "gate.gap_reset_s=2")
    p.add_argument("--sysid", metavar="N", help="tlog: replay system N, 1..255 (default: auto-detect)")
    p.add_argument(
        "--reference",
        action="store_true",
        help="also compute the controller's open-loop command against the configured trajectory",
    )
    p.add_argument("--jobs", default="1", metavar="N", help="replay N logs in parallel, 1..256 (default 1)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs")
    p.add_argument(
        "--dataset", metavar="DIR",
        help="also write one Parquet table over all logs, one partition per log (DIR/log_id=<stem>/)",
    )  # fmt: skip
    p.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT",
        help="run one task per log on this Dask cluster (paths must be shared with the workers)",
    )  # fmt: skip
    prog = p.add_mutually_exclusive_group()
    prog.add_argument("--progress", action="store_true", help="show progress bars (default: only on a TTY)")
    prog.add_argument("--no-progress", action="store_true", help="never show progress bars")
    p.set_defaults(func=_run)


def _int_in(name: str, text: str, lo: int, hi: int) -> int:
    """``text`` as a whole number in ``lo..hi``, else ``ValueError`` naming the option."""
    try:
        value = int(text, 10)
    except ValueError:
        raise ValueError(f"{name} must be a whole number in {lo}..{hi}, not {text!r}") from None
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in {lo}..{hi}, not {value}")
    return value


LOG_SUFFIXES = (".tlog", ".bin", ".ulg")


def expand_inputs(items: list[str]) -> list[str]:
    """Files as given; a folder becomes its ``.tlog``/``.bin``/``.ulg`` files (any case),
    recursively, in sorted path order (a missing path stays, to be reported unreadable)."""
    out: list[str] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            out += sorted(str(f) for f in p.rglob("*") if f.is_file() and f.suffix.lower() in LOG_SUFFIXES)
        else:
            out.append(item)
    return out


def _fmt_issues(s: dict[str, Any]) -> list[str]:
    integ = s.get("integrity") or {}
    lines = []
    counts = integ.get("issue_counts", {})
    for kind, n in counts.items():
        first = next((x for x in integ.get("issues", []) if x["kind"] == kind), None)
        where = f" (first at byte offset {first['offset']}: {first['detail']})" if first else ""
        lines.append(f"{n} x {kind}{where}")
    return lines


def _table(summaries: list[dict[str, Any]]) -> str:
    head = ("log", "format", "status", "used", "rejected", "gaps", "resets", "reboots", "damaged", "thrust",
            "mean |F_d| N (armed)")  # fmt: skip
    rows = [head]
    for s in summaries:
        name = Path(s["file"]).name
        if s["status"] in ("unreadable", "unwritable", "error") and "position_samples" not in s:
            rows.append((name, "-", s["status"], *("-",) * 8))
            continue
        ps, th = s["position_samples"], s["thrust"]
        dist = s["disturbance"]["armed"] or s["disturbance"]["all"]
        mean_f = "-" if dist is None else f"{sum(v * v for v in dist['mean_force_N']) ** 0.5:.2f}"
        rows.append(
            (
                name, s["format"], s["status"], str(ps["used"]), str(sum(ps["rejected"].values())),
                str(s["gaps"]["count"]), str(sum(s["resets"].values())), str(len(s["reboots"])),
                str(sum(s["integrity"]["issue_counts"].values())),
                "assumed" if th["no_thrust_in_log"] else "logged", mean_f,
            )
        )  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows)


def _run(args: argparse.Namespace) -> int:
    """The command, with SIGINT / SIGTERM turned into one line and status 128 + signal (the
    line is printed while both signals are still ignored, so a second one cannot cut it)."""
    from eso_offboard.replay.interrupt import Interrupted, interrupt_on_signals

    with interrupt_on_signals():
        try:
            return _replay(args)
        except Interrupted as exc:
            done = (
                f"; {exc.completed} log(s) completed, their files stay in {args.out}" if exc.completed else ""
            )
            print(f"eso-offboard replay: interrupted by {exc.name}{done}", file=sys.stderr)
            return exc.exit_status


def _replay(args: argparse.Namespace) -> int:
    from eso_offboard.config import ConfigError, load_config, parse_overrides
    from eso_offboard.replay.batch import replay_files

    try:
        # MAVLink system ids are 1..255 (0 is the broadcast address, not a vehicle)
        sysid = None if args.sysid is None else _int_in("--sysid", args.sysid, 1, 255)
        jobs = _int_in("--jobs", args.jobs, 1, 256)
    except ValueError as exc:
        print(f"eso-offboard replay: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        overrides = parse_overrides(args.set)
        if args.reference:
            overrides["replay.reference"] = True
        cfg = load_config(args.config, overrides or None)
        if cfg.observer.kind == "none":
            reason = "the replay needs an observer (holder or linear)"
            raise ConfigError(args.config or "", "observer.kind", reason)
    except (ConfigError, ValueError) as exc:
        print(f"eso-offboard replay: {exc}", file=sys.stderr)
        return EXIT_USAGE
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"eso-offboard replay: --out {out}: exists and is not a directory", file=sys.stderr)
        return EXIT_USAGE
    dataset = None if args.dataset is None else Path(args.dataset)
    if dataset is not None:
        if dataset.exists() and not dataset.is_dir():
            print(f"eso-offboard replay: --dataset {dataset}: exists and is not a directory", file=sys.stderr)
            return EXIT_USAGE
        if not available("pyarrow"):
            print(f"eso-offboard replay: {hint('pyarrow', '--dataset')}", file=sys.stderr)
            return EXIT_USAGE
    if args.scheduler is not None and not available("distributed"):
        print(f"eso-offboard replay: {hint('distributed', '--scheduler')}", file=sys.stderr)
        return EXIT_USAGE

    files = expand_inputs(args.files)
    if not files:
        print("eso-offboard replay: no log files in " + ", ".join(args.files), file=sys.stderr)
        return EXIT_UNREADABLE
    show = args.progress or (not args.no_progress and sys.stderr.isatty())
    try:
        batch = replay_files(
            files, out, cfg, sysid=sysid, jobs=jobs, plot=not args.no_plot, show_progress=show,
            dataset=dataset, scheduler=args.scheduler,
        )  # fmt: skip
    except OSError as exc:  # the output folders themselves, or a cluster that cannot be reached
        print(f"eso-offboard replay: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except ValueError as exc:  # a --scheduler address dask cannot parse
        print(f"eso-offboard replay: --scheduler {args.scheduler}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    summaries = batch.logs
    status = EXIT_OK
    for s in summaries:
        status = max(status, s["exit_status"])
        if s.get("message"):
            print(f"eso-offboard replay: {s['message']}", file=sys.stderr)
        for line in _fmt_issues(s):
            print(f"eso-offboard replay: {s['file']}: {line}", file=sys.stderr)
        for note in s.get("notes", []):
            print(f"eso-offboard replay: {s['file']}: note: {note}", file=sys.stderr)
    print(_table(summaries))
    for s in summaries:  # what each flight did: its modes, take-offs, touchdowns, armed time
        flight = s.get("flight")
        if flight is not None:
            print(f"{Path(s['file']).name}: {flight['text']}")
    if batch.summary_error:
        print(f"eso-offboard replay: {batch.summary_error}; summary.json not written (the table above "
              "is the summary)", file=sys.stderr)  # fmt: skip
        return max(status, EXIT_ERROR)
    print(f"outputs in {out}/ (summary.json)")
    return status
