"""Shared by the S2 and S3 benchmarks (not a benchmark itself): the mock vehicle as a separate
process (``python -m eso_offboard_sitl``), so its physics thread does not share our interpreter's GIL, and a
runner flying a hover against it until told to stop."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_mock(target_port: int) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "eso_offboard_sitl",
            "--autopilot",
            "px4",
            "--target",
            f"127.0.0.1:{target_port}",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if not line.startswith("listening"):
        proc.kill()
        raise RuntimeError(f"mock did not start: {line!r}")
    return proc


async def hover_and_measure(
    connect: str, measure_s: float, overrides: dict[str, Any], link: Any = None
) -> dict[str, Any]:
    """Fly a hover (auto-arm, engage) and measure for ``measure_s`` once engaged.

    Returns the runner plus the process CPU time and wall time of the measured window."""
    sys.path.insert(0, str(ROOT))
    from eso_offboard.config import load_config
    from eso_offboard.runner.assemble import build_link
    from eso_offboard.runner.runner import Runner

    cfg = load_config(
        ROOT / "configs" / "default.yaml",
        {
            "supervisor.engage": "auto",
            "supervisor.auto_arm": True,
            "trajectory.kind": "hover",
            "supervisor.duration_s": 3600.0,
            **overrides,
        },
    )
    link = link or build_link(cfg, connect)
    runner = Runner(cfg, link)
    out: dict[str, Any] = {"runner": runner}

    async def measure() -> None:
        t0 = time.monotonic()
        while runner.supervisor is None or runner.supervisor.track_start_s is None:
            if time.monotonic() - t0 > 30.0:
                raise RuntimeError(f"never engaged: {runner.supervisor and runner.supervisor.messages}")
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.5)
        out["ticks_from"] = len(runner.timer_ticks)
        c0, w0 = time.process_time(), time.monotonic()
        out["t_start"] = w0
        await asyncio.sleep(measure_s)
        out["cpu_s"], out["wall_s"] = time.process_time() - c0, time.monotonic() - w0
        out["ticks_to"] = len(runner.timer_ticks)
        runner.request_stop("benchmark done")

    task = asyncio.get_running_loop().create_task(measure())
    code = await runner.run()
    await task
    out["exit_code"] = code
    return out


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]
