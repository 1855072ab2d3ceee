"""Framing of ``.tlog`` files: records, CRC checks, resynchronisation, with byte offsets.

A ``.tlog`` is a sequence of records, each an 8-byte big-endian microsecond UNIX timestamp
followed by one raw MAVLink frame:

- MAVLink 1: ``0xFE len seq sys comp msgid payload[len] crc16``      (8 + len bytes)
- MAVLink 2: ``0xFD len incompat compat seq sys comp msgid[3] payload[len] crc16 [signature 13]``
  (12 + len bytes, + 13 when ``incompat & 1``)

The CRC (CRC-16/MCRF4XX over everything after the magic, then the message's ``crc_extra``) is
checked for every frame, not only the ones the replay decodes, so damage anywhere is reported.
This is the offline side of the link layer: ``crc_extra`` comes from pymavlink's dialect.

Damage handling (QUALITY.md R11: every complete message is kept, damage is reported with its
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

import os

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


def _find_valid(buf: bytes, start: int, n: int) -> int | None:
    """Offset of the first record at or after ``start`` whose frame is CRC-valid, or None."""
    s = start + _TS_LEN
    while s < n:
        a = buf.find(b"\xfe", s)
        b = buf.find(b"\xfd", s)
        if a < 0 and b < 0:
            return None
        c = b if a < 0 else a if b < 0 else min(a, b)
        if _check(buf, c - _TS_LEN, n)[0] == _OK:
            return c - _TS_LEN
        s = c + 1
    return None


_DETAIL = {
    _BAD_CRC: "bad CRC",
    _UNKNOWN: "message id unknown to the dialect (CRC not checkable)",
    _BAD_FLAGS: "undefined MAVLink 2 incompat flags",
}
_KIND = {_BAD_CRC: "bad_crc", _UNKNOWN: "unknown_msgid", _BAD_FLAGS: "bad_frame"}


def frame_tlog(buf: bytes) -> tuple[list[Record], list[IntegrityIssue]]:
    """Split a whole ``.tlog`` into CRC-valid records; report everything else with its offset."""
    n = len(buf)
    records: list[Record] = []
    issues: list[IntegrityIssue] = []
    append = records.append
    last_ts: int | None = None
    p = 0
    while p < n:
        status, end, msgid, sysid, compid = _check(buf, p, n)
        if status == _OK:
            append((p, p + _TS_LEN, end, msgid, sysid, compid))
            last_ts = _timestamp_us(buf, p)
            p = end
            continue
        if status in _DETAIL and _plausible_header(buf, end, n, last_ts):
            issues.append(
                IntegrityIssue(
                    _KIND[status], p, end - p, f"{_DETAIL[status]}: msgid {msgid} from {sysid}:{compid}"
                )
            )
            p = end
            continue
        q = _find_valid(buf, p + 1, n)
        if q is None:
            if status == _SHORT:
                need = f"needs {end - p} bytes" if end > n else "header incomplete"
                issues.append(IntegrityIssue("truncated", p, n - p, f"last record cut off ({need})"))
            else:
                issues.append(IntegrityIssue("garbage", p, n - p, "no valid MAVLink record up to the end"))
            break
        issues.append(IntegrityIssue("garbage", p, q - p, f"skipped to the next valid record at {q}"))
        p = q
    return records, issues


def decoder() -> _dialect.MAVLink:
    """A pymavlink decoder (v2 dialect: decodes MAVLink 1 and 2 frames)."""
    mav = _dialect.MAVLink(None)
    mav.robust_parsing = True
    return mav


MAVError = _dialect.MAVError
