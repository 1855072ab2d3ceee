"""Shared by the client scripts (run in the client venvs, not the project's): arguments, phase
marks and a deadline. A phase mark is one JSON line on stdout with ``time.monotonic()``, the clock
the mock's snapshots carry (``clock_s``), so the test can judge each phase on the truth."""

from __future__ import annotations

import argparse
import json
import sys
import time


def args() -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--port", type=int, required=True, help="UDP port to listen on (the mock sends here)")
    p.add_argument("--grpc", type=int, default=50051, help="mavsdk_server gRPC port")
    p.add_argument("--home", type=float, nargs=3, default=(47.397742, 8.545594, 488.0))
    return p.parse_args()


async def connected(a: argparse.Namespace, ready: str = "is_local_position_ok") -> object:
    """A MAVSDK (gRPC) ``System`` listening on ``--port`` once connected and its health flag
    ``ready`` (``is_local_position_ok``, or ``global`` for global position and home) is set."""
    from mavsdk import System  # the MAVSDK venv only: the DroneKit scripts never call this

    drone = System(port=a.grpc)
    await drone.connect(system_address=f"udpin://127.0.0.1:{a.port}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    async for health in drone.telemetry.health():
        ok = (
            health.is_global_position_ok and health.is_home_position_ok
            if ready == "global"
            else getattr(health, ready)
        )
        if ok:
            break
    return drone


def mark(event: str, **data: object) -> None:
    print(json.dumps({"event": event, "t": time.monotonic(), **data}), flush=True)


def fail(why: str) -> None:
    mark("fail", why=why)
    sys.exit(1)
