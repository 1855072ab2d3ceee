"""MAVLink 2 over a :mod:`transport <eso_offboard.link.transport>`: framing, our heartbeat,
message rates, parameter reads, commands, samples.

This module (with :mod:`eso_offboard.link.mavsdk_backend`) is the only place that imports
pymavlink. Parsing is robust (bad bytes are skipped and counted, never raised) and the receive
buffer is bounded. Every received message is stamped with the injected monotonic clock at
arrival; samples carry the vehicle's own ``time_boot_ms``.

We present ourselves as an onboard controller (``MAV_TYPE_ONBOARD_CONTROLLER``, component 191)
sending HEARTBEAT at 1 Hz. The vehicle is the first system whose component 1 sends a HEARTBEAT
with a real ``autopilot`` field; messages from anything else are ignored.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from eso_offboard.core.vec3 import Quat, Vec3  # noqa: E402
from eso_offboard.link.endpoint import Endpoint, parse_endpoint  # noqa: E402
from eso_offboard.link.guard import SetpointGuard  # noqa: E402
from eso_offboard.link.transport import Transport, open_transport  # noqa: E402
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample  # noqa: E402

log = logging.getLogger(__name__)

MAX_RX_BUFFER_BYTES = 4096  # > 1 full MAVLink 2 frame (280 bytes) many times over
MSG_ID_LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_ID_ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
MAV_RESULT_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
_INT_PARAM_TYPES = {
    mavlink2.MAV_PARAM_TYPE_INT8,
    mavlink2.MAV_PARAM_TYPE_INT16,
    mavlink2.MAV_PARAM_TYPE_INT32,
    mavlink2.MAV_PARAM_TYPE_UINT8,
    mavlink2.MAV_PARAM_TYPE_UINT16,
    mavlink2.MAV_PARAM_TYPE_UINT32,
}
# SET_ATTITUDE_TARGET.type_mask: ignore body roll/pitch/yaw rates, use attitude and thrust.
ATTITUDE_TYPE_MASK = 0b0000_0111


_SAT = mavlink2.MAVLink_set_attitude_target_message
_SAT_PAYLOAD = struct.Struct(_SAT.unpacker.format)  # wire order: time, q[4], rates[3], thrust, ids, mask
_SAT_CRC_EXTRA = bytes((_SAT.crc_extra,))
_V2_HEADER = struct.Struct("<BBBBBBBHB")
_LPN = mavlink2.MAVLink_local_position_ned_message
_LPN_PAYLOAD = struct.Struct(_LPN.unpacker.format)  # time_boot_ms, x, y, z, vx, vy, vz
_LPN_CRC_EXTRA = bytes((_LPN.crc_extra,))  # magic, len, incompat, compat, seq, sys, comp, msgid (24 bit)


class Codec:
    """pymavlink framing with robust parsing and a bounded receive buffer."""

    def __init__(self, source_system: int, source_component: int, sink: Callable[[bytes], None]) -> None:
        self._sink = sink
        self.mav = mavlink2.MAVLink(self, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self.bad_frames = 0
        self.overflows = 0

    def write(self, data: bytes) -> None:  # pymavlink's "file"
        self._sink(bytes(data))

    def feed(self, data: bytes) -> list[Any]:
        """Parse ``data``; return the good messages (bad data is counted and dropped)."""
        out: list[Any] = []
        mav = self.mav
        try:
            msgs = mav.parse_buffer(data) or ()
        except Exception as exc:  # robust parsing should not raise; never let it escape
            log.debug("parser error: %s", exc)
            msgs = ()
            mav.buf, mav.buf_index = bytearray(), 0
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad_frames += 1
            else:
                out.append(m)
        if mav.buf_len() > MAX_RX_BUFFER_BYTES:
            self.overflows += 1
            mav.buf, mav.buf_index = bytearray(), 0
        return out

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def position_frame(self, data: bytes) -> tuple[int, tuple[Any, ...]] | None:
        """``(source system, LOCAL_POSITION_NED fields)`` if ``data`` is exactly one unsigned
        MAVLink 2 LOCAL_POSITION_NED frame with a valid CRC and no partial frame is buffered;
        else None (the datagram then goes through pymavlink's parser). The fast path of the
        sample-to-setpoint latency (QUALITY.md S2); a test checks it against pymavlink."""
        n = len(data)
        if n < 12 or data[0] != 0xFD or data[2] != 0 or data[7] != _LPN.id or data[8] or data[9]:
            return None
        plen = data[1]
        if n != plen + 12 or plen > _LPN_PAYLOAD.size or self.mav.buf_len():
            return None
        crc = mavlink2.x25crc(data[1 : 10 + plen])
        crc.accumulate(_LPN_CRC_EXTRA)
        if crc.crc != data[10 + plen] | data[11 + plen] << 8:
            return None
        payload = data[10 : 10 + plen] + bytes(_LPN_PAYLOAD.size - plen)  # MAVLink 2 zero truncation
        return data[5], _LPN_PAYLOAD.unpack(payload)

    def send_attitude_target(
        self, time_boot_ms: int, target: tuple[int, int], type_mask: int, q: Quat, thrust: float
    ) -> None:
        """SET_ATTITUDE_TARGET framed directly (body rates 0): the same bytes pymavlink's
        ``set_attitude_target_encode(...).pack()`` makes (a test compares them), in a fifth of
        the time; this is on the sample-to-setpoint latency path (QUALITY.md S2)."""
        mav = self.mav
        if mav.signing.sign_outgoing:  # signing needs pymavlink's packer
            msg = mav.set_attitude_target_encode(time_boot_ms, *target, type_mask, q, 0.0, 0.0, 0.0, thrust)
            self.send(msg)
            return
        payload = _SAT_PAYLOAD.pack(time_boot_ms, *q, 0.0, 0.0, 0.0, thrust, target[0], target[1], type_mask)
        n = len(payload)
        while n > 1 and payload[n - 1] == 0:  # MAVLink 2 drops trailing zero bytes
            n -= 1
        mid = _SAT.id
        head = (0xFD, n, 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF, mid >> 16)
        frame = _V2_HEADER.pack(*head)
        frame += payload[:n]
        crc = mavlink2.x25crc(frame[1:])
        crc.accumulate(_SAT_CRC_EXTRA)
        frame += struct.pack("<H", crc.crc)
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)
        self._sink(frame)


class TlogWriter:
    """A ``.tlog``: per frame an 8-byte big-endian timestamp (us since the epoch), then the frame."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(path, "wb")  # noqa: SIM115 - closed by close()

    def write(self, data: bytes) -> None:
        # Wall time only labels the record (tlog convention); no timeout ever reads it.
        self._f.write(struct.pack(">Q", int(time.time() * 1e6)) + data)

    def close(self) -> None:
        self._f.close()


@dataclass(slots=True)
class LinkStats:
    rx_msgs: int = 0
    tx_msgs: int = 0
    setpoints_sent: int = 0
    setpoints_blocked: int = 0
    foreign_msgs: int = 0
    counts: dict[str, int] = field(default_factory=dict)


class VehicleLink:
    """One autopilot over one transport, pymavlink backend.

    Callbacks (set by the runner, all called from the event loop with the arrival time
    ``t_s`` of the monotonic clock): ``on_heartbeat(ModeSample, t_s)``,
    ``on_position(PositionSample, t_s)``, ``on_attitude(AttitudeSample, t_s)``,
    ``on_statustext(text, t_s)``.
    """

    backend = "pymavlink"

    def __init__(
        self,
        endpoint: Endpoint | str,
        *,
        source_system: int = 1,
        source_component: int = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER,
        clock: Callable[[], float] = time.monotonic,
        guard: SetpointGuard | None = None,
        tlog_path: Path | None = None,
    ) -> None:
        self.endpoint = parse_endpoint(endpoint) if isinstance(endpoint, str) else endpoint
        self.clock = clock
        self.guard = guard or SetpointGuard()
        self.stats = LinkStats()
        self.transport: Transport | None = None
        self.codec = Codec(source_system, source_component, self._send_bytes)
        self._tlog = TlogWriter(tlog_path) if tlog_path else None
        self.target_system: int | None = None
        self.target_component = 1
        self.autopilot: int | None = None
        self.last_heartbeat: ModeSample | None = None
        self.last_heartbeat_s: float | None = None
        self.last_time_boot_ms = 0
        self._t0 = clock()
        self._acks: dict[int, asyncio.Future[int]] = {}
        self._params: dict[str, asyncio.Future[float]] = {}
        self._identified = asyncio.Event()
        self._hb_task: asyncio.Task[None] | None = None
        self.on_heartbeat: Callable[[ModeSample, float], None] = lambda m, t: None
        self.on_position: Callable[[PositionSample, float], None] = lambda s, t: None
        self.on_attitude: Callable[[AttitudeSample, float], None] = lambda s, t: None
        self.on_statustext: Callable[[str, float], None] = lambda s, t: None

    # -- lifecycle -------------------------------------------------------------------------
    async def open(self) -> None:
        if self.transport is not None:
            return
        self.transport = await open_transport(self.endpoint, self._on_bytes)
        self._hb_task = asyncio.get_running_loop().create_task(self._heartbeat_loop())

    def close(self) -> None:
        if self._hb_task is not None:
            self._hb_task.cancel()
        if self.transport is not None:
            self.transport.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    async def wait_vehicle(self, timeout_s: float) -> bool:
        try:
            await asyncio.wait_for(self._identified.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    # -- receive ---------------------------------------------------------------------------
    def _on_bytes(self, data: bytes) -> None:
        t_s = self.clock()
        fast = self.codec.position_frame(data)
        if fast is not None:
            self.stats.rx_msgs += 1
            if self._tlog is not None:
                self._tlog.write(data)
            src, (t_ms, x, y, z, vx, vy, vz) = fast
            if self.target_system is None:
                return  # identified by HEARTBEAT only
            if src != self.target_system:
                self.stats.foreign_msgs += 1
                return
            counts = self.stats.counts
            counts["LOCAL_POSITION_NED"] = counts.get("LOCAL_POSITION_NED", 0) + 1
            self._position(PositionSample(t_ms, (x, y, z), (vx, vy, vz)), t_s)
            return
        for msg in self.codec.feed(data):
            self.stats.rx_msgs += 1
            if self._tlog is not None:
                self._tlog.write(msg.get_msgbuf())
            self._dispatch(msg, t_s)

    def _dispatch(self, msg: Any, t_s: float) -> None:
        mtype = msg.get_type()
        src = msg.get_srcSystem()
        if self.target_system is None:
            if mtype == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.autopilot != 8 and msg.type != 6:
                self.target_system = src
                self.autopilot = msg.autopilot
                log.info("vehicle: system %d autopilot %d type %d", src, msg.autopilot, msg.type)
                self._identified.set()
            else:
                return
        if src != self.target_system:
            self.stats.foreign_msgs += 1
            return
        self.stats.counts[mtype] = self.stats.counts.get(mtype, 0) + 1
        if mtype == "LOCAL_POSITION_NED":
            pos, vel = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
            self._position(PositionSample(msg.time_boot_ms, pos, vel), t_s)
        elif mtype == "ATTITUDE_QUATERNION":
            self.on_attitude(AttitudeSample(msg.time_boot_ms, (msg.q1, msg.q2, msg.q3, msg.q4)), t_s)
        elif mtype == "HEARTBEAT":
            if msg.get_srcComponent() != self.target_component:
                return
            mode = ModeSample(
                self.last_time_boot_ms, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status
            )
            self.last_heartbeat, self.last_heartbeat_s = mode, t_s
            self.on_heartbeat(mode, t_s)
        elif mtype == "COMMAND_ACK":
            fut = self._acks.get(msg.command)
            if fut is not None and not fut.done() and msg.result != mavlink2.MAV_RESULT_IN_PROGRESS:
                fut.set_result(msg.result)
        elif mtype == "PARAM_VALUE":
            name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id
            fut = self._params.get(name)
            if fut is not None and not fut.done():
                fut.set_result(self._param_value(msg))
        elif mtype == "STATUSTEXT":
            self.on_statustext(str(msg.text), t_s)

    def _position(self, sample: PositionSample, t_s: float) -> None:
        self.last_time_boot_ms = sample.time_boot_ms
        self.on_position(sample, t_s)

    def _param_value(self, msg: Any) -> float:
        value = float(msg.param_value)
        if self.autopilot == mavlink2.MAV_AUTOPILOT_PX4 and msg.param_type in _INT_PARAM_TYPES:
            # PX4 sends integers bytewise inside the float; accept a plain cast too.
            as_int = struct.unpack("<i", struct.pack("<f", value))[0]
            if not (value.is_integer() and abs(value) < 1e6) or abs(as_int) < 1e6:
                return float(as_int)
        return value

    # -- send ------------------------------------------------------------------------------
    def _send_bytes(self, data: bytes) -> None:
        if self.transport is not None:
            self.transport.send(data)
        if self._tlog is not None:
            self._tlog.write(data)

    def _send(self, msg: Any) -> None:
        self.stats.tx_msgs += 1
        self.codec.send(msg)

    def time_boot_ms(self) -> int:
        """Our own boot time for outgoing messages (monotonic, from link creation)."""
        return int((self.clock() - self._t0) * 1000) & 0xFFFFFFFF

    async def _heartbeat_loop(self) -> None:
        mav = self.codec.mav
        while True:
            self._send(
                mav.heartbeat_encode(
                    mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                    mavlink2.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink2.MAV_STATE_ACTIVE,
                )
            )
            await asyncio.sleep(1.0)

    def send_attitude_target(self, q_wxyz: Quat, thrust: float) -> bool:
        """SET_ATTITUDE_TARGET through the guard; False if the guard blocked it."""
        checked = self.guard.check(q_wxyz, thrust)
        if checked is None or self.target_system is None:
            self.stats.setpoints_blocked += 1
            return False
        q, thr = checked
        self.stats.tx_msgs += 1
        self.codec.send_attitude_target(
            self.time_boot_ms(), (self.target_system, self.target_component), ATTITUDE_TYPE_MASK, q, thr
        )
        self.stats.setpoints_sent += 1
        return True

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_rad: float
    ) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED with position, velocity, acceleration feed-forward and yaw
        (the autopilot's own cascade flies it; used as the comparison baseline)."""
        values = (*pos_ned_m, *vel_ned_m_s, *acc_ned_m_s2, yaw_rad)
        if self.target_system is None or not all(math.isfinite(v) for v in values):
            self.stats.setpoints_blocked += 1
            return False
        mask = 0b0000_1000_0000_0000  # ignore yaw rate only (bit 11)
        self._send(
            self.codec.mav.set_position_target_local_ned_encode(
                self.time_boot_ms(),
                self.target_system,
                self.target_component,
                mavlink2.MAV_FRAME_LOCAL_NED,
                mask,
                *values,
                0.0,
            )
        )
        self.stats.setpoints_sent += 1
        return True

    def send_debug_vect(self, name: str, v: Vec3) -> None:
        """DEBUG_VECT (graphable in QGroundControl / MAVProxy); ``name`` at most 10 chars."""
        if all(math.isfinite(x) for x in v):
            self._send(self.codec.mav.debug_vect_encode(name.encode()[:10], int(self.clock() * 1e6), *v))

    def send_named_float(self, name: str, value: float) -> None:
        if math.isfinite(value):
            msg = self.codec.mav.named_value_float_encode(self.time_boot_ms(), name.encode()[:10], value)
            self._send(msg)

    def send_command(self, command: int, params: tuple[float, ...]) -> None:
        p = (*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[:7]
        self._send(
            self.codec.mav.command_long_encode(self.target_system or 1, self.target_component, command, 0, *p)
        )

    async def command(
        self, command: int, params: tuple[float, ...], timeout_s: float = 1.0, retries: int = 3
    ) -> int | None:
        """COMMAND_LONG with retries; the MAV_RESULT of the ack, or None without an answer."""
        return await self._request(
            self._acks, command, lambda: self.send_command(command, params), timeout_s, retries
        )

    async def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float | None:
        def send() -> None:
            mav = self.codec.mav
            self._send(
                mav.param_request_read_encode(
                    self.target_system or 1, self.target_component, name.encode(), -1
                )
            )

        return await self._request(self._params, name, send, timeout_s, retries)

    @staticmethod
    async def _request(
        pending: dict[Any, asyncio.Future[Any]],
        key: Any,
        send: Callable[[], None],
        timeout_s: float,
        retries: int,
    ) -> Any:
        """Send, then wait up to ``timeout_s`` for ``_dispatch`` to resolve ``pending[key]``;
        ``retries`` tries in all; None without an answer."""
        for _ in range(retries):
            fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
            pending[key] = fut
            send()
            try:
                return await asyncio.wait_for(fut, timeout_s)
            except TimeoutError:
                continue
            finally:
                pending.pop(key, None)
        return None

    async def set_message_interval(self, msg_id: int, rate_hz: float) -> int | None:
        return await self.command(CMD_SET_MESSAGE_INTERVAL, (float(msg_id), 1e6 / rate_hz))

    # -- autopilot actions (``adapter``: an :mod:`eso_offboard.runner.adapters` adapter) -----
    async def engage(self, adapter: Any) -> bool | None:
        """Request OFFBOARD / GUIDED: True accepted, False refused, None no answer."""
        cmd, params = adapter.engage_command()
        result = await self.command(cmd, params, timeout_s=1.0, retries=2)
        return None if result is None else result == MAV_RESULT_ACCEPTED

    async def handback(self, adapter: Any, kind: str) -> bool:
        """Request hold / land once (re-sent only without an answer, within ~0.6 s)."""
        cmd, params = adapter.handback_command(kind)
        return await self.command(cmd, params, timeout_s=0.3, retries=2) == MAV_RESULT_ACCEPTED

    async def takeoff(self, adapter: Any, altitude_m: float) -> str | None:
        """Arm and take off; None on success, else what failed."""
        for cmd, params in adapter.takeoff_commands(altitude_m):
            result = await self.command(cmd, params, timeout_s=1.0, retries=3)
            if result != MAV_RESULT_ACCEPTED:
                return f"command {cmd} result {result}"
            await asyncio.sleep(0.2)
        return None
