"""Framing of ``.tlog`` files: records, CRC checks, resynchronisation, with byte offsets.

A ``.tlog`` is a sequence of records, each an 8-byte big-endian microsecond UNIX timestamp
followed by one raw MAVLink frame:

- MAVLink 1: ``0xFE len seq sys comp msgid payload[len] crc16``      (8 + len bytes)
- MAVLink 2: ``0xFD len incompat compat seq sys comp msgid[3] payload[len] crc16 [signature 13]``
  (12 + len bytes, + 13 when ``incompat & 1``)

The CRC (CRC-16/MCRF4XX over everything after the magic, then the message's ``crc_extra``) is
checked for every frame, not only the ones the replay decodes, so damage anywhere is reported.
This is the offline side of the link layer: ``crc_extra`` comes from pymavlink's dialect.

Damage handling (docs/quality.md R11: every complete message is kept, damage is reported with its
byte offset):

- a frame with a bad CRC (or an unknown message id, or undefined incompat flags) is reported;
  its declared length is trusted when the next record header is plausible (a MAVLink magic and
  a timestamp within a day of the last good record, or a CRC-valid frame), otherwise the reader
  resynchronises;
- resynchronising scans forward for the next CRC-valid frame behind an 8-byte timestamp; the
  bytes skipped are reported as ``garbage``;
- a last record that runs past the end of the file is reported as ``truncated``.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterator
from typing import BinaryIO

os.environ["MAVLINK20"] = "1"  # before the first pymavlink import: parse MAVLink 1 and 2

from pymavlink.dialects.v20 import ardupilotmega as _dialect  # noqa: E402

from eso_offboard.replay.readers.base import IntegrityIssue  # noqa: E402

try:  # pymavlink's own CRC: fastcrc when installed, else its pure-Python fallback
    _mcrf4xx = _dialect.mcrf4xx
except AttributeError:  # pragma: no cover - older pymavlink
    _mcrf4xx = None
if _mcrf4xx is None:  # pragma: no cover - fastcrc missing

    def _mcrf4xx(data: bytes, initial: int = 0xFFFF) -> int:
        c = _dialect.x25crc()
        c.crc = initial
        c.accumulate(bytes(data))
        return c.crc


MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
_TS_LEN = 8
_MAX_TS_JUMP_US = 86_400 * 1_000_000  # "plausible" next timestamp: within a day of the last one

# msgid -> crc_extra for every message the dialect knows
CRC_EXTRA: dict[int, int] = {msgid: cls.crc_extra for msgid, cls in _dialect.mavlink_map.items()}
MSG_NAMES: dict[int, str] = {msgid: cls.msgname for msgid, cls in _dialect.mavlink_map.items()}
MAVLINK_MAP = _dialect.mavlink_map
NAME_TO_ID: dict[str, int] = {name: msgid for msgid, name in MSG_NAMES.items()}

# A record: (record_offset, frame_start, frame_end, msgid, sysid, compid)
Record = tuple[int, int, int, int, int, int]

# _check results
_OK, _BAD_CRC, _UNKNOWN, _BAD_FLAGS, _BAD_MAGIC, _SHORT = range(6)


def _check(buf: bytes, p: int, n: int) -> tuple[int, int, int, int, int]:
    """Examine the record at ``p``: (status, frame_end, msgid, sysid, compid)."""
    f = p + _TS_LEN
    if f + 2 > n:
        return _SHORT, n, -1, -1, -1
    magic = buf[f]
    plen = buf[f + 1]
    if magic == MAGIC_V2:
        if f + 10 > n:
            return _SHORT, n, -1, -1, -1
        incompat = buf[f + 2]
        end = f + 12 + plen + (13 if incompat & 1 else 0)
        if end > n:
            return _SHORT, end, -1, -1, -1
        msgid = buf[f + 7] | (buf[f + 8] << 8) | (buf[f + 9] << 16)
        sysid, compid = buf[f + 5], buf[f + 6]
        crc_end = f + 10 + plen
        if incompat & ~1:
            return _BAD_FLAGS, end, msgid, sysid, compid
    elif magic == MAGIC_V1:
        end = f + 8 + plen
        if end > n:
            return _SHORT, end, -1, -1, -1
        msgid = buf[f + 5]
        sysid, compid = buf[f + 3], buf[f + 4]
        crc_end = f + 6 + plen
    else:
        return _BAD_MAGIC, f + 1, -1, -1, -1
    extra = CRC_EXTRA.get(msgid)
    if extra is None:
        return _UNKNOWN, end, msgid, sysid, compid
    crc = _mcrf4xx(_BYTE[extra], _mcrf4xx(buf[f + 1 : crc_end]))
    if crc != (buf[crc_end] | (buf[crc_end + 1] << 8)):
        return _BAD_CRC, end, msgid, sysid, compid
    return _OK, end, msgid, sysid, compid


_BYTE = [bytes((i,)) for i in range(256)]


def _timestamp_us(buf: bytes, p: int) -> int:
    return int.from_bytes(buf[p : p + _TS_LEN], "big")


def _plausible_header(buf: bytes, p: int, n: int, last_ts_us: int | None) -> bool:
    """A record could start at ``p``: the file ends at or just after it, or a magic follows a
    timestamp within a day of the last good one, or a CRC-valid frame follows."""
    if p + _TS_LEN >= n:
        return p <= n  # the file ends there, or inside the next timestamp (a truncated record)
    if buf[p + _TS_LEN] not in (MAGIC_V1, MAGIC_V2):
        return False
    if last_ts_us is not None and abs(_timestamp_us(buf, p) - last_ts_us) <= _MAX_TS_JUMP_US:
        return True
    return _check(buf, p, n)[0] == _OK


_DETAIL = {
    _BAD_CRC: "bad CRC",
    _UNKNOWN: "message id unknown to the dialect (CRC not checkable)",
    _BAD_FLAGS: "undefined MAVLink 2 incompat flags",
}
_KIND = {_BAD_CRC: "bad_crc", _UNKNOWN: "unknown_msgid", _BAD_FLAGS: "bad_frame"}

# Every decision at offset p reads at most two records ahead (2 x 288 bytes): with this much
# data past p in the window (or the file's end in it) the answer is the one on the whole file.
_MARGIN = 1024
CHUNK_BYTES = 1 << 20


class _Window:
    """A sliding window over a binary stream: ``buf`` holds file bytes from offset ``base``."""

    __slots__ = ("f", "buf", "base", "eof", "chunk")

    def __init__(self, f: BinaryIO, chunk: int) -> None:
        self.f, self.chunk = f, max(chunk, 4 * _MARGIN)
        self.buf = b""
        self.base = 0
        self.eof = False

    def refill(self, keep_from: int) -> int:
        """Drop the bytes before relative offset ``keep_from``, read the next chunk; returns
        the shift of relative offsets (subtract it from offsets into the old buffer)."""
        parts, got = [], 0
        while got < self.chunk:
            part = self.f.read(self.chunk - got)
            if not part:
                self.eof = True
                break
            parts.append(part)
            got += len(part)
        data = b"".join(parts)
        self.buf = self.buf[keep_from:] + data
        self.base += keep_from
        return keep_from


def iter_tlog(
    f: BinaryIO,
    on_issue: Callable[[IntegrityIssue], None],
    want: frozenset[int] | None = None,
    chunk: int = CHUNK_BYTES,
) -> Iterator[tuple[Record, bytes | None]]:
    """Split a ``.tlog`` stream into CRC-valid records, reading ``chunk`` bytes at a time.

    Yields ``(record, frame)`` in file order, ``frame`` the raw MAVLink frame for message ids in
    ``want`` (None otherwise); every damaged part goes to ``on_issue`` with its byte offset.
    Memory is the window (``chunk`` plus two records), whatever the file size: a stretch of
    garbage is scanned through, not held.
    """
    w = _Window(f, chunk)
    w.refill(0)
    buf, base = w.buf, w.base
    n = len(buf)
    last_ts: int | None = None
    p = 0
    while True:
        if n - p < _MARGIN and not w.eof:
            w.refill(p)
            buf, base, p = w.buf, w.base, 0
            n = len(buf)
        if p >= n:
            return
        status, end, msgid, sysid, compid = _check(buf, p, n)
        if status == _OK:
            yield (
                (base + p, base + p + _TS_LEN, base + end, msgid, sysid, compid),
                buf[p + _TS_LEN : end] if want is not None and msgid in want else None,
            )
            last_ts = _timestamp_us(buf, p)
            p = end
            continue
        if status in _DETAIL and _plausible_header(buf, end, n, last_ts):
            on_issue(
                IntegrityIssue(
                    _KIND[status],
                    base + p,
                    end - p,
                    f"{_DETAIL[status]}: msgid {msgid} from {sysid}:{compid}",
                )
            )
            p = end
            continue
        start = base + p
        need = f"needs {end - p} bytes" if end > n else "header incomplete"
        q = _find_valid(w, p + 1)
        buf, base = w.buf, w.base
        n = len(buf)
        if q is None:
            size = base + n
            if status == _SHORT:
                on_issue(IntegrityIssue("truncated", start, size - start, f"last record cut off ({need})"))
            else:
                on_issue(
                    IntegrityIssue("garbage", start, size - start, "no valid MAVLink record up to the end")
                )
            return
        on_issue(IntegrityIssue("garbage", start, q - start, f"skipped to the next valid record at {q}"))
        p = q - base


def _find_valid(w: _Window, start: int) -> int | None:
    """File offset of the first record at or after relative offset ``start`` whose frame is
    CRC-valid, or None; slides the window forward (keeping the record it finds in it)."""
    s = start + _TS_LEN
    while True:
        buf = w.buf
        n = len(buf)
        limit = n if w.eof else n - _MARGIN
        while s < limit:
            a = buf.find(b"\xfe", s, limit)
            b = buf.find(b"\xfd", s, limit)
            if a < 0 and b < 0:
                s = limit
                break
            c = b if a < 0 else a if b < 0 else min(a, b)
            if _check(buf, c - _TS_LEN, n)[0] == _OK:
                return w.base + c - _TS_LEN
            s = c + 1
        if w.eof:
            return None
        s -= w.refill(s - _TS_LEN)


def frame_tlog(buf: bytes) -> tuple[list[Record], list[IntegrityIssue]]:
    """Split a whole ``.tlog`` held in memory into CRC-valid records and the damage (the same
    framing as :func:`iter_tlog`, which it runs over the bytes)."""
    issues: list[IntegrityIssue] = []
    records = [rec for rec, _ in iter_tlog(io.BytesIO(buf), issues.append, None, chunk=max(len(buf), 1))]
    return records, issues


def decoder() -> _dialect.MAVLink:
    """A pymavlink decoder (v2 dialect: decodes MAVLink 1 and 2 frames)."""
    mav = _dialect.MAVLink(None)
    mav.robust_parsing = True
    return mav


MAVError = _dialect.MAVError
