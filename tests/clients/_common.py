"""Shared by the client scripts (run in the client venvs, not the project's): arguments, phase
marks and a deadline. A phase mark is one JSON line on stdout with ``time.monotonic()``, the clock
the mock's snapshots carry (``monotonic_s``), so the test can judge each phase on the truth."""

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


def mark(event: str, **data: object) -> None:
    print(json.dumps({"event": event, "t": time.monotonic(), **data}), flush=True)


def fail(why: str) -> None:
    mark("fail", why=why)
    sys.exit(1)
