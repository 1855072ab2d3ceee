"""``eso-offboard run``: connect to a vehicle and fly the configured trajectory with the ESO."""

from __future__ import annotations

import argparse
from pathlib import Path

from eso_offboard.commands import add_set_option

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "default.yaml"
TRAJECTORIES = ("hover", "helix", "circle", "figure_eight", "waypoints")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="fly a PX4 / ArduPilot vehicle offboard with the ESO controller",
        description=(
            "Connect to an autopilot, stream hover setpoints, and once OFFBOARD (PX4) / GUIDED "
            "(ArduPilot) is engaged fly the trajectory, then hand back (hold or land). By default it "
            "waits for the pilot to switch the mode; --engage auto requests it. Ctrl-C hands back. "
            "While disengaged after a fault, SIGUSR1 (kill -USR1 PID) asks to engage again."
        ),
    )
    p.add_argument(
        "--connect",
        default="udpin://0.0.0.0:14540",
        help="udpin://H:P, udpout://H:P, tcpin://H:P, tcpout://H:P or serial:///dev/X:BAUD "
        "(default udpin://0.0.0.0:14540, PX4 SITL's offboard port)",
    )
    p.add_argument(
        "--config",
        type=Path,
        default=DEFAULT_CONFIG if DEFAULT_CONFIG.exists() else None,
        help="YAML config (default configs/default.yaml of the source tree)",
    )
    add_set_option(p, "runner.rate_hz=100")
    p.add_argument("--trajectory", choices=TRAJECTORIES, help="override trajectory.kind")
    p.add_argument("--duration", type=float, help="tracking time in s (runner.duration_s)")
    p.add_argument("--engage", choices=("pilot", "auto"), help="who switches to OFFBOARD/GUIDED")
    p.add_argument(
        "--auto-arm",
        action="store_true",
        help="arm and take off ourselves (SITL / the mock only; implies --engage auto)",
    )
    p.add_argument("--handback", choices=("hold", "land"), help="mode to hand back to at the end")
    p.add_argument("--no-eso", action="store_true", help="baseline: same gains, no disturbance estimate")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), help="refuse to fly anything else")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink")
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
        out["runner.duration_s"] = args.duration
    if args.auto_arm:
        out["runner.auto_arm"] = True
        out["runner.engage"] = "auto"
    if args.engage:
        out["runner.engage"] = args.engage
    if args.handback:
        out["runner.handback"] = args.handback
    if args.no_eso:
        out["controller.use_disturbance_estimate"] = False
    return out


def _run(args: argparse.Namespace) -> int:
    import asyncio

    from eso_offboard.config import ConfigError, load_config
    from eso_offboard.runner.record import record_dir
    from eso_offboard.runner.runner import Runner
    from eso_offboard.runner.status import StatusLine

    try:
        cfg = load_config(args.config, overrides_from(args))
    except ConfigError as err:
        raise SystemExit(f"eso-offboard run: {err}") from None
    rec = None if args.no_record else record_dir(args.record_dir, "run")
    if args.backend == "mavsdk":
        from eso_offboard.link.mavsdk_backend import MavsdkLink

        link = MavsdkLink(args.connect, tlog_path=None)
    else:
        from eso_offboard.link.mavlink import VehicleLink

        try:
            link = VehicleLink(
                args.connect,
                tlog_path=rec / "flight.tlog" if rec else None,
                source_system=cfg.runner.source_system,
                source_component=cfg.runner.source_component,
            )
        except ValueError as err:
            raise SystemExit(f"eso-offboard run: {err}") from None
    runner = Runner(
        cfg,
        link,
        record_dir=rec,
        status=StatusLine(),
        autopilot=args.autopilot,
        install_signals=True,
        exit_on_disengage=False,
        vehicle_timeout_s=args.vehicle_timeout,
    )
    code = asyncio.run(runner.run())
    sup = runner.supervisor
    for msg in sup.messages if sup else ():
        print(f"eso-offboard run: {msg}")
    if rec:
        print(f"flight record: {rec}")
    return code
