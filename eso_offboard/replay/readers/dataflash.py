"""ArduPilot DataFlash ``.bin`` reader (pymavlink ``DFReader``): the offline side of the link layer.

Samples (times are ``TimeUS`` since boot, converted to ``time_boot_ms``):

- ``XKF1`` (EKF3; ``NKF1`` for EKF2 logs) ``PN PE PD VN VE VD`` of one EKF core (``C``, default
  the lowest core in the log) -> :class:`PositionSample`;
- ``XKQ`` of the same core (``Q1..Q4``), else ``ATT`` ``Roll Pitch Yaw`` (degrees) ->
  :class:`AttitudeSample`;
- ``CTUN.ThO`` (throttle output to the motors, 0..1) -> :class:`ThrustSample`;
- ``MODE.Mode`` and the armed state (``ARM.ArmState``, ``EV`` 10/11, the ``MSG`` texts
  "Arming motors" / "Disarming motors": logs usually start at arming with only that text)
  -> :class:`ModeSample`;
- ``PARM`` for the parameters the replay uses (hover throttle ``MOT_THST_HOVER``, ...).

DFReader skips damaged bytes itself and prints a line for each; those lines are caught and
become ``garbage`` damage entries with their offsets (the rest is counted in the notes), so
nothing reaches the terminal. DataFlash has no system ids: ``--sysid`` does not apply.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # before the first pymavlink import

import contextlib  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
import struct  # noqa: E402
import sys  # noqa: E402
from collections import Counter  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from pymavlink import DFReader  # noqa: E402

from eso_offboard.autopilot.ardupilot import FIRMWARE_NAMES  # noqa: E402
from eso_offboard.core.attitude import normalized, quat_from_euler  # noqa: E402
from eso_offboard.replay.readers.base import (  # noqa: E402
    AUTOPILOT_ARDUPILOT,
    IntegrityIssue,
    LogData,
    LogError,
    LogInfo,
    Sample,
)
from eso_offboard.replay.readers.registry import REGISTRY  # noqa: E402
from eso_offboard.replay.readers.tlog import PARAMS_OF_INTEREST  # noqa: E402
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample  # noqa: E402

_TYPES = list(REGISTRY["dataflash"].message_names)  # the messages this reader registered
_EV_ARMED, _EV_DISARMED = 10, 11
# ArduPilot logs usually start at arming with only this text (no ARM message) to say so
_ARM_TEXT = {"Arming motors": True, "Disarming motors": False}


def _int(v: object) -> int:
    try:
        return int(v)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return -1


class _State:
    """Turns DataFlash messages into samples, one at a time."""

    def __init__(self, pos_type: str, q_type: str, core: int, use_q: bool) -> None:
        self.pos_type, self.q_type, self.core, self.use_q = pos_type, q_type, core, use_q
        self.out: list[Sample] = []
        self.params: dict[str, float] = {}
        self.mode: int | None = None
        self.armed = False

    def take(self, name: str, m: Any, info: LogInfo) -> None:
        t = int(m.TimeUS) // 1000 if hasattr(m, "TimeUS") else -1
        out = self.out
        if name == self.pos_type and _int(getattr(m, "C", 0)) == self.core:
            out.append(PositionSample(t, (m.PN, m.PE, m.PD), (m.VN, m.VE, m.VD)))
        elif name == self.q_type and self.use_q and _int(getattr(m, "C", 0)) == self.core:
            q = normalized((m.Q1, m.Q2, m.Q3, m.Q4))
            if q is not None:
                out.append(AttitudeSample(t, q))
        elif name == "ATT" and not self.use_q:
            r, p, y = (math.radians(v) for v in (m.Roll, m.Pitch, m.Yaw))
            if all(math.isfinite(v) for v in (r, p, y)):
                out.append(AttitudeSample(t, quat_from_euler(r, p, y)))
        elif name == "CTUN":
            out.append(ThrustSample(t, float(m.ThO), None))
        elif name in ("MODE", "ARM", "EV") or (name == "MSG" and str(m.Message) in _ARM_TEXT):
            if name == "MODE":
                self.mode = int(m.Mode)
            elif name == "ARM":
                self.armed = bool(m.ArmState)
            elif name == "EV":
                if int(m.Id) not in (_EV_ARMED, _EV_DISARMED):
                    return
                self.armed = int(m.Id) == _EV_ARMED
            else:
                self.armed = _ARM_TEXT[str(m.Message)]
            if self.mode is not None:
                base = 1 | (128 if self.armed else 0)
                out.append(ModeSample(t, AUTOPILOT_ARDUPILOT, base, self.mode, 0))
        elif name == "PARM" and m.Name in PARAMS_OF_INTEREST:
            self.params[m.Name] = float(m.Value)
        elif name == "MSG" and not info.vehicle_name:
            for key, vname, vtype in FIRMWARE_NAMES:
                if key in str(m.Message):
                    info.vehicle_name, info.vehicle_type = vname, vtype


class _Noise(io.TextIOBase):
    """Stands in for stdout/stderr while DFReader runs: its per-byte complaints become damage
    entries ("Skipped N bad bytes in log at offset O") or counted notes, never terminal lines."""

    def __init__(self, info: LogInfo) -> None:
        self.info = info
        self.other: Counter[str] = Counter()
        self.first: dict[str, str] = {}
        self._part = ""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        lines = (self._part + text).split("\n")
        self._part = lines.pop()
        for line in lines:
            self._line(line.strip())
        return len(text)

    def _line(self, line: str) -> None:
        if not line:
            return
        kind = re.sub(r"0x[0-9a-f]+|\d+|\(.*\)", "N", line)[:80]
        self.other[kind] += 1
        self.first.setdefault(kind, line[:200])

    def notes(self) -> list[str]:
        return [f"DFReader said {n} x like {self.first[k]!r}" for k, n in sorted(self.other.items())]


@contextlib.contextmanager
def _no_fd2() -> Iterator[None]:
    """File descriptor 2 to /dev/null for the duration: DFReader's compiled indexer prints a
    line per damaged byte with C ``fprintf``, past Python's ``sys.stderr``. The damage is
    recovered from the index instead (:func:`_index_damage`)."""
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def _index_damage(reader: Any, info: LogInfo) -> None:
    """Bytes DFReader's index skipped (between the end of one message and the start of the
    next, and after the last) as ``garbage`` (``truncated`` for a short tail) with offsets.

    The index is packed into one sorted array of ``offset << 8 | length`` (8 bytes a message)
    and compared a slice at a time."""
    n = sum(len(o) for o in reader.offsets)
    if not n:
        info.add_issue(IntegrityIssue("garbage", 0, reader.data_len, "no DataFlash message in the file"))
        return
    key = np.empty(n, dtype=np.uint64)
    at = 0
    for type_id, offs in enumerate(reader.offsets):
        if len(offs):
            fmt = reader.formats.get(type_id)
            key[at : at + len(offs)] = (np.asarray(offs, dtype=np.uint64) << 8) | (fmt.len if fmt else 0)
            at += len(offs)
    key.sort()
    prev_end = 0
    step = 1 << 18
    for lo in range(0, n, step):
        k = key[lo : lo + step]
        start = (k >> 8).astype(np.int64)
        end = start + (k & 0xFF).astype(np.int64)
        before = np.concatenate(([prev_end], end[:-1]))
        for i in np.flatnonzero(start > before).tolist():
            _gap(info, int(before[i]), int(start[i]), reader.data_len)
        prev_end = int(end[-1])
    _gap(info, prev_end, reader.data_len, reader.data_len)


def _gap(info: LogInfo, a: int, b: int, size: int) -> None:
    if b <= a:
        return
    tail = b == size
    kind = "truncated" if tail and b - a < 528 else "garbage"
    what = "skipped to the next message"
    if tail:
        what = "a cut-off or padded last block" if kind == "truncated" else "none from here to the end"
    info.add_issue(IntegrityIssue(kind, a, b - a, f"{b - a} bytes without a DataFlash message: {what}"))


class _Quiet:
    """Route stdout/stderr to ``noise`` for the duration (DFReader prints its damage)."""

    __slots__ = ("noise", "saved")

    def __init__(self, noise: _Noise) -> None:
        self.noise = noise
        self.saved: tuple[Any, Any] = (None, None)

    def __enter__(self) -> None:
        self.saved = (sys.stdout, sys.stderr)
        sys.stdout = sys.stderr = self.noise

    def __exit__(self, *exc: object) -> None:
        sys.stdout, sys.stderr = self.saved


def _column_offset(reader: Any, type_id: int, column: str) -> int | None:
    """Byte offset of ``column`` in messages of ``type_id`` (from the header), or None."""
    fmt = reader.formats.get(type_id)
    if fmt is None or column not in fmt.columns:
        return None
    ofs = 3
    for c, name in zip(fmt.format, fmt.columns, strict=False):
        if name == column:
            return ofs
        ofs += struct.calcsize("<" + DFReader.FORMAT_TO_STRUCT[c][0])
    return None


def _instances(reader: Any, name: str) -> list[int]:
    """Every message ``name``'s ``C`` (EKF core) byte, read from the index (no decoding)."""
    type_id = reader.name_to_id.get(name)
    if type_id is None:
        return []
    ofs = _column_offset(reader, type_id, "C")
    offsets = reader.offsets[type_id]
    if ofs is None:
        return [0] * len(offsets)
    data = reader.data_map
    end = reader.data_len
    return [data[o + ofs] for o in offsets if o + ofs < end]


