"""The log formats the replay reads, and how a file's format is told from its bytes.

Each reader registers a :class:`ReaderSpec`: its name, the suffixes it is usually found under,
a content test on the first bytes of the file, the message names that carry position (for the
"no position" diagnosis) and the function that reads it. The content decides; the suffix only
breaks a tie between weak matches (a damaged start that more than one format could explain).
"""

from __future__ import annotations

import importlib
import io
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from eso_offboard.replay.readers.base import IntegrityIssue, LogData, LogError

HEAD_BYTES = 64 * 1024  # how much of the start of a file the content tests look at

STRONG, WEAK, NO = 2, 1, 0


@dataclass(frozen=True)
class ReaderSpec:
    name: str  # the summary's ``format``
    suffixes: tuple[str, ...]
    magic: bytes  # bytes the format starts with (b"" when it has none: MAVLink tlogs)
    sniff: Callable[[bytes], int]  # STRONG (certain), WEAK (plausible, damaged start) or NO
    position_messages: tuple[str, ...]
    message_names: tuple[str, ...]  # every message / topic the reader decodes
    reader: str  # "module:function", imported when used: (path, sysid) -> LogData
    has_sysid: bool = False

    def read(self, path: Path, sysid: int | None) -> LogData:
        module, func = self.reader.split(":")
        fn = getattr(importlib.import_module(module), func)
        return fn(path, sysid) if self.has_sysid else fn(path)


REGISTRY: dict[str, ReaderSpec] = {}


def register(spec: ReaderSpec) -> None:
    REGISTRY[spec.name] = spec


def position_messages() -> tuple[str, ...]:
    return tuple(m for spec in REGISTRY.values() for m in spec.position_messages)


def _sniff_ulog(head: bytes) -> int:
    return STRONG if head.startswith(b"ULog\x01\x12\x35") else NO


_DF_FMT = b"\xa3\x95\x80"  # a DataFlash log starts with FMT messages (type 0x80)


def _sniff_dataflash(head: bytes) -> int:
    if head.startswith(_DF_FMT):
        return STRONG
    if head.startswith(b"\xa3\x95") or _DF_FMT in head:
        return WEAK
    return NO


def _sniff_tlog(head: bytes) -> int:
    from eso_offboard.replay.readers.tlog_framing import iter_tlog

    issues: list[object] = []
    for rec, _ in iter_tlog(io.BytesIO(head), issues.append, None, chunk=len(head) or 1):
        return STRONG if rec[0] == 0 else WEAK
    return NO


register(ReaderSpec(
    "tlog", (".tlog",), b"", _sniff_tlog, ("LOCAL_POSITION_NED",),
    ("HEARTBEAT", "PARAM_VALUE", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "VFR_HUD",
     "SET_ATTITUDE_TARGET", "ATTITUDE_TARGET", "EXTENDED_SYS_STATE"),
    "eso_offboard.replay.readers.tlog:read_tlog", has_sysid=True,
))  # fmt: skip
register(ReaderSpec(
    "dataflash", (".bin",), b"\xa3\x95", _sniff_dataflash, ("XKF1", "NKF1"),
    ("XKF1", "NKF1", "XKQ", "NKQ", "ATT", "CTUN", "MODE", "ARM", "EV", "PARM", "MSG"),
    "eso_offboard.replay.readers.dataflash:read_dataflash",
))  # fmt: skip
register(ReaderSpec(
    "ulog", (".ulg",), b"ULog\x01\x12\x35", _sniff_ulog, ("vehicle_local_position",),
    ("vehicle_local_position", "vehicle_attitude", "vehicle_thrust_setpoint", "vehicle_attitude_setpoint",
     "vehicle_status", "hover_thrust_estimate", "vehicle_land_detected"),
    "eso_offboard.replay.readers.ulog:read_ulog",
))  # fmt: skip


def _not_a_file(mode: int) -> str:
    """What a path that is not a regular file is, for the message ("" for a regular file)."""
    if stat.S_ISREG(mode):
        return ""
    for test, name in (
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISDIR, "a directory"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _read_head(path: Path) -> bytes:
    """The first :data:`HEAD_BYTES` of ``path``, refusing anything but a regular file before
    reading from it: a FIFO or a device would block or never end. The path is checked before it
    is opened, and the open file again (opened non-blocking, so a FIFO put in its place between
    the two does not block either)."""
    try:
        kind = _not_a_file(os.stat(path).st_mode)
    except OSError as exc:
        raise LogError(f"{path}: cannot open ({exc.strerror})") from exc
    if kind:
        raise LogError(f"{path}: {kind}, not a log file; give the replay a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise LogError(f"{path}: cannot open ({exc.strerror})") from exc
    with os.fdopen(fd, "rb") as f:
        kind = _not_a_file(os.fstat(f.fileno()).st_mode)
        if kind:
            raise LogError(f"{path}: {kind}, not a log file; give the replay a regular file")
        try:
            return f.read(HEAD_BYTES)
        except OSError as exc:
            raise LogError(f"{path}: cannot read ({exc.strerror})") from exc


def detect(path: str | Path) -> ReaderSpec:
    """The reader for ``path``, from its content (the suffix breaks ties between weak matches).
    Only a regular file is read (:func:`_read_head`)."""
    path = Path(path)
    head = _read_head(path)
    if not head:
        raise LogError(f"{path}: empty file")
    scores = [(spec.sniff(head), spec) for spec in REGISTRY.values()]
    strong = [spec for score, spec in scores if score == STRONG]
    if strong:
        return strong[0]
    weak = [spec for score, spec in scores if score == WEAK]
    suffix = path.suffix.lower()
    for spec in weak:
        if suffix in spec.suffixes:
            return spec
    if weak:
        return weak[0]
    size = path.stat().st_size
    raise LogError(
        f"{path}: no MAVLink tlog, DataFlash or ULog content in its first {len(head)} bytes "
        f"(starts {head[:8]!r}); not a log, or damaged beyond recognition",
        IntegrityIssue("garbage", 0, size, f"no log framing in the first {len(head)} bytes"),
    )
