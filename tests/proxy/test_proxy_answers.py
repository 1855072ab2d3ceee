"""The proxy answers a planner's OFFBOARD request the moment the supervisor decides it: a
pymavlink planner asks a disarmed vehicle for OFFBOARD through the proxy and gets
TEMPORARILY_REJECTED, with the reason as STATUSTEXT, within one loop pass (it used to wait for a
10 ms poll of the supervisor's messages, or for the deadline). Simulated time: the mock, the
proxy and the planner step together on one event loop."""

from __future__ import annotations

import asyncio
import os
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from benchmarks.planner_flight import fly_planner  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from eso_offboard.clock import run_simulated  # noqa: E402
from eso_offboard.config import load_config  # noqa: E402

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)

MAV_CMD_DO_SET_MODE, PX4_OFFBOARD = 176, 6


class _Planner(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.peer: Any = None
        self.heard: list[tuple[float, Any]] = []
        self.transport: Any = None

    def connection_made(self, transport: Any) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.peer = addr
        now = asyncio.get_running_loop().time()
        for m in self.parser.parse_buffer(data) or ():
            self.heard.append((now, m))

    def send(self, msg: Any) -> None:
        self.transport.sendto(msg.pack(self.mav), self.peer)


RESULT: dict[str, Any] = {}


async def ask_offboard_while_disarmed(url: str, on_target: Any) -> None:
    port = int(url.rsplit(":", 1)[1])
    loop = asyncio.get_running_loop()
    transport, planner = await loop.create_datagram_endpoint(_Planner, local_addr=("127.0.0.1", port))
    try:
        while planner.peer is None or not any(m.get_type() == "LOCAL_POSITION_NED" for _, m in planner.heard):
            await asyncio.sleep(0.05)
        await asyncio.sleep(3.0)  # the proxy has identified the vehicle and is streaming its hold
        t0 = loop.time()
        planner.send(
            planner.mav.command_long_encode(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, PX4_OFFBOARD, 0, 0, 0, 0, 0)
        )
        while not any(m.get_type() == "COMMAND_ACK" and t >= t0 for t, m in planner.heard):
            await asyncio.sleep(0.001)
            if loop.time() - t0 > 10.0:
                break
        await asyncio.sleep(0.1)  # the reason follows as STATUSTEXT on the runner's next tick
        acks = [(t, m) for t, m in planner.heard if m.get_type() == "COMMAND_ACK" and t >= t0]
        texts = [m.text for t, m in planner.heard if m.get_type() == "STATUSTEXT" and t >= t0]
        RESULT.update(acks=[(t - t0, m.command, m.result) for t, m in acks], texts=texts)
    finally:
        transport.close()


def test_a_refused_offboard_request_is_answered_at_once_with_the_reason() -> None:
    cfg = load_config("default", {"runner.rate_hz": 100.0})
    run_simulated(fly_planner(ask_offboard_while_disarmed, cfg, via_proxy=True, hold_s=1.0, timeout_s=60.0))
    (delay_s, command, result), *_ = RESULT["acks"]
    assert command == MAV_CMD_DO_SET_MODE and result == mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    assert delay_s < 0.005, RESULT  # one loop pass, not a poll or a deadline
    assert any("engage refused" in t and "disarmed" in t for t in RESULT["texts"]), RESULT
