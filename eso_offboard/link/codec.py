"""MAVLink 2 framing for the link: pymavlink's parser (robust, bounded, signature checked first)
and the fast paths of the streams that carry the flight (LOCAL_POSITION_NED and
ATTITUDE_QUATERNION in, SET_ATTITUDE_TARGET out, each checked against pymavlink by tests); the
tlog record.
"""

from __future__ import annotations

import logging
import os
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from eso_offboard.core.vec3 import Quat  # noqa: E402
from eso_offboard.link.signing import (  # noqa: E402
    UNSIGNED_ALLOWED,
    StreamTable,
    StrictMAVLink,
    enable_signing,
)
from eso_offboard.records import RecordFile  # noqa: E402

log = logging.getLogger(__name__)

MAX_RX_BUFFER_BYTES = 4096  # > 1 full MAVLink 2 frame (280 bytes) many times over

_SAT = mavlink2.MAVLink_set_attitude_target_message
_SAT_PAYLOAD = struct.Struct(_SAT.unpacker.format)  # wire order: time, q[4], rates[3], thrust, ids, mask
_SPT = mavlink2.MAVLink_set_position_target_local_ned_message
_SPT_PAYLOAD = struct.Struct(_SPT.unpacker.format)  # time, pos, vel, acc, yaw, yaw rate, mask, ids, frame
_V2_HEADER = struct.Struct("<BBBBBBBHB")
_MCRF4XX = mavlink2.mcrf4xx  # pymavlink's CRC-16/MCRF4XX in C (fastcrc); None without fastcrc


def frame_crc(data: bytes, crc_extra: int) -> int:
    """MAVLink's X.25 checksum (CRC-16/MCRF4XX) of a frame's ``data`` (the bytes after the magic
    byte) and the message's CRC extra byte, as pymavlink's ``x25crc`` computes it."""
    if _MCRF4XX is None:
        crc = mavlink2.x25crc(data)
        crc.accumulate(bytes((crc_extra,)))
        return int(crc.crc)
    return int(_MCRF4XX(bytes((crc_extra,)), _MCRF4XX(data, 0xFFFF)))
_UNKNOWN = mavlink2.MAVLink_unknown
# message id -> payload layout of the frames decoded without pymavlink: LOCAL_POSITION_NED
# (time_boot_ms, x, y, z, vx, vy, vz), ATTITUDE_QUATERNION (time_boot_ms, q1..q4, rates, repr_offset_q)
_FAST_IN = {
    m.id: struct.Struct(m.unpacker.format)
    for m in (mavlink2.MAVLink_local_position_ned_message, mavlink2.MAVLink_attitude_quaternion_message)
}


