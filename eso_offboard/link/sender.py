"""Everything the vehicle link sends: our heartbeat, setpoints, ground-station messages, and
the bytes others built (the proxy's forwarding), to the transport and the tlog.

We present ourselves as an onboard controller (``MAV_TYPE_ONBOARD_CONTROLLER``) sending
HEARTBEAT at 1 Hz. Setpoints go to the pinned vehicle only (:attr:`Sender.target`, None until
pinned: they are blocked) and each carries our own boot time, remembered (bounded) so that our
setpoint echoed back by a router is not taken for another sender's.
"""

from __future__ import annotations

import asyncio
import math
import os
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Protocol

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from eso_offboard.clock import now_s  # noqa: E402
from eso_offboard.core.vec3 import Quat, Vec3  # noqa: E402
from eso_offboard.link.codec import Codec, TlogWriter  # noqa: E402
from eso_offboard.link.guard import SetpointGuard  # noqa: E402
from eso_offboard.link.transport import Transport  # noqa: E402

# SET_ATTITUDE_TARGET.type_mask: ignore body roll/pitch/yaw rates, use attitude and thrust.
ATTITUDE_TYPE_MASK = 0b0000_0111
POSITION_TYPE_MASK = 0b0000_1000_0000_0000  # ignore yaw rate only (bit 11)
SENT_STAMPS_KEPT = 256


class SendStats(Protocol):
    """The counters :class:`Sender` adds to (:class:`~eso_offboard.link.mavlink.LinkStats`)."""

    tx_msgs: int
    setpoints_sent: int
    setpoints_blocked: int


class Sender:
    """Our side of the link: the outgoing codec (ids ``source_system`` / ``source_component``,
    signed with ``signing_key``), the guard every attitude setpoint passes, the clock our
    ``time_boot_ms`` counts on (set by the link when it opens: :attr:`clock`, :attr:`t0`)."""

    def __init__(
        self,
        source_system: int,
        source_component: int,
        signing_key: bytes | None,
        guard: SetpointGuard,
        stats: SendStats,
        tlog: TlogWriter | None = None,
    ) -> None:
        self.codec = Codec(source_system, source_component, self.send_bytes, signing_key)
        self.guard = guard
        self.stats = stats
        self.tlog = tlog
        self.transport: Transport | None = None
        self.clock: Callable[[], float] = now_s
        self.t0 = 0.0  # the clock at open(): our time_boot_ms counts from it
        self.target: tuple[int, int] | None = None  # the pinned vehicle's (system, component)
        self._sent_times_ms: OrderedDict[int, None] = OrderedDict()  # our recent setpoint stamps

    # -- bytes and messages ------------------------------------------------------------------
    def send_bytes(self, data: bytes) -> None:
        if self.transport is not None:
            self.transport.send(data)
        if self.tlog is not None:
            self.tlog.write(data)

    def send(self, msg: Any) -> None:
        """A pymavlink message, framed (and signed) by the codec."""
        self.stats.tx_msgs += 1
        self.codec.send(msg)

    def time_boot_ms(self) -> int:
        """Our own boot time for outgoing messages (the clock since the link opened)."""
        return int((self.clock() - self.t0) * 1000) & 0xFFFFFFFF

    def _stamp_setpoint(self) -> int:
        """``time_boot_ms`` for an outgoing setpoint, remembered (bounded)."""
        t_ms = self.time_boot_ms()
        sent = self._sent_times_ms
        sent[t_ms] = None
        if len(sent) > SENT_STAMPS_KEPT:
            sent.popitem(last=False)
        return t_ms

    def is_own_echo(self, system: int, component: int, time_boot_ms: int) -> bool:
        """A setpoint with our ids and one of our recent stamps: ours, back from a router."""
        mine = self.codec.mav
        return (system, component) == (
            mine.srcSystem,
            mine.srcComponent,
        ) and time_boot_ms in self._sent_times_ms

    async def heartbeat_loop(self) -> None:
        mav = self.codec.mav
        while True:
            self.send(
                mav.heartbeat_encode(
                    mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                    mavlink2.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink2.MAV_STATE_ACTIVE,
                )
            )
            await asyncio.sleep(1.0)

    # -- setpoints -------------------------------------------------------------------------
    def send_attitude_target(self, q_wxyz: Quat, thrust: float) -> bool:
        """SET_ATTITUDE_TARGET through the guard; False if the guard blocked it."""
        checked = self.guard.check(q_wxyz, thrust)
        target = self.target
        if checked is None or target is None:
            self.stats.setpoints_blocked += 1
            return False
        q, thr = checked
        self.stats.tx_msgs += 1
        self.codec.send_attitude_target(self._stamp_setpoint(), target, ATTITUDE_TYPE_MASK, q, thr)
        self.stats.setpoints_sent += 1
        return True

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_rad: float
    ) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED with position, velocity, acceleration feed-forward and yaw
        (the autopilot's own cascade flies it; used as the comparison baseline)."""
        values = (*pos_ned_m, *vel_ned_m_s, *acc_ned_m_s2, yaw_rad)
        target = self.target
        if target is None or not all(math.isfinite(v) for v in values):
            self.stats.setpoints_blocked += 1
            return False
        self.stats.tx_msgs += 1
        self.codec.send_position_target(
            self._stamp_setpoint(), target, mavlink2.MAV_FRAME_LOCAL_NED, POSITION_TYPE_MASK, (*values, 0.0)
        )
        self.stats.setpoints_sent += 1
        return True

    # -- to the ground station -------------------------------------------------------------
    def send_debug_vect(self, name: str, v: Vec3) -> None:
        """DEBUG_VECT (graphable in QGroundControl / MAVProxy); ``name`` at most 10 chars."""
        if all(math.isfinite(x) for x in v):
            self.send(self.codec.mav.debug_vect_encode(name.encode()[:10], int(self.clock() * 1e6), *v))

    def send_named_float(self, name: str, value: float) -> None:
        if math.isfinite(value):
            self.send(self.codec.mav.named_value_float_encode(self.time_boot_ms(), name.encode()[:10], value))

    def send_statustext(
        self, text: str | bytes, severity: int = 6, chunk_id: int = 0, chunk_seq: int = 0
    ) -> None:
        """STATUSTEXT (severity: MAV_SEVERITY, 6 = INFO), at most 50 bytes; ``chunk_id`` /
        ``chunk_seq``: :func:`~eso_offboard.link.protocol.statustext_chunks`."""
        data = text.encode() if isinstance(text, str) else text
        self.send(self.codec.mav.statustext_encode(severity, data[:50], chunk_id, chunk_seq))
