"""Log readers: ``.tlog`` (MAVLink), ArduPilot ``.bin`` (DataFlash), PX4 ``.ulg`` (ULog).

Each returns :class:`~eso_offboard.replay.readers.base.LogData`: the samples the live link would
have yielded, in log order, and a :class:`~eso_offboard.replay.readers.base.LogInfo` with what
was found and what was damaged. The tlog and DataFlash readers are the offline side of the link
layer and the only modules outside ``eso_offboard/link`` that import pymavlink.
"""

from __future__ import annotations

from pathlib import Path

from eso_offboard.replay.readers.base import IntegrityIssue, LogData, LogError, LogInfo, Sample

__all__ = ["IntegrityIssue", "LogData", "LogError", "LogInfo", "Sample", "detect_format", "read_log"]

_ULOG_MAGIC = b"ULog\x01\x12\x35"
_DATAFLASH_MAGIC = b"\xa3\x95"


def detect_format(path: str | Path) -> str:
    """``tlog``, ``dataflash`` or ``ulog``: from the magic bytes, else from the suffix."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            head = f.read(8)
    except OSError as exc:
        raise LogError(f"{path}: cannot open ({exc.strerror})") from exc
    if not head:
        raise LogError(f"{path}: empty file")
    if head.startswith(_ULOG_MAGIC):
        return "ulog"
    if head.startswith(_DATAFLASH_MAGIC):
        return "dataflash"
    by_suffix = {".tlog": "tlog", ".ulg": "ulog", ".bin": "dataflash"}.get(path.suffix.lower())
    if by_suffix is not None:
        return by_suffix
    if len(head) < 8 or head[0] == 0:  # a tlog starts with a big-endian timestamp
        return "tlog"
    raise LogError(f"{path}: not a .tlog, DataFlash .bin or .ulg file (unrecognised first bytes {head!r})")


def read_log(path: str | Path, sysid: int | None = None) -> LogData:
    """Read any supported log. ``sysid`` selects the vehicle in a tlog (ignored elsewhere)."""
    fmt = detect_format(path)
    if fmt == "tlog":
        from eso_offboard.replay.readers.tlog import read_tlog

        return read_tlog(path, sysid)
    if fmt == "ulog":
        from eso_offboard.replay.readers.ulog import read_ulog

        data = read_ulog(path)
    else:
        from eso_offboard.replay.readers.dataflash import read_dataflash

        data = read_dataflash(path)
    if sysid is not None:
        data.info.notes.append(f"--sysid {sysid} ignored: a {fmt} log holds one vehicle")
    return data
