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

DFReader skips damaged bytes itself (and says so on stderr); the count of messages it returned
is in :class:`LogInfo`. DataFlash has no system ids: ``--sysid`` does not apply.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # before the first pymavlink import

import math  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from pymavlink import DFReader  # noqa: E402

from eso_offboard.core.attitude import normalized, quat_from_euler  # noqa: E402
from eso_offboard.replay.readers.base import AUTOPILOT_ARDUPILOT, LogData, LogError, LogInfo, Sample  # noqa: E402
from eso_offboard.replay.readers.tlog import PARAMS_OF_INTEREST  # noqa: E402
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample  # noqa: E402

_TYPES = ["XKF1", "NKF1", "XKQ", "NKQ", "ATT", "CTUN", "MODE", "ARM", "EV", "PARM", "MSG"]
_EV_ARMED, _EV_DISARMED = 10, 11
# ArduPilot logs usually start at arming with only this text (no ARM message) to say so
_ARM_TEXT = {"Arming motors": True, "Disarming motors": False}
_VEHICLES = (
    ("ArduSub", "sub", 12),
    ("ArduPlane", "plane", 1),
    ("Rover", "rover", 10),
    ("ArduCopter", "copter", 2),
)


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
            for key, vname, vtype in _VEHICLES:
                if key in str(m.Message):
                    info.vehicle_name, info.vehicle_type = vname, vtype


def read_dataflash(path: str | Path, ekf_core: int | None = None) -> LogData:
    """Read an ArduPilot ``.bin`` log (see the module docstring)."""
    path = Path(path)
    try:
        reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    except Exception as exc:  # DFReader raises whatever its parser hits on a non-DataFlash file
        raise LogError(f"{path}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from exc
    info = LogInfo(path=str(path), format="dataflash", size_bytes=path.stat().st_size)
    info.autopilot = AUTOPILOT_ARDUPILOT
    info.source_reason = "DataFlash log (one vehicle, no system ids)"
    rows: list[tuple[str, object]] = []
    counts: Counter[str] = Counter()
    cores: set[int] = set()
    while True:
        try:
            m = reader.recv_match(type=_TYPES)
        except Exception as exc:  # DFReader gives up on some damage (no CRC in DataFlash)
            done = sum(counts.values())
            info.notes.append(f"DFReader stopped after {done} messages: {type(exc).__name__}: {exc}")
            break
        if m is None:
            break
        name = m.get_type()
        counts[name] += 1
        rows.append((name, m))
        if name in ("XKF1", "NKF1"):
            cores.add(_int(getattr(m, "C", 0)))
    reader.filehandle.close()
    info.messages = sum(counts.values())
    info.message_counts = counts
    pos_type = "XKF1" if counts["XKF1"] else "NKF1"
    q_type = "XKQ" if pos_type == "XKF1" else "NKQ"
    core = ekf_core if ekf_core is not None else (min(cores) if cores else 0)
    use_q = any(n == q_type and _int(getattr(m, "C", 0)) == core for n, m in rows)
    if counts[pos_type]:
        info.notes.append(f"position from {pos_type} core {core} (cores in log: {sorted(cores)})")

    state = _State(pos_type, q_type, core, use_q)
    for name, m in rows:
        try:
            state.take(name, m, info)
        except (AttributeError, TypeError, ValueError, KeyError):  # a message damaged past use
            info.rejected[f"undecodable_{name}"] += 1
    out, params = state.out, state.params
    if not info.vehicle_name:
        info.vehicle_name = "copter"
        info.notes.append("vehicle type not named in the log (MSG): mode names as ArduCopter")
    info.params = params
    if counts["CTUN"]:
        info.thrust_source, info.thrust_meaning = "CTUN.ThO (motor throttle)", "normalized"
    return LogData(info, out)
