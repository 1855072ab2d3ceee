"""``eso-offboard replay``: the observer (and the controller, open loop) over recorded logs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from eso_offboard.commands import add_set_option

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_NO_POSITION = 3
EXIT_UNREADABLE = 4
EXIT_ERROR = 5

EPILOG = """\
outputs (in --out DIR):
  <stem>.csv     one row per accepted position sample: time, position, velocity, sigma^ (m/s^2)
                 and the disturbance force M sigma^ (N), observer residuals, the applied-force
                 input and where it came from, flight mode; with --reference also the
                 controller's open-loop command against the configured trajectory
  <stem>.png     position and disturbance force per axis, flight modes shaded
  summary.json   per log: samples used and rejected by reason, gaps, resets, reboots, damaged
                 bytes with offsets, thrust source or assumption, disturbance statistics per mode
  A repeated stem gets -2, -3, ... in command-line order. Logs without usable position get a
  summary entry but no CSV/PNG.

damaged logs (bad CRC, garbage, truncated tail) are replayed from every complete message; the
damage is printed with its byte offset and recorded in summary.json; it does not change the
exit status.

exit status:
  0  every log replayed
  2  usage error or bad configuration (the message names the file and key)
  3  at least one log has no usable position (nothing to replay); the others are written
  4  at least one file could not be read as a log (missing, empty, unknown format)
  5  internal error while replaying at least one log (a bug: please report the message)
  With several problems the highest status is returned.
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
    p.add_argument("files", nargs="+", metavar="FILE", help="log files (.tlog, .bin, .ulg)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--config", metavar="YAML", help="configuration file (default: built-in defaults)")
    add_set_option(p, "gate.gap_reset_s=2")
    p.add_argument("--sysid", type=int, metavar="N", help="tlog: replay system N (default: auto-detect)")
    p.add_argument(
        "--reference",
        action="store_true",
        help="also compute the controller's open-loop command against the configured trajectory",
    )
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="replay N logs in parallel (default 1)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs")
    prog = p.add_mutually_exclusive_group()
    prog.add_argument("--progress", action="store_true", help="show progress bars (default: only on a TTY)")
    prog.add_argument("--no-progress", action="store_true", help="never show progress bars")
    p.set_defaults(func=_run)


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
        if s["status"] in ("unreadable", "error"):
            rows.append((name, "-", s["status"], *("-",) * 8))
            continue
        ps, th = s["position_samples"], s["thrust"]
        dist = s["disturbance"]["armed"] or s["disturbance"]["all"]
        mean_f = "-" if dist is None else f"{sum(v * v for v in dist['mean_force_n']) ** 0.5:.2f}"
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
    from eso_offboard.config import ConfigError, load_config, parse_overrides
    from eso_offboard.replay.batch import STATUS_ERROR, STATUS_NO_POSITION, STATUS_UNREADABLE, replay_files

    if args.jobs < 1:
        print("eso-offboard replay: --jobs must be at least 1", file=sys.stderr)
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
    show = args.progress or (not args.no_progress and sys.stderr.isatty())
    summaries = replay_files(
        args.files, out, cfg, sysid=args.sysid, jobs=args.jobs, plot=not args.no_plot, show_progress=show
    )
    status = EXIT_OK
    for s in summaries:
        if s["status"] == STATUS_NO_POSITION:
            status = max(status, EXIT_NO_POSITION)
        elif s["status"] == STATUS_UNREADABLE:
            status = max(status, EXIT_UNREADABLE)
        elif s["status"] == STATUS_ERROR:
            status = max(status, EXIT_ERROR)
        if s.get("message"):
            print(f"eso-offboard replay: {s['message']}", file=sys.stderr)
        for line in _fmt_issues(s):
            print(f"eso-offboard replay: {s['file']}: {line}", file=sys.stderr)
        for note in s.get("notes", []):
            print(f"eso-offboard replay: {s['file']}: note: {note}", file=sys.stderr)
    print(_table(summaries))
    print(f"outputs in {out}/ (summary.json)")
    return status