class Codec:
    """pymavlink framing with robust parsing and a bounded receive buffer; with ``signing_key``
    outgoing frames are signed and incoming ones must be (see :mod:`eso_offboard.link.signing`).
    ``streams``: the replay table, shared by every parser of one link (default: its own)."""

    def __init__(
        self,
        source_system: int,
        source_component: int,
        sink: Callable[[bytes], None],
        signing_key: bytes | None = None,
        streams: StreamTable | None = None,
    ) -> None:
        self._sink = sink
        self.mav = StrictMAVLink(
            self, srcSystem=source_system, srcComponent=source_component, streams=streams
        )
        self.mav.robust_parsing = True
        if signing_key is not None:
            enable_signing(self.mav, signing_key, sign_outgoing=True)
        self.signed = signing_key is not None
        self.bad_frames = 0
        self.overflows = 0

    @property
    def signature_rejects(self) -> int:
        """Frames dropped because they were unsigned or badly signed (0 without a key)."""
        return int(self.mav.signing.reject_count)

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
            # pymavlink hands out a frame with an unknown message id unchecked (no CRC, no
            # signature): it is noise, not a message
            if m.get_type() == "BAD_DATA" or isinstance(m, _UNKNOWN):
                self.bad_frames += 1
            elif self.signed and not m._signed and m.get_msgId() not in UNSIGNED_ALLOWED:
                self.bad_frames += 1
            else:
                out.append(m)
        if mav.buf_len() > MAX_RX_BUFFER_BYTES:
            self.overflows += 1
            mav.buf, mav.buf_index = bytearray(), 0
        return out

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def fast_frame(
        self, data: bytes, unread: frozenset[int] = frozenset()
    ) -> tuple[int, tuple[Any, ...] | None] | None:
        """``(message id, fields)`` if ``data`` is exactly one unsigned MAVLink 2
        LOCAL_POSITION_NED or ATTITUDE_QUATERNION frame with a valid CRC and no partial frame is
        buffered, ``(message id, None)`` for such a frame of a message in ``unread`` (checked,
        not decoded: what the caller only counts); else None (the datagram then goes through
        pymavlink's parser). The position is the sample-to-setpoint latency's path
        (docs/quality.md S2), the streams are most of what the vehicle sends; a test checks this
        against pymavlink. The source ids are ``data[5]`` and ``data[6]``. With signing on it is
        never taken: every frame goes through the signature check."""
        n = len(data)
        if self.signed or n < 12 or data[0] != 0xFD or data[2] != 0 or data[8] or data[9]:
            return None
        msg_id = data[7]
        layout = _FAST_IN.get(msg_id)
        if layout is None and msg_id not in unread:
            return None
        kind = mavlink2.mavlink_map[msg_id]
        plen = data[1]
        if n != plen + 12 or plen > kind.unpacker.size or self.mav.buf_len():
            return None
        if frame_crc(data[1 : 10 + plen], kind.crc_extra) != data[10 + plen] | data[11 + plen] << 8:
            return None
        if layout is None:
            return msg_id, None
        payload = data[10 : 10 + plen] + bytes(layout.size - plen)  # MAVLink 2 zero truncation
        return msg_id, layout.unpack(payload)

    def send_attitude_target(
        self, time_boot_ms: int, target: tuple[int, int], type_mask: int, q: Quat, thrust: float
    ) -> None:
        """SET_ATTITUDE_TARGET framed directly (body rates 0): the same bytes pymavlink's
        ``set_attitude_target_encode(...).pack()`` makes (a test compares them), in a fifth of
        the time; this is on the sample-to-setpoint latency path (docs/quality.md S2)."""
        mav = self.mav
        if mav.signing.sign_outgoing:  # signing needs pymavlink's packer
            self.send(mav.set_attitude_target_encode(time_boot_ms, *target, type_mask, q, 0, 0, 0, thrust))
            return
        payload = _SAT_PAYLOAD.pack(time_boot_ms, *q, 0.0, 0.0, 0.0, thrust, target[0], target[1], type_mask)
        self._send_frame(_SAT, payload)

    def send_position_target(
        self, time_boot_ms: int, target: tuple[int, int], frame: int, mask: int, values: tuple[float, ...]
    ) -> None:
        """SET_POSITION_TARGET_LOCAL_NED (``values``: position, velocity, acceleration, yaw, yaw
        rate) framed directly, as :meth:`send_attitude_target` (a test compares the bytes)."""
        mav = self.mav
        if mav.signing.sign_outgoing:
            self.send(mav.set_position_target_local_ned_encode(time_boot_ms, *target, frame, mask, *values))
            return
        payload = _SPT_PAYLOAD.pack(time_boot_ms, *values, mask, target[0], target[1], frame)
        self._send_frame(_SPT, payload)

    def _send_frame(self, kind: Any, payload: bytes) -> None:
        """One unsigned MAVLink 2 frame of message class ``kind`` around ``payload``."""
        mav = self.mav
        n = len(payload)
        while n > 1 and payload[n - 1] == 0:  # MAVLink 2 drops trailing zero bytes
            n -= 1
        mid = kind.id
        head = (0xFD, n, 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF, mid >> 16)
        frame = _V2_HEADER.pack(*head)
        frame += payload[:n]
        frame += struct.pack("<H", frame_crc(frame[1:], kind.crc_extra))
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)
        self._sink(frame)


def discard(data: bytes) -> None:
    """Receive-only parsers never send."""


class TlogWriter(RecordFile):
    """A ``.tlog``: per frame an 8-byte big-endian timestamp (us since the epoch, from
    ``unix_s()``), then the frame; best-effort (:class:`~eso_offboard.records.RecordFile`)."""

    def __init__(self, path: Path, unix_s: Callable[[], float]) -> None:
        super().__init__(path)
        self.unix_s = unix_s

    def write(self, data: bytes) -> None:
        # Wall time only labels the record (tlog convention); no timeout ever reads it.
        super().write(struct.pack(">Q", int(self.unix_s() * 1e6)) + data)
