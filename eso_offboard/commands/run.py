"""``eso-offboard run``: connect to a vehicle and fly the configured trajectory with the ESO."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from eso_offboard.autopilot import names as autopilot_names
from eso_offboard.commands import CommandError, add_config_options, open_record_dir
from eso_offboard.link.budget import apply_rate_budget, stop_streams

TRAJECTORIES = ("hover", "helix", "circle", "figure_eight", "waypoints")
log = logging.getLogger(__name__)
__all__ = ["add_parser", "apply_rate_budget", "link_options", "overrides_from"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="fly a PX4 / ArduPilot vehicle offboard with the ESO controller",
        description=(
            "Connect to an autopilot, stream hover setpoints, and once OFFBOARD (PX4) / GUIDED "
            "(ArduPilot) is engaged fly the trajectory, then hand back (hold or land). By default it "
            "waits for the pilot to switch the mode; --engage auto requests it. Ctrl-C hands back. "
            "While disengaged after a fault, SIGUSR1 (kill -USR1 PID) asks to engage again; with "
            "--duration only until the flight would have ended (then exit 4). "
            "Exit status: 0 done, 1 error or hand-back not acknowledged, 2 usage, configuration or "
            "connection error, or no vehicle, 3 refused, 4 disengaged after a fault."
        ),
    )
    p.add_argument(
        "--connect",
        default="udpin://127.0.0.1:14540",
        help="udpin://H:P, udpout://H:P, tcpin://H:P, tcpout://H:P or serial:///dev/X:BAUD "
        "(default udpin://127.0.0.1:14540, PX4 SITL's offboard port; udpin://0.0.0.0:P listens on "
        "every interface)",
    )
    add_config_options(p, "default", "runner.rate_hz=100")
    p.add_argument("--trajectory", choices=TRAJECTORIES, help="override trajectory.kind")
    p.add_argument(
        "--duration",
        type=float,
        help="tracking time in s (supervisor.duration_s); disengaged after a fault, the run ends (exit 4) "
        "when the flight would have ended",
    )
    p.add_argument("--engage", choices=("pilot", "auto"), help="who switches to OFFBOARD/GUIDED")
    p.add_argument(
        "--auto-arm",
        action="store_true",
        help="arm and take off ourselves (SITL / the mock only; implies --engage auto)",
    )
    p.add_argument("--handback", choices=("hold", "land"), help="mode to hand back to at the end")
    p.add_argument("--no-eso", action="store_true", help="baseline: same gains, no disturbance estimate")
    p.add_argument("--autopilot", choices=autopilot_names(), help="refuse to fly anything else")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink")
    p.add_argument(
        "--sysid", type=int, help="fly the autopilot with this system id (1..255) when several answer"
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE|HEX",
        help="MAVLink 2 signing: 64 hex digits, or a file with them or a passphrase (sha256, as MAVProxy's "
        "'signing setup'); every frame is signed, unsigned or badly signed frames are dropped",
    )
    p.add_argument(
        "--record-dir",
        type=Path,
        default=Path("flights"),
        help="flight records (tlog of our traffic + states.csv) go to a new folder here",
    )
    p.add_argument("--no-record", action="store_true")
    p.add_argument("--vehicle-timeout", type=float, default=10.0, help="s to wait for a heartbeat")
    p.set_defaults(func=_run)


def overrides_from(args: argparse.Namespace) -> dict[str, object]:
    from eso_offboard.config import parse_overrides

    out: dict[str, object] = parse_overrides(args.set)
    if args.trajectory:
        out["trajectory.kind"] = args.trajectory
    if args.duration is not None:
        out["supervisor.duration_s"] = args.duration
    if args.auto_arm:
        out["supervisor.auto_arm"] = True
        out["supervisor.engage"] = "auto"
    if args.engage:
        out["supervisor.engage"] = args.engage
    if args.handback:
        out["supervisor.handback"] = args.handback
    if args.no_eso:
        out["controller.use_disturbance_estimate"] = False
    return out


def link_options(args: argparse.Namespace) -> dict[str, object]:
    """The link's security options from the command line (``ValueError`` saying what is wrong)."""
    from eso_offboard.link.endpoint import parse_endpoint

    out: dict[str, object] = {}
    if args.sysid is not None:
        if not 1 <= args.sysid <= 255:
            raise ValueError(f"--sysid must be 1..255, got {args.sysid}")
        out["sysid"] = args.sysid
    if args.signing_key:
        if args.backend == "mavsdk":
            raise ValueError("--signing-key needs --backend pymavlink (MAVSDK's binding has no signing)")
        from eso_offboard.link.signing import parse_signing_key

        out["signing_key"] = parse_signing_key(args.signing_key)
    ep = parse_endpoint(args.connect)
    if ep.scheme != "serial" and not ep.loopback and "signing_key" not in out:
        log.warning(
            "%s is reachable from the network and MAVLink signing is off: anyone who can reach it can talk "
            "to this controller; use serial, a loopback address, or --signing-key",
            args.connect,
        )
    return out


def _run(args: argparse.Namespace) -> int:
    from eso_offboard.clock import run_realtime
    from eso_offboard.config import load_config
    from eso_offboard.runner.assemble import tracking_duration_s
    from eso_offboard.runner.session import Session
    from eso_offboard.runner.telemetry import StatusLine

    if not 0.0 < args.vehicle_timeout <= 3600.0:
        raise CommandError(f"--vehicle-timeout must be in (0, 3600] s, got {args.vehicle_timeout:g}", 2)
    cfg = load_config(args.config, overrides_from(args))
    tracking_duration_s(cfg)  # refuses a trajectory that never ends without a duration
    try:
        link_kw = link_options(args)
        cfg = apply_rate_budget(cfg, args.connect, "signing_key" in link_kw)
        rec = None if args.no_record else open_record_dir(args.record_dir, "run")
        session = Session(
            cfg,
            args.connect,
            backend=args.backend,
            tlog_path=rec / "flight.tlog" if rec else None,
            link_kw=link_kw,
            record_dir=rec,
            status=StatusLine(),
            autopilot=args.autopilot,
            install_signals=True,
            exit_on_disengage=False,
            vehicle_timeout_s=args.vehicle_timeout,
            on_open=lambda where: print(f"eso-offboard run: listening on {where}", file=sys.stderr),
        )
    except ValueError as err:
        raise CommandError(str(err), 2) from None
    # on a link with a budget (serial), the autopilot's default streams we do not read are stopped
    session.runner.stop_streams = stop_streams(cfg, args.connect)
    if args.duration is not None:  # the duration bounds the process, a fault included
        session.runner.disengaged_limit_s = tracking_duration_s(cfg)
    code = run_realtime(session.run())
    for msg in session.messages:
        print(f"eso-offboard run: {msg}", file=sys.stderr)
    runner = session.runner
    if runner.stalls:
        print(f"eso-offboard run: this process stalled {runner.stalls} times (> 50 ms)", file=sys.stderr)
    if runner.blocked:
        print(f"eso-offboard run: {runner.blocked} setpoints blocked by the guard", file=sys.stderr)
    stats = getattr(session.link, "stats", None)
    if stats is not None and (stats.foreign_msgs or stats.signature_rejects):
        print(
            f"eso-offboard run: ignored {stats.foreign_msgs} messages from other sources "
            f"({stats.foreign_setpoints} offboard setpoints), "
            f"{stats.signature_rejects} unsigned or badly signed",
            file=sys.stderr,
        )
    if session.open_error:
        print(f"eso-offboard run: {session.open_error}", file=sys.stderr)
    if rec:
        print(f"flight record: {rec}", file=sys.stderr)
    return code
