"""``eso-offboard mock``: run the MAVLink mock vehicle (sitl/) until interrupted."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    from eso_offboard_sitl.cli import add_arguments

    p = sub.add_parser(
        "mock",
        help="run the mock PX4/ArduPilot vehicle (MAVLink over UDP)",
        description="Run the MAVLink mock multirotor until SIGINT/SIGTERM; prints where it listens.",
    )
    add_arguments(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from eso_offboard_sitl.cli import run

    return run(args)
