"""Log readers: ``.tlog`` (MAVLink), ArduPilot ``.bin`` (DataFlash), PX4 ``.ulg`` (ULog).

Each returns :class:`~eso_offboard.replay.readers.base.LogData`: the samples the live link would
have yielded, in log order (streamed where the format's library allows), and a
:class:`~eso_offboard.replay.readers.base.LogInfo` with what was found and what was damaged. The
format is told from the content (:mod:`.registry`). The tlog reader (its framing) is the offline side of
the link layer and the only module outside ``eso_offboard/link`` that imports pymavlink (for its
dialect); the DataFlash framing is the project's own (``struct``).
"""

from __future__ import annotations

from pathlib import Path

from eso_offboard.replay.readers.base import IntegrityIssue, LogData, LogError, LogInfo, Sample
from eso_offboard.replay.readers.registry import REGISTRY, ReaderSpec, detect

__all__ = ["REGISTRY", "IntegrityIssue", "LogData", "LogError", "LogInfo", "ReaderSpec", "Sample", "detect",
           "detect_format", "read_log"]  # fmt: skip


def detect_format(path: str | Path) -> str:
    """``tlog``, ``dataflash`` or ``ulog``, from the file's content."""
    return detect(path).name


def read_log(path: str | Path, sysid: int | None = None) -> LogData:
    """Read any supported log. ``sysid`` selects the vehicle in a tlog (ignored elsewhere)."""
    spec = detect(path)
    data = spec.read(Path(path), sysid)
    if sysid is not None and not spec.has_sysid:
        data.info.notes.append(f"--sysid {sysid} ignored: a {spec.name} log holds one vehicle")
    return data
