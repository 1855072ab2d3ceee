"""``eso-offboard proxy``: the ESO controller behind a MAVLink endpoint that looks like the autopilot."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from eso_offboard.autopilot import autopilot_names
from eso_offboard.commands import CommandError, add_config_options, open_record_dir
from eso_offboard.link.budget import apply_rate_budget

log = logging.getLogger(__name__)
# The vehicle's API port is the proxy's, the planners get one the vehicle does not send to: a
# planner cannot reach the vehicle around the proxy (docs/api.md, port layout).
DEFAULT_CONNECT = "udpin://127.0.0.1:14540"
DEFAULT_SERVE = "udpout://127.0.0.1:14541"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "proxy",
        help="let a planner (MAVSDK, a ground station) fly its setpoints with the ESO controller",
        description=(
            "Connect to a vehicle and serve MAVLink endpoints that look like the autopilot. Traffic "
            "is forwarded both ways; the planner's SET_POSITION_TARGET_LOCAL_NED become references "
            "the ESO controller flies (eased in, feasible, fenced), its OFFBOARD/GUIDED requests go "
            "through the supervisor (acked with the truth), other mode requests go to the vehicle "
            "and stop our stream. A planner that stops sending is held, then handed back after "
            "reference.timeout_s. Ctrl-C hands back. Exit status: 0 done, 1 error, 2 usage, "
            "configuration or connection error, or no vehicle, 3 refused, 4 disengaged."
        ),
    )
    p.add_argument(
        "--connect",
        default=DEFAULT_CONNECT,
        help="the vehicle: udpin://H:P, udpout://H:P, tcpout://H:P, serial:///dev/X:BAUD "
        f"(default {DEFAULT_CONNECT}, where PX4 SITL and the mock send to the offboard API)",
    )
    p.add_argument(
        "--serve",
        action="append",
        metavar="PLANNER_URL",
        help=f"an endpoint for planners (repeatable; default {DEFAULT_SERVE}: point the planner at "
        "udpin://127.0.0.1:14541, a port the vehicle does not send to)",
    )
    add_config_options(p, "default", "reference.timeout_s=2")
    p.add_argument("--autopilot", choices=autopilot_names(), help="refuse to fly anything else")
    p.add_argument("--sysid", type=int, help="fly only the autopilot with this MAVLink system id")
    p.add_argument(
        "--signing-key",
        metavar="FILE|HEX",
        help="MAVLink 2 signing of the vehicle link, as 'eso-offboard run --signing-key': 64 hex digits, or "
        "a file with them or a passphrase; every frame to the vehicle is signed (the planners' too, "
        "MAVLink 1 frames dropped), unsigned or badly signed frames from it are dropped",
    )
    p.add_argument(
        "--serve-signing-key",
        metavar="FILE|HEX",
        help="planners must sign with this key (same syntax): their unsigned or badly signed frames "
        "are dropped, everything sent to them is signed with it",
    )
    p.add_argument(
        "--record-dir",
        type=Path,
        help="record the flight (tlog of the vehicle link + states.csv) in a new folder here "
        "(default: no record)",
    )
    p.add_argument("--no-record", action="store_true", help="no record (the default)")
    p.add_argument("--vehicle-timeout", type=float, default=10.0, help="s to wait for a heartbeat")
    p.set_defaults(func=_run)


def exposure_warnings(connect: str, serve: list[str], signed: set[str]) -> list[str]:
    """A warning for each endpoint reachable from the network whose side is not signed
    (``signed``: the key flags given); ``CommandError`` naming the flag for a malformed URL."""
    from eso_offboard.link.endpoint import parse_endpoint

    out = []
    for flag, url in [("--connect", connect), *(("--serve", u) for u in serve)]:
        try:
            ep = parse_endpoint(url)
        except ValueError as err:
            raise CommandError(f"{flag} {url}: {err}", 2) from None
        key_flag = "--signing-key" if flag == "--connect" else "--serve-signing-key"
        if ep.scheme != "serial" and not ep.loopback and key_flag not in signed:
            out.append(
                f"{flag} {url} is reachable from the network and MAVLink signing is off: use serial, "
                f"a loopback address, or {key_flag}"
            )
    return out


def _run(args: argparse.Namespace) -> int:
    from eso_offboard.clock import run_realtime
    from eso_offboard.config import load_config, parse_overrides
    from eso_offboard.link.signing import parse_signing_key
    from eso_offboard.proxy.server import Proxy

    if not 0.0 < args.vehicle_timeout <= 3600.0:
        raise CommandError(f"--vehicle-timeout must be in (0, 3600] s, got {args.vehicle_timeout:g}", 2)
    serve = args.serve or [DEFAULT_SERVE]
    if args.sysid is not None and not 1 <= args.sysid <= 255:
        raise CommandError(f"--sysid must be 1..255, got {args.sysid}", 2)
    cfg = load_config(args.config, parse_overrides(args.set))
    keys: dict[str, bytes | None] = {}
    for flag, text in (("--signing-key", args.signing_key), ("--serve-signing-key", args.serve_signing_key)):
        try:
            keys[flag] = parse_signing_key(text) if text else None
        except ValueError as err:
            raise CommandError(f"{flag}: {err}", 2) from None
    signed = {flag for flag, key in keys.items() if key is not None}
    for warning in exposure_warnings(args.connect, serve, signed):
        log.warning("%s", warning)
    try:  # as `run`: the link's rate budget, before the port is opened (the planners' traffic
        # to the vehicle comes on top; the vehicle's streams are not stopped: planners read them)
        cfg = apply_rate_budget(cfg, args.connect, keys["--signing-key"] is not None)
    except ValueError as err:
        raise CommandError(str(err), 2) from None
    rec = None if args.no_record or args.record_dir is None else open_record_dir(args.record_dir, "proxy")
    proxy = Proxy(
        cfg,
        args.connect,
        serve,
        autopilot=args.autopilot,
        vehicle_timeout_s=args.vehicle_timeout,
        install_signals=True,
        tlog_path=rec / "flight.tlog" if rec else None,
        sysid=args.sysid,
        signing_key=keys["--signing-key"],
        serve_signing_key=keys["--serve-signing-key"],
        record_dir=rec,
        on_open=lambda w: print(f"eso-offboard proxy: vehicle link on {w}", file=sys.stderr),
    )
    try:
        code = run_realtime(proxy.run())
    except OSError as err:
        raise CommandError(f"cannot open a --serve endpoint: {err.strerror or err}", 2) from None
    for msg in proxy.session.messages:
        print(f"eso-offboard proxy: {msg}", file=sys.stderr)
    if proxy.link.vehicle_signs:
        print(
            "eso-offboard proxy: the vehicle signs its frames and --signing-key is not given: a vehicle "
            "that requires signing ignores the proxy and the planners",
            file=sys.stderr,
        )
    if proxy.session.open_error:
        print(f"eso-offboard proxy: {proxy.session.open_error}", file=sys.stderr)
    print(
        f"eso-offboard proxy: {proxy.targets_flown} planner targets flown, "
        f"{proxy.planner.stats.forwarded_to_vehicle} messages forwarded to the vehicle, "
        f"{proxy.planner.stats.forwarded_to_planner} to planners",
        file=sys.stderr,
    )
    link, planner = proxy.link.stats, proxy.planner.stats
    if link.signature_rejects or planner.signature_rejects:
        print(
            f"eso-offboard proxy: dropped {link.signature_rejects} unsigned or badly signed frames from the "
            f"vehicle side, {planner.signature_rejects} from planners",
            file=sys.stderr,
        )
    for reason, n in planner.dropped.items():
        print(f"eso-offboard proxy: dropped {n} planner messages: {reason}", file=sys.stderr)
    return code
