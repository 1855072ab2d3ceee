"""Simulated time (eso_offboard.clock): the lockstep loop itself, and flights that come out the same
byte for byte however they are run (docs/quality.md S6)."""

from __future__ import annotations

import asyncio
import hashlib
import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from eso_offboard.clock import SIM_START_S, SimulatedEventLoop, run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import fly_mock
from eso_offboard.runner.runner import FixedRateTimer

RECORDS = ("states.csv", "truth.csv")

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def test_simulated_sleeps_take_no_wall_time_and_land_on_whole_microseconds() -> None:
    async def go() -> list[float]:
        loop = asyncio.get_running_loop()
        seen = [loop.time()]
        for dt in (3600.0, 0.02, 1e-7, 0.0042):
            await asyncio.sleep(dt)
            seen.append(loop.time())
        return seen

    seen = run_simulated(go())  # an hour of sleep on the wall clock would meet pytest's timeout
    assert seen[0] == SIM_START_S
    steps = [b - a for a, b in zip(seen, seen[1:], strict=False)]
    # whole microseconds: 0.1 us waits to the next one; a repeat of the same sums gives the same floats
    assert [round(s * 1e6) for s in steps] == [3_600_000_000, 20_000, 1, 4_200]
    assert seen == run_simulated(go())


def test_time_stands_still_until_every_datagram_was_read() -> None:
    """A datagram sent at t arrives at t: the loop reads every socket before its clock moves."""

    async def go() -> list[tuple[float, float]]:
        loop = asyncio.get_running_loop()
        got: list[tuple[float, float]] = []

        class Echo(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
                got.append((float(data), loop.time()))

        t, _ = await loop.create_datagram_endpoint(Echo, local_addr=("127.0.0.1", 0))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(50):
                s.sendto(repr(loop.time()).encode(), t.get_extra_info("sockname"))
                await asyncio.sleep(0.013)
        t.close()
        return got

    got = run_simulated(go())
    assert len(got) == 50 and all(sent == received for sent, received in got)


def test_the_runner_timer_ticks_on_its_deadlines_in_simulated_time() -> None:
    async def go() -> tuple[list[float], int]:
        loop = asyncio.get_running_loop()
        ticks: list[float] = []
        timer = FixedRateTimer(loop, 0.004, lambda: ticks.append(loop.time()))
        timer.start()
        await asyncio.sleep(1.0)
        timer.stop()
        return ticks, timer.missed

    ticks, missed = run_simulated(go())
    assert len(ticks) == 250 and missed == 0
    assert all(abs(t - (SIM_START_S + 0.004 * (k + 1))) < 1e-6 for k, t in enumerate(ticks))


def _config():
    over = {"supervisor.engage": "auto", "supervisor.auto_arm": True, "supervisor.duration_s": 4.0}
    return load_config("default", over)


def _digests(folder: Path) -> dict[str, str]:
    return {name: hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in RECORDS}


def fly_and_digest(folder: Path, with_observer: bool = False) -> dict[str, str]:
    """A short paper-helix flight (seed 3) recorded into ``folder``; its records' digests.
    ``with_observer``: a task sampling the true state every millisecond flies alongside."""

    async def observer(runner, mock) -> None:  # type: ignore[no-untyped-def]
        while True:
            await asyncio.sleep(0.001)
            mock.snapshot()

    during = observer if with_observer else None
    r = run_simulated(fly_mock(_config(), seed=3, record_dir=folder, during=during))
    assert r.exit_code == 0 and len(r.errors) > 50, r.messages
    return _digests(folder)


def test_the_same_seed_flies_the_same_flight_byte_for_byte(tmp_path: Path) -> None:
    """states.csv (every setpoint sent) and truth.csv (the true state) are identical across runs in
    this process, with a task sampling the truth every millisecond alongside, and in a fresh
    process that flew nothing before (what pytest -n 1 vs -n 2 changes)."""
    first = fly_and_digest(tmp_path / "a")
    assert fly_and_digest(tmp_path / "b") == first
    assert fly_and_digest(tmp_path / "c", with_observer=True) == first
    code = (
        "import json, sys; from pathlib import Path; sys.path.insert(0, 'tests/runner'); "
        "from test_simtime import fly_and_digest; "
        f"print(json.dumps(fly_and_digest(Path({str(tmp_path / 'd')!r}))))"
    )
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120, check=True
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == first
    rows = (tmp_path / "a" / "states.csv").read_text().splitlines()
    assert len(rows) > 1000  # a real flight: 250 Hz setpoints plus the samples'


def test_a_simulated_loop_is_not_the_wall_clock() -> None:
    loop = SimulatedEventLoop()
    try:
        assert loop.time() == SIM_START_S
        loop.run_until_complete(asyncio.sleep(10.0))
        assert loop.time() == SIM_START_S + 10.0
    finally:
        loop.close()