def read_dataflash(path: str | Path, ekf_core: int | None = None) -> LogData:
    """Read an ArduPilot ``.bin`` log (see the module docstring).

    DFReader maps the file and indexes every message's offset (its memory, about 36 bytes a
    message, and the mapped pages are its own); the first pass reads the EKF cores from that
    index and decodes only PARM and MSG; the samples are a generator decoding the rest as the
    replay consumes them.
    """
    path = Path(path)
    info = LogInfo(path=str(path), format="dataflash")
    noise = _Noise(info)
    try:
        info.size_bytes = path.stat().st_size
        with _Quiet(noise), _no_fd2():
            reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    except Exception as exc:  # DFReader raises whatever its parser hits on a non-DataFlash file
        raise LogError(f"{path}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from exc
    _index_damage(reader, info)
    info.autopilot = AUTOPILOT_ARDUPILOT
    info.source_reason = "DataFlash log (one vehicle, no system ids)"
    counts = Counter(
        {reader.id_to_name[i]: n for i, n in enumerate(reader.counts) if n and i in reader.id_to_name}
    )
    info.message_counts = Counter({k: counts[k] for k in _TYPES if counts[k]})
    info.messages = sum(counts.values())
    pos_type = "XKF1" if counts["XKF1"] else "NKF1"
    q_type = "XKQ" if pos_type == "XKF1" else "NKQ"
    cores = set(_instances(reader, pos_type))
    core = ekf_core if ekf_core is not None else (min(cores) if cores else 0)
    use_q = core in set(_instances(reader, q_type))
    if counts[pos_type]:
        info.notes.append(f"position from {pos_type} core {core} (cores in log: {sorted(cores)})")
    state = _State(pos_type, q_type, core, use_q)
    _scan(reader, noise, ["PARM", "MSG"], lambda name, m: state.take(name, m, info), info)
    info.params = state.params
    state.mode, state.armed = None, False  # the first pass saw only PARM and MSG
    state.out.clear()
    if not info.vehicle_name:
        info.vehicle_name = "copter"
        info.notes.append("vehicle type not named in the log (MSG): mode names as ArduCopter")
    if counts["CTUN"]:
        info.thrust_source, info.thrust_meaning = "CTUN.ThO (motor throttle)", "normalized"
    expected = sum(counts[k] for k in _TYPES)
    return LogData(info, _samples(reader, noise, state, info), expected)


def _scan(reader: Any, noise: _Noise, types: list[str], take: Any, info: LogInfo) -> None:
    """Decode every message of ``types`` (first pass), then rewind."""
    while True:
        try:
            with _Quiet(noise):
                m = reader.recv_match(type=types, strict=True)
        except Exception:  # DFReader gives up on some damage; the second pass says so
            break
        if m is None:
            break
        try:
            take(m.get_type(), m)
        except (AttributeError, TypeError, ValueError, KeyError):
            pass  # counted by the second pass
    reader.rewind()


def _samples(reader: Any, noise: _Noise, state: _State, info: LogInfo) -> Iterator[Sample]:
    done = 0
    out = state.out
    try:
        while True:
            try:
                with _Quiet(noise):
                    m = reader.recv_match(type=_TYPES, strict=True)
            except Exception as exc:  # DFReader gives up on some damage (no CRC in DataFlash)
                info.notes.append(f"DFReader stopped after {done} messages: {type(exc).__name__}: {exc}")
                break
            if m is None:
                break
            done += 1
            name = m.get_type()
            if name == "PARM" or (name == "MSG" and str(m.Message) not in _ARM_TEXT):
                continue  # read by the first pass
            try:
                state.take(name, m, info)
            except (AttributeError, TypeError, ValueError, KeyError):  # a message damaged past use
                info.rejected[f"undecodable_{name}"] += 1
            if out:
                yield from out
                out.clear()
    finally:
        reader.filehandle.close()
        with contextlib.suppress(Exception):  # the mapping and the index: the bulk of DFReader
            reader.data_map.close()
        reader.offsets = reader.indexes = None
        info.notes.extend(noise.notes())
