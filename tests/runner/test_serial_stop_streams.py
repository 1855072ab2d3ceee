"""On a serial link the runner asks the autopilot to stop the default streams it does not read
(issue 26 item 2): MAV_CMD_SET_MESSAGE_INTERVAL with interval -1 for each of
``eso_offboard.link.budget.UNUSED_STREAMS``, which the mock honours as both autopilots do
(``sitl/eso_offboard_sitl/mavserver.py``). Measured on the mock's pty at 57600 baud in simulated
time: the bytes/s the mock puts on the wire, alone (a client that only reads) and once the
runner flies its hover at the rates its budget fits, with and without the stop.
"""

from __future__ import annotations

import asyncio
import os
import tty
from dataclasses import dataclass

import pytest

from eso_offboard.autopilot import autopilot_for
from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.link.budget import (
    UNUSED_STREAMS,
    Rates,
    apply_rate_budget,
    downlink,
    link_capacity_bytes_s,
    serial_capacity_bytes_s,
    stop_streams,
)
from eso_offboard.runner.assemble import build_link
from eso_offboard.runner.runner import Runner

pytestmark = pytest.mark.flight

BAUD = 57600
WINDOW_S = 2.0


@dataclass
class Measured:
    code: int
    alone_bytes_s: float  # the mock's wire rate before the runner, a client only reading
    flying_bytes_s: float  # over WINDOW_S from 1 s after tracking began
    stopped: list[int]
    planned_down_bytes_s: float  # the budget's worst case from the vehicle at the rates flown
    overflow: int


def _fly(stop: bool) -> Measured:
    from eso_offboard_sitl import MockVehicle

    cfg = load_config(
        "default",
        {
            "supervisor.engage": "auto",
            "supervisor.auto_arm": True,
            "supervisor.duration_s": 5.0,
            "trajectory.kind": "hover",
            "runner.rate_budget": "fit",
        },
    )

    async def fly() -> Measured:
        loop = asyncio.get_running_loop()
        mock = MockVehicle(
            "px4",
            profile="realistic",
            serial="",
            baud=BAUD,
            params=dict(autopilot_for("px4").required_params),
            disturbance="none",
        ).start(loop)
        c = mock.link.counters
        try:
            cli = os.open(mock.serial_path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            tty.setraw(cli)
            loop.add_reader(cli, lambda: os.read(cli, 65536))
            await asyncio.sleep(1.0)  # the mock's buffer fills
            b0, t0 = c["bytes_out"], loop.time()
            await asyncio.sleep(WINDOW_S)
            alone = (c["bytes_out"] - b0) / (loop.time() - t0)
            loop.remove_reader(cli)
            os.close(cli)
            url = f"serial://{mock.serial_path}:{BAUD}"
            flown = apply_rate_budget(cfg, url, signed=False)
            runner = Runner(flown, build_link(flown, url))
            if stop:
                runner.stop_streams = stop_streams(flown, url)
            window: list[float] = []

            async def measure() -> None:
                while runner.supervisor is None or runner.supervisor.track_start_s is None:
                    await asyncio.sleep(0.05)
                await asyncio.sleep(1.0)
                b1, t1 = c["bytes_out"], loop.time()
                await asyncio.sleep(WINDOW_S)
                window.append((c["bytes_out"] - b1) / (loop.time() - t1))

            task = loop.create_task(measure())
            code = await runner.run()
            task.cancel()
        finally:
            mock.stop()
        rc = flown.runner
        planned = downlink(Rates(rc.rate_hz, rc.position_rate_hz, rc.attitude_rate_hz, rc.gcs_rate_hz))
        return Measured(
            code,
            alone,
            window[0] if window else float("nan"),
            list(runner.streams_stopped),
            planned.total,
            c["frames_overflow_out"],
        )

    return run_simulated(fly())


def test_stop_streams_is_the_budgets_decision() -> None:
    cfg = load_config("default")
    assert stop_streams(cfg, "serial:///dev/ttyAMA0:921600") == tuple(UNUSED_STREAMS.values())
    assert stop_streams(cfg, "udpin://127.0.0.1:14540") == ()  # unlimited: a shared port is left alone
    limited = load_config("default", {"runner.link_capacity_bytes_s": 20000})
    assert stop_streams(limited, "udpin://127.0.0.1:14540") == tuple(UNUSED_STREAMS.values())
    assert link_capacity_bytes_s(limited, "serial:///dev/ttyAMA0:921600") == 20000  # the smaller
    assert link_capacity_bytes_s(cfg, "serial:///dev/ttyAMA0:57600") == serial_capacity_bytes_s(57600)


def test_unused_streams_are_the_ones_the_link_only_counts() -> None:
    """The ids are MAVLink's (pymavlink's dialect), and exactly what the link counts and never
    decodes: nothing the runner reads is stopped."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from eso_offboard.link.mavlink import COUNTED_ONLY

    for name, msg_id in UNUSED_STREAMS.items():
        assert getattr(mav, f"MAVLINK_MSG_ID_{name}") == msg_id
    assert set(UNUSED_STREAMS.values()) == set(COUNTED_ONLY)


def test_over_the_pty_at_57600_the_mock_sends_less_once_the_runner_stops_its_unused_streams() -> None:
    """With the runner flying at the budget's rates (50 Hz, streams at 20 Hz) and the unused
    streams stopped, the mock sends less than the budget planned from the vehicle (3.68 kB/s,
    an allowance for those streams included) and over 2 kB/s less than alone or than the same
    flight without the stop. Measured: alone 4.53 kB/s, flying with the stop 1.87, without it
    4.95 (86 % of the 5.76 kB/s wire, above the plan: the mock's ATTITUDE at 50 Hz alone is
    more than the allowance). The PX4 mock accepts 7 of the 8 (EKF_STATUS_REPORT is
    ArduPilot's)."""
    with_stop, without = _fly(True), _fly(False)
    assert with_stop.code == 0 and without.code == 0
    assert len(with_stop.stopped) == len(UNUSED_STREAMS) - 1 and without.stopped == []
    assert with_stop.flying_bytes_s < with_stop.planned_down_bytes_s, with_stop
    assert with_stop.flying_bytes_s < with_stop.alone_bytes_s - 2000.0, with_stop
    assert with_stop.flying_bytes_s < without.flying_bytes_s - 2000.0, (with_stop, without)
    assert with_stop.overflow == 0
