"""ArduPilot DataFlash ``.bin`` reader: two streaming passes through a bounded window.

Samples (times are ``TimeUS`` since boot, converted to ``time_boot_ms``):

- ``XKF1`` (EKF3; ``NKF1`` for EKF2 logs) ``PN PE PD VN VE VD`` of one EKF core (``C``, default
  the lowest core in the log) -> :class:`PositionSample`;
- ``XKQ`` of the same core (``Q1..Q4``), else ``ATT`` ``Roll Pitch Yaw`` (degrees) ->
  :class:`AttitudeSample`;
- ``CTUN.ThO`` (throttle output to the motors, 0..1) -> :class:`ThrustSample`;
- ``MODE.Mode`` and the armed state (``ARM.ArmState``, ``EV`` 10/11, the ``MSG`` texts
  "Arming motors" / "Disarming motors": logs usually start at arming with only that text)
  -> :class:`ModeSample`; its ``system_status`` is what ArduCopter's HEARTBEAT would carry from
  the landed flag, whose changes are the ``EV`` events 18 ``LAND_COMPLETE`` and 28
  ``NOT_LANDED`` (``libraries/AP_Logger/AP_Logger.h`` ``LogEvent``): ``MAV_STATE_STANDBY``
  landed, ``MAV_STATE_ACTIVE`` not (``GCS_MAVLink_Copter.cpp`` ``vehicle_system_status``), 0
  before the first such event;
- ``PARM`` for the parameters the replay uses (hover throttle ``MOT_THST_HOVER``, ...).

The framing, the FMT table and the damage reports are :mod:`.dataflash_framing`'s. The first
pass counts every record, reports the damage with its byte offsets, reads the EKF cores
(``C`` of the position and quaternion messages), PARM and MSG; the samples are a second pass,
decoding the sample messages as the replay consumes them. Memory is the window and the FMT
table, whatever the file's size. DataFlash has no system ids: ``--sysid`` does not apply.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from eso_offboard.autopilot.ardupilot import FIRMWARE_NAMES
from eso_offboard.core.attitude import normalized, quat_from_euler
from eso_offboard.replay.readers.base import (
    AUTOPILOT_ARDUPILOT,
    IntegrityIssue,
    LogData,
    LogError,
    LogInfo,
    Sample,
)
from eso_offboard.replay.readers.dataflash_framing import DataFlashFraming
from eso_offboard.replay.readers.registry import REGISTRY
from eso_offboard.replay.readers.tlog import PARAMS_OF_INTEREST
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample

_TYPES = list(REGISTRY["dataflash"].message_names)  # the messages this reader registered
_CORE_TYPES = ("XKF1", "NKF1", "XKQ", "NKQ")  # messages with an EKF core column ``C``
_FIRST_PASS = frozenset((*_CORE_TYPES, "PARM", "MSG"))
_SECOND_PASS = frozenset(t for t in _TYPES if t != "PARM")
_EV_ARMED, _EV_DISARMED = 10, 11
# LogEvent LAND_COMPLETE / NOT_LANDED -> the HEARTBEAT system_status (module docstring)
_EV_LANDED = {18: 3, 28: 4}
# ArduPilot logs usually start at arming with only this text (no ARM message) to say so
_ARM_TEXT = {"Arming motors": True, "Disarming motors": False}


def _int(v: object) -> int:
    try:
        return int(v)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return -1


class _State:
    """Turns decoded DataFlash messages (field name -> value) into samples, one at a time."""

    def __init__(self, pos_type: str, q_type: str, core: int, use_q: bool) -> None:
        self.pos_type, self.q_type, self.core, self.use_q = pos_type, q_type, core, use_q
        self.out: list[Sample] = []
        self.params: dict[str, float] = {}
        self.mode: int | None = None
        self.armed = False
        self.status = 0  # HEARTBEAT system_status from the landed flag (module docstring)

    def take(self, name: str, m: dict[str, Any], info: LogInfo) -> None:
        t = int(m["TimeUS"]) // 1000 if "TimeUS" in m else -1
        out = self.out
        if name == self.pos_type and _int(m.get("C", 0)) == self.core:
            out.append(PositionSample(t, (m["PN"], m["PE"], m["PD"]), (m["VN"], m["VE"], m["VD"])))
        elif name == self.q_type and self.use_q and _int(m.get("C", 0)) == self.core:
            q = normalized((m["Q1"], m["Q2"], m["Q3"], m["Q4"]))
            if q is not None:
                out.append(AttitudeSample(t, q))
        elif name == "ATT" and not self.use_q:
            r, p, y = (math.radians(v) for v in (m["Roll"], m["Pitch"], m["Yaw"]))
            if all(math.isfinite(v) for v in (r, p, y)):
                out.append(AttitudeSample(t, quat_from_euler(r, p, y)))
        elif name == "CTUN":
            out.append(ThrustSample(t, float(m["ThO"]), None))
        elif name in ("MODE", "ARM", "EV") or (name == "MSG" and str(m["Message"]) in _ARM_TEXT):
            if name == "MODE":
                self.mode = int(m["Mode"])
            elif name == "ARM":
                self.armed = bool(m["ArmState"])
            elif name == "EV":
                ev = int(m["Id"])
                if ev in _EV_LANDED:
                    self.status = _EV_LANDED[ev]
                elif ev in (_EV_ARMED, _EV_DISARMED):
                    self.armed = ev == _EV_ARMED
                else:
                    return
            else:
                self.armed = _ARM_TEXT[str(m["Message"])]
            if self.mode is not None:
                base = 1 | (128 if self.armed else 0)
                out.append(ModeSample(t, AUTOPILOT_ARDUPILOT, base, self.mode, self.status))
        elif name == "PARM" and m["Name"] in PARAMS_OF_INTEREST:
            self.params[m["Name"]] = float(m["Value"])
        elif name == "MSG" and not info.vehicle_name:
            for key, vname, vtype in FIRMWARE_NAMES:
                if key in str(m["Message"]):
                    info.vehicle_name, info.vehicle_type = vname, vtype


def read_dataflash(path: str | Path, ekf_core: int | None = None) -> LogData:
    """Read an ArduPilot ``.bin`` log (see the module docstring)."""
    path = Path(path)
    info = LogInfo(path=str(path), format="dataflash")
    framing = DataFlashFraming()
    cores: dict[str, set[int]] = {t: set() for t in _CORE_TYPES}
    pre = _State("", "", 0, False)  # PARM and MSG only: the parameters and the vehicle's name
    try:
        info.size_bytes = path.stat().st_size
        with path.open("rb") as f:
            for _, fmt, buf, at in framing.records(f, _FIRST_PASS, info.add_issue):
                if fmt.name in cores:
                    ofs = fmt.column_offset("C")
                    cores[fmt.name].add(buf[at + ofs] if ofs is not None else 0)
                    continue
                try:
                    pre.take(fmt.name, fmt.decode(buf, at), info)
                except (TypeError, ValueError, KeyError):  # MSG is decoded again (and counted) later
                    if fmt.name == "PARM":
                        info.rejected["undecodable_PARM"] += 1
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror})") from exc
    counts = framing.counts_by_name()
    info.messages = sum(counts.values())
    if not info.messages:
        info.issues.clear()
        info.issue_counts.clear()
        info.add_issue(IntegrityIssue("garbage", 0, info.size_bytes, "no DataFlash message in the file"))
    info.autopilot = AUTOPILOT_ARDUPILOT
    info.source_reason = "DataFlash log (one vehicle, no system ids)"
    info.message_counts = Counter({k: counts[k] for k in _TYPES if counts[k]})
    for error, n in sorted(framing.format_errors.items()):
        info.notes.append(f"{n} FMT record(s) not decodable: {error}")
    pos_type = "XKF1" if counts["XKF1"] else "NKF1"
    q_type = "XKQ" if pos_type == "XKF1" else "NKQ"
    core = ekf_core if ekf_core is not None else (min(cores[pos_type]) if cores[pos_type] else 0)
    use_q = core in cores[q_type]
    if counts[pos_type]:
        info.notes.append(f"position from {pos_type} core {core} (cores in log: {sorted(cores[pos_type])})")
    state = _State(pos_type, q_type, core, use_q)
    info.params = state.params = pre.params
    if not info.vehicle_name:
        info.vehicle_name = "copter"
        info.notes.append("vehicle type not named in the log (MSG): mode names as ArduCopter")
    if counts["CTUN"]:
        info.thrust_source, info.thrust_meaning = "CTUN.ThO (motor throttle)", "normalized"
    expected = sum(counts[k] for k in _TYPES)
    return LogData(info, _samples(path, state, info), expected)


def _samples(path: Path, state: _State, info: LogInfo) -> Iterator[Sample]:
    """The second pass: the sample messages decoded as they are consumed (damage was reported
    by the first pass)."""
    out = state.out
    with path.open("rb") as f:
        for _, fmt, buf, at in DataFlashFraming().records(f, _SECOND_PASS, lambda issue: None):
            name = fmt.name
            try:
                m = fmt.decode(buf, at)
                if name == "MSG" and str(m["Message"]) not in _ARM_TEXT:
                    continue  # read by the first pass
                state.take(name, m, info)
            except (TypeError, ValueError, KeyError):  # a message damaged past use
                info.rejected[f"undecodable_{name}"] += 1
            if out:
                yield from out
                out.clear()
