"""Recording never ends a flight, records survive a kill -9 up to about the last second, and the
exit status says what happened (docs/quality.md R19; exit statuses of ``eso-offboard run``).

The flights of the runner against the in-process mock fly in simulated time (eso_offboard.clock);
the kill -9 of ``eso-offboard run`` (a subprocess, on the wall clock as in the field) is
``wallclock``."""

from __future__ import annotations

import asyncio
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from eso_offboard.clock import now_s, run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.assemble import build_guard
from eso_offboard.runner.mockflight import fly_mock
from eso_offboard.runner.runner import EXIT_DISENGAGED, EXIT_ERROR, EXIT_OK, Runner
from eso_offboard.runner.supervisor import State

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def cfg(**over: Any):
    base = {"supervisor.engage": "auto", "supervisor.auto_arm": True, "trajectory.kind": "hover"}
    return load_config("default", {**base, "supervisor.duration_s": 5.0, **over})


async def tracking(runner: Runner, timeout_s: float = 30.0) -> None:
    t0 = now_s()
    while runner.supervisor is None or runner.supervisor.track_start_s is None:
        assert now_s() - t0 < timeout_s, runner.supervisor and runner.supervisor.messages
        await asyncio.sleep(0.02)


def test_the_guard_takes_its_tilt_limit_from_the_config() -> None:
    def q_roll(deg: float) -> tuple[float, float, float, float]:
        h = math.radians(deg) / 2
        return (math.cos(h), math.sin(h), 0.0, 0.0)

    guard = build_guard(load_config("default", {"limits.max_tilt_deg": 40.0}))
    assert guard.check(q_roll(38.0), 0.6) is not None
    assert guard.check(q_roll(41.0), 0.6) is None
    assert build_guard(load_config("default")).check(q_roll(38.0), 0.6) is None  # 35 deg default


def test_a_full_disk_never_ends_the_flight_and_a_lost_handback_is_exit_1(tmp_path: Path) -> None:
    full = tmp_path / "full"
    full.mkdir()
    for name in ("states.csv", "flight.tlog"):
        (full / name).symlink_to("/dev/full")  # every flush fails with ENOSPC

    async def deaf_at_the_end(runner: Runner, mock: Any) -> None:
        await tracking(runner)
        await asyncio.sleep(4.7)  # the hand-back at 5 s is lost, as are the last setpoints
        mock.inject("packet_loss:direction=in,probability=1.0")

    async def go():
        return await asyncio.gather(fly_mock(cfg(), record_dir=full), fly_mock(cfg(), during=deaf_at_the_end))

    disk, deaf = run_simulated(go())
    assert disk.exit_code == EXIT_OK, disk.messages
    assert "No space left" in disk.runner.record.file.error
    assert "No space left" in disk.runner.link._tlog.error
    assert disk.rms_pos_err_m < 0.05
    assert deaf.exit_code == EXIT_ERROR and deaf.runner.handback_failed


def test_ctrl_c_while_disengaged_after_a_fault_is_exit_4() -> None:
    async def fault_then_interrupt(runner: Runner, mock: Any) -> None:
        await tracking(runner)
        mock.inject("mode_switch:mode=POSCTL")
        t0 = now_s()
        while runner.state is not State.IDLE:
            assert now_s() - t0 < 5.0
            await asyncio.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    kw = {"install_signals": True, "exit_on_disengage": False}
    r = run_simulated(
        fly_mock(cfg(**{"supervisor.duration_s": 20.0}), during=fault_then_interrupt, runner_kw=kw)
    )
    assert r.exit_code == EXIT_DISENGAGED and "POSCTL" in r.messages[0]
    assert r.runner.supervisor.handbacks == 0  # the pilot has it: nothing to hand back


@pytest.mark.wallclock  # a kill -9 of the real command, whose clock is the system's
@pytest.mark.timeout(120)
def test_records_are_readable_up_to_about_a_second_before_a_kill_9(tmp_path: Path) -> None:
    mock = subprocess.Popen(
        [sys.executable, "-m", "eso_offboard.cli", "mock", "--bind", "127.0.0.1:0", "--profile", "ideal"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        where = mock.stdout.readline().split()[2]  # "listening udp HOST:PORT ..."
        run = subprocess.Popen(
            [sys.executable, "-m", "eso_offboard.cli", "run", "--connect", f"udpout://{where}", "--auto-arm",
             "--trajectory", "hover", "--duration", "60", "--record-dir", str(tmp_path)],
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            states = None
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60.0:
                found = list(tmp_path.glob("*/states.csv"))
                if found and found[0].stat().st_size > 20_000:  # flying, and flushed a few times
                    states = found[0]
                    break
                time.sleep(0.2)
            assert states is not None, "the runner never streamed"
            time.sleep(2.0)
            killed_s = time.monotonic()
            os.kill(run.pid, signal.SIGKILL)
        finally:
            run.wait(timeout=10)
    finally:
        mock.terminate()
        mock.wait(timeout=10)
    header, *rows = states.read_text().splitlines()
    complete = [r for r in rows if r.count(",") == header.count(",")]  # the last one may be cut
    last_t = float(complete[-1].split(",")[0])
    assert killed_s - last_t < 1.5  # the runner's monotonic clock is the system's
    tlog = states.with_name("flight.tlog").read_bytes()
    assert len(tlog) > 10_000
