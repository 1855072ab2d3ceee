"""A minimal MAVLink 2 client over UDP, for tests and scripts that talk to the mock.

Not a flight stack: it keeps the latest message of each type, collects COMMAND_ACKs and
STATUSTEXTs, and sends what it is told. ``pump`` reads for a given time.

Two clocks, as the mock has: by default it blocks on its socket on the monotonic clock, beside a
mock in its own thread. With ``loop`` (an asyncio event loop, typically a simulated-time one with
the mock started on it: ``MockVehicle.start(loop)``) every wait runs that loop for the time asked,
so the client and the mock step together on the loop's clock; use :meth:`now` and :meth:`pump`
(not ``time``) for time in a test.
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections import defaultdict
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class MiniClient:
    def __init__(
        self,
        sysid: int = 255,
        compid: int = 190,
        bind: tuple[str, int] = ("127.0.0.1", 0),
        loop: asyncio.AbstractEventLoop | None = None,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.loop = loop
        if loop is None:
            self.sock.settimeout(0.002)
        else:
            self.sock.setblocking(False)
        self.address: tuple[str, int] = self.sock.getsockname()
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.peer: tuple[str, int] | None = None
        self.last: dict[str, Any] = {}
        self.received: dict[str, list[tuple[float, Any]]] = defaultdict(list)
        self.keep = {"COMMAND_ACK", "STATUSTEXT", "HEARTBEAT", "LOCAL_POSITION_NED", "PARAM_VALUE"}

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> MiniClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def now(self) -> float:
        """The client's clock: the loop's, or ``time.monotonic()``."""
        return self.loop.time() if self.loop is not None else time.monotonic()

    def send(self, msg: Any) -> None:
        assert self.peer is not None, "no peer yet: pump() until a packet arrived, or set .peer"
        self.sock.sendto(msg.pack(self.mav), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def _take(self, data: bytes, addr: Any, out: list[Any], until: Any) -> bool:
        """Parse one datagram into ``out``; True once ``until(msg)`` held (the rest is dropped)."""
        self.peer = self.peer or addr
        for msg in self.mav.parse_buffer(data) or []:
            t = msg.get_type()
            self.last[t] = msg
            if t in self.keep:
                self.received[t].append((self.now(), msg))
            out.append(msg)
            if until is not None and until(msg):
                return True
        return False

    def pump(self, duration_s: float, until: Any = None) -> list[Any]:
        """Read for ``duration_s`` (or until ``until(msg)`` is true); returns the messages read."""
        if self.loop is not None:
            return self._pump_loop(self.loop, duration_s, until)
        end = time.monotonic() + duration_s
        out: list[Any] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                data = b""
            if data and self._take(data, addr, out, until):
                return out
            if time.monotonic() >= end:
                return out

    def _pump_loop(self, loop: asyncio.AbstractEventLoop, duration_s: float, until: Any) -> list[Any]:
        out: list[Any] = []
        done = loop.create_future()

        def finish() -> None:
            if not done.done():
                done.set_result(None)

        def readable() -> None:
            while not done.done():
                try:
                    data, addr = self.sock.recvfrom(65536)
                except (BlockingIOError, InterruptedError):
                    return
                if self._take(data, addr, out, until):
                    finish()

        loop.add_reader(self.sock, readable)
        timer = loop.call_later(max(0.0, duration_s), finish)
        try:
            loop.run_until_complete(done)
        finally:
            timer.cancel()
            loop.remove_reader(self.sock)
        return out

    def wait_for(self, msg_type: str, timeout_s: float = 2.0, cond: Any = None) -> Any:
        """The next ``msg_type`` message (satisfying ``cond``), as soon as it arrives."""
        found = self.pump(timeout_s, until=lambda m: m.get_type() == msg_type and (cond is None or cond(m)))
        if found and found[-1].get_type() == msg_type and (cond is None or cond(found[-1])):
            return found[-1]
        raise TimeoutError(f"no {msg_type} within {timeout_s} s")

    def command(self, cmd: int, *params: float, timeout_s: float = 2.0) -> Any:
        """COMMAND_LONG to system 1 component 1; returns its COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))
        return self.wait_for("COMMAND_ACK", timeout_s, lambda m: m.command == cmd)

    def attitude_target(self, q: tuple[float, ...], thrust: float, type_mask: int = 7) -> None:
        self.send(self.mav.set_attitude_target_encode(0, 1, 1, type_mask, list(q), 0.0, 0.0, 0.0, thrust))

    def stream_attitude(
        self, seconds: float, thrust: float, q: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    ) -> float:
        """Send attitude targets at ~50 Hz for ``seconds``, reading meanwhile; returns the
        client's time (:meth:`now`) of the last one sent."""
        end = self.now() + seconds
        last = self.now()
        while self.now() < end:
            self.attitude_target(q, thrust)
            last = self.now()
            self.pump(0.02)
        return last

    def position_target(
        self,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
        acc: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
        type_mask: int = 2048,
    ) -> None:
        self.send(
            self.mav.set_position_target_local_ned_encode(0, 1, 1, 1, type_mask, *pos, *vel, *acc, yaw, 0.0)
        )
