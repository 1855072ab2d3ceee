"""The mock on a serial port (``eso-offboard mock --serial``): a pseudo-terminal pair paced as a
UART (10 bits a byte at the baud rate, a bounded transmit buffer), on the event loop's clock."""

from __future__ import annotations

import asyncio
import contextlib
import os
import subprocess
import sys
import tty
from collections.abc import Iterator

import pytest

from eso_offboard.clock import SimulatedEventLoop
from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl.serial_link import SerialLink

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)

FRAME = bytes(range(100))


def _client(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


def _drive(
    loop: SimulatedEventLoop, link: SerialLink, seen_in: list[tuple[float, int]] | None = None
) -> None:
    """What the vehicle does with its link: read what the client wrote when the port is readable,
    release what is through at the link's deadline (the client's bytes into ``seen_in``)."""
    timer: list[asyncio.TimerHandle] = []

    def wake(readable: bool = False) -> None:
        now = loop.time()
        for data, _ in link.receive(now) if readable else link.due(now):
            if seen_in is not None:
                seen_in.append((now, len(data)))
        for t in timer:
            t.cancel()
        timer.clear()
        nxt = link.next_deadline()
        if nxt is not None:
            timer.append(loop.call_at(max(nxt, now), wake))

    loop.add_reader(link.sockets()[0], wake, True)
    loop.call_soon(wake)


def test_bytes_sent_faster_than_the_baud_rate_arrive_at_it(sim_loop: SimulatedEventLoop) -> None:
    """200 frames of 100 bytes sent at once, each way, at 115200 baud (11520 bytes/s): they arrive
    one frame time apart, 20000 bytes in 1.736 s of the loop's clock (within 5 %), in order."""
    loop = sim_loop
    rate = 115200 / 10
    link = SerialLink(None, 115200, buffer_bytes=32768)
    link.clock, link.settle = loop.time, True
    cli = _client(link.slave_path)
    out_seen: list[tuple[float, int]] = []  # at the client: (loop time, bytes)
    in_seen: list[tuple[float, int]] = []  # at the mock
    got = bytearray()

    def client_readable() -> None:
        data = os.read(cli, 65536)
        got.extend(data)
        out_seen.append((loop.time(), len(data)))

    pending = bytearray(FRAME * 200)  # the client's writes, as fast as the pty takes them

    def client_writable() -> None:
        try:
            del pending[: os.write(cli, pending[:4096])]
        except BlockingIOError:  # the pty's own buffer is full until the mock reads
            return
        if not pending:
            loop.remove_writer(cli)

    try:
        loop.add_reader(cli, client_readable)
        t0 = loop.time()
        for _ in range(200):
            link.send(FRAME, t0)
        loop.add_writer(cli, client_writable)
        _drive(loop, link, in_seen)
        loop.run_until_complete(asyncio.sleep(2.5))
    finally:
        loop.remove_reader(cli)
        loop.remove_writer(cli)
        loop.remove_reader(link.sockets()[0])
        os.close(cli)
        link.close()
    assert bytes(got) == FRAME * 200 and not pending
    assert abs(out_seen[0][0] - t0 - 100 / rate) < 1e-4  # the first frame: one frame time
    span = out_seen[-1][0] - out_seen[0][0]  # 199 frames after the first
    assert abs(199 * 100 / span / rate - 1.0) < 0.05, span
    assert sum(n for _, n in in_seen) == 20000
    span_in = in_seen[-1][0] - in_seen[0][0]
    assert span_in > 0 and abs((20000 - in_seen[0][1]) / span_in / rate - 1.0) < 0.05, span_in
    assert link.counters["overflow_out"] == link.counters["overflow_in"] == 0


def test_over_capacity_the_buffer_fills_and_the_overflow_is_dropped_and_counted(
    sim_loop: SimulatedEventLoop,
) -> None:
    """A 1024-byte buffer at 57600 baud: of 50 frames of 100 bytes sent at once, 10 fit, each
    arriving a frame time after the one before (latency 17.4 ms to 174 ms); 40 are dropped."""
    loop = sim_loop
    rate = 57600 / 10
    link = SerialLink(None, 57600, buffer_bytes=1024)
    link.clock, link.settle = loop.time, True
    cli = _client(link.slave_path)
    seen: list[float] = []

    def client_readable() -> None:
        data = os.read(cli, 65536)
        seen.extend([loop.time()] * (len(data) // 100))

    try:
        loop.add_reader(cli, client_readable)
        t0 = loop.time()
        for _ in range(50):
            link.send(FRAME, t0)
        assert link.queued_out() == 1000
        _drive(loop, link)
        loop.run_until_complete(asyncio.sleep(0.5))
    finally:
        loop.remove_reader(cli)
        loop.remove_reader(link.sockets()[0])
        os.close(cli)
        link.close()
    assert len(seen) == 10
    latencies = [t - t0 for t in seen]
    assert all(abs(lat - (k + 1) * 100 / rate) < 1e-4 for k, lat in enumerate(latencies)), latencies
    assert link.counters["frames_overflow_out"] == 40 and link.counters["overflow_out"] == 4000


def test_the_mock_over_a_slow_port_fills_its_buffer_and_drops(sim_loop: SimulatedEventLoop) -> None:
    """The mock's default streams (position and attitude at 50 Hz and the rest) need more than
    9600 baud carries: its 4 kB buffer fills (about 4.3 s of latency) and the rest is dropped."""
    loop = sim_loop
    mv = MockVehicle("px4", profile="ideal", serial="", baud=9600).start(loop)
    cli = _client(mv.serial_path)
    got = bytearray()
    loop.add_reader(cli, lambda: got.extend(os.read(cli, 65536)))
    try:
        loop.run_until_complete(asyncio.sleep(10.0))
        c = dict(mv.link.counters)
    finally:
        loop.remove_reader(cli)
        os.close(cli)
        mv.stop()
    assert c["max_queued_out"] > 4096 - 300  # full, but for less than one frame
    assert c["frames_overflow_out"] > 100
    assert abs(len(got) / 10.0 / 960.0 - 1.0) < 0.1  # the wire ran at its rate all along
    assert got[0] == 0xFD  # MAVLink 2 frames, from the first byte


@contextlib.contextmanager
def _mock_process(cmd: list[str], baud: int) -> Iterator[str]:
    """The mock started as a process (``cmd``): the pty its first line names (checked: serial
    on /dev/..., at ``baud``); terminated afterwards, and it must exit 0."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("mock: serial on /dev/") and f" at {baud} baud" in line, line
        yield line.split()[3]
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert proc.returncode == 0


def test_cli_prints_the_pty_it_serves() -> None:
    cmd = [sys.executable, "-m", "eso_offboard_sitl", "--serial", "--baud", "57600", "--profile", "ideal"]
    with _mock_process(cmd, 57600) as pty:
        assert os.path.exists(pty)


def _hover_over_serial(baud: int, budget: bool = False) -> tuple[int, list[str], dict[str, int], float]:
    """``eso-offboard run``'s runner flies a 3 s hover (auto-arm, engage auto) over the mock's pty
    at ``baud`` (``fly_mock(serial_baud=...)``: the link's rate budget and stopped streams as
    ``eso-offboard run`` applies them), mock and runner on one simulated-time loop: exit code,
    messages, the mock's link counters, the RMS of the true position's error over the second half
    of the hover. ``budget``: at the rates the rate budget picks for the link
    (``runner.rate_budget=fit``)."""
    from eso_offboard.clock import run_simulated
    from eso_offboard.config import load_config
    from eso_offboard.runner.mockflight import fly_mock

    over = {
        "supervisor.engage": "auto",
        "supervisor.auto_arm": True,
        "supervisor.duration_s": 3.0,
        "trajectory.kind": "hover",
    }
    if budget:
        over["runner.rate_budget"] = "fit"
    r = run_simulated(
        fly_mock(load_config("default", over), disturbance="none", align_paper_phase=False, serial_baud=baud)
    )
    return r.exit_code, r.messages, dict(r.mock.link.counters), r.rms_pos_err_m


def test_the_runner_flies_a_hover_over_the_pty_at_921600_in_simulated_time() -> None:
    """Exit 0; nothing overflows (the mock's buffer peaks near 400 bytes); the hover holds as over
    UDP (1.5 cm RMS in still air on the realistic 2 kg quad)."""
    code, messages, counters, rms = _hover_over_serial(921600)
    assert code == 0, messages
    assert counters["overflow_out"] == counters["overflow_in"] == counters["pty_full"] == 0
    assert counters["bytes_in"] > 10000 and counters["bytes_out"] > 10000
    assert rms < 0.04, rms


@pytest.mark.wallclock  # the real commands as processes, whose clock is the system's
def test_eso_offboard_run_flies_the_cli_mock_over_its_pty_on_the_wall_clock() -> None:
    """The documented pair of commands, as processes on the wall clock: ``eso-offboard mock
    --serial`` prints its pty, ``eso-offboard run --connect serial://PTY:921600`` flies it (exit 0)."""
    exe = os.path.join(os.path.dirname(sys.executable), "eso-offboard")
    with _mock_process([exe, "mock", "--serial", "--profile", "ideal"], 921600) as pty:
        run = subprocess.run(
            [
                exe,
                "run",
                "--connect",
                f"serial://{pty}:921600",
                "--auto-arm",
                "--trajectory",
                "hover",
                "--duration",
                "2",
                "--no-record",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert run.returncode == 0, run.stdout + run.stderr


def test_the_runner_flies_a_hover_over_the_pty_at_57600_at_the_rates_its_budget_picks() -> None:
    """At 57600 the default 250 Hz does not fit (the mock's own streams overflow and the take-off
    fails); at the rates the budget fits (50 Hz setpoints, position and attitude streams at 20 Hz)
    the hover flies: exit 0, nothing dropped, 2.3 cm RMS (1.5 cm at 921600 and 250 Hz)."""
    code, messages, counters, rms = _hover_over_serial(57600, budget=True)
    assert code == 0, messages
    assert counters["overflow_out"] == counters["overflow_in"] == counters["pty_full"] == 0
    assert rms < 0.04, rms
