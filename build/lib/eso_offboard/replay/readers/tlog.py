"""``.tlog`` reader: MAVLink telemetry logs to the samples the live link yields.

This is the offline side of the link layer: frames come from :mod:`.tlog_framing` (our own
framing, for byte offsets and speed) and are decoded by pymavlink's decoder, but only the
message types the replay uses are decoded (the others are CRC-checked and counted).

Samples, all from the autopilot's system/component (see :func:`choose_source`):

- ``LOCAL_POSITION_NED`` -> :class:`PositionSample`;
- ``ATTITUDE_QUATERNION`` (preferred) or ``ATTITUDE`` -> :class:`AttitudeSample`;
- thrust, the first of: ``ATTITUDE_TARGET`` from the autopilot, ``SET_ATTITUDE_TARGET`` addressed
  to it, ``VFR_HUD.throttle`` (ArduPilot multirotors only: the motor throttle in percent) ->
  :class:`ThrustSample`. ArduPilot attitude targets count as thrust only when the log's
  ``GUID_OPTIONS`` has bit 3 (else ``thrust`` is a climb-rate demand);
- ``HEARTBEAT`` -> :class:`ModeSample` (on change).

Messages without ``time_boot_ms`` (HEARTBEAT, VFR_HUD) and messages from other systems
(SET_ATTITUDE_TARGET) are keyed by the last ``time_boot_ms`` seen from the autopilot.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

from eso_offboard.core.attitude import normalized, quat_from_euler
from eso_offboard.replay.readers.base import (
    AUTOPILOT_ARDUPILOT,
    AUTOPILOT_PX4,
    IntegrityIssue,
    LogData,
    LogInfo,
    Sample,
)
from eso_offboard.replay.readers.tlog_framing import MSG_NAMES, MAVError, Record, decoder, frame_tlog
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample

# message ids decoded by the replay
HEARTBEAT, PARAM_VALUE, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED = 0, 22, 30, 31, 32
VFR_HUD, SET_ATTITUDE_TARGET, ATTITUDE_TARGET = 74, 82, 83
_DECODED = frozenset(
    (HEARTBEAT, PARAM_VALUE, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, VFR_HUD,
     SET_ATTITUDE_TARGET, ATTITUDE_TARGET)
)  # fmt: skip

# parameters the replay uses, where a log carries them (PARAM_VALUE)
PARAMS_OF_INTEREST = frozenset(
    ("MPC_THR_HOVER", "THR_MDL_FAC", "MOT_THST_HOVER", "ATC_ANGLE_BOOST", "GUID_OPTIONS", "THR_MID")
)

MAV_AUTOPILOT_INVALID = 8
# MAV_TYPE values that are not a vehicle: GCS, gimbal, ADSB, camera, onboard computer, ...
_NOT_A_VEHICLE = frozenset((6, 18, 26, 27, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43))
_MULTIROTOR = frozenset((2, 3, 4, 13, 14, 15, 29))
IGNORE_THRUST = 64  # (SET_)ATTITUDE_TARGET type_mask bit


def vehicle_name(autopilot: int | None, mav_type: int | None) -> str:
    """The mode-name table to use: ``px4``, ``copter``, ``sub``, ``plane``, ``rover`` or ``""``."""
    if autopilot == AUTOPILOT_PX4:
        return "px4"
    if autopilot == AUTOPILOT_ARDUPILOT:
        if mav_type == 12:
            return "sub"
        if mav_type in (1, 19, 20, 21, 22, 23, 24, 25):
            return "plane"
        if mav_type in (10, 11):
            return "rover"
        return "copter"
    return ""


def choose_source(
    heartbeats: dict[tuple[int, int], tuple[int, int]],
    counts: Counter[tuple[int, int]],
    position_counts: Counter[tuple[int, int]],
    sysid: int | None,
) -> tuple[tuple[int, int] | None, str]:
    """Pick the autopilot's (sysid, compid) and say why.

    Candidates are sources whose HEARTBEAT names a real autopilot (``autopilot`` not INVALID)
    and a vehicle ``type`` (not GCS, camera, gimbal, onboard computer, ...); among them compid 1
    wins, then the most messages. ``sysid`` restricts the choice to that system. Without any such
    heartbeat the source sending the most ``LOCAL_POSITION_NED`` is taken (and the reason says so).
    """
    cands = [
        s
        for s, (autopilot, mav_type) in heartbeats.items()
        if autopilot != MAV_AUTOPILOT_INVALID and mav_type not in _NOT_A_VEHICLE
    ]
    if sysid is not None:
        cands = [s for s in cands if s[0] == sysid]
    if cands:
        best = max(cands, key=lambda s: (s[1] == 1, counts[s], -s[0], -s[1]))
        why = "--sysid" if sysid is not None else "autopilot heartbeat"
        return (
            best,
            f"{why}: {best[0]}:{best[1]} (autopilot {heartbeats[best][0]}, type {heartbeats[best][1]})",
        )
    pos = {s: c for s, c in position_counts.items() if sysid is None or s[0] == sysid}
    if pos:
        best = max(pos, key=lambda s: (pos[s], -s[0], -s[1]))
        return best, f"no autopilot heartbeat; the source with most LOCAL_POSITION_NED: {best[0]}:{best[1]}"
    others = [s for s in counts if sysid is None or s[0] == sysid]
    if others:
        best = max(others, key=lambda s: (counts[s], -s[0], -s[1]))
        return best, f"no autopilot heartbeat and no position; the busiest source: {best[0]}:{best[1]}"
    return None, "no messages" + (f" from system {sysid}" if sysid is not None else "")


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00")


def read_tlog(path: str | Path, sysid: int | None = None) -> LogData:
    """Read a ``.tlog`` file completely (see the module docstring)."""
    path = Path(path)
    buf = path.read_bytes()
    records, issues = frame_tlog(buf)
    info = LogInfo(path=str(path), format="tlog", size_bytes=len(buf), messages=len(records))
    for issue in issues:
        info.add_issue(issue)

    mav = decoder()
    counts: Counter[tuple[int, int]] = Counter()
    types_by_source: dict[tuple[int, int], Counter[int]] = {}
    heartbeats: dict[tuple[int, int], tuple[int, int]] = {}
    position_counts: Counter[tuple[int, int]] = Counter()
    decoded: list[tuple[Record, Any]] = []
    for rec in records:
        offset, fs, fe, msgid, sysid_, compid = rec
        src = (sysid_, compid)
        counts[src] += 1
        types_by_source.setdefault(src, Counter())[msgid] += 1
        if msgid not in _DECODED:
            continue
        try:
            msg = mav.decode(bytearray(buf[fs:fe]))
        except MAVError as exc:  # CRC-valid but undecodable (e.g. wrong length for the type)
            info.add_issue(IntegrityIssue("bad_frame", offset, fe - offset, f"msgid {msgid}: {exc.message}"))
            continue
        decoded.append((rec, msg))
        if msgid == HEARTBEAT:
            heartbeats[src] = (msg.autopilot, msg.type)
        elif msgid == LOCAL_POSITION_NED:
            position_counts[src] += 1

    info.sources = {f"{s}:{c}": n for (s, c), n in sorted(counts.items())}
    source, info.source_reason = choose_source(heartbeats, counts, position_counts, sysid)
    info.source = source
    if source is None:
        return LogData(info, [])
    if source in heartbeats:
        info.autopilot, info.vehicle_type = heartbeats[source]
    info.vehicle_name = vehicle_name(info.autopilot, info.vehicle_type)
    info.message_counts = Counter(
        {MSG_NAMES.get(m, f"MSG_{m}"): c for m, c in sorted(types_by_source.get(source, Counter()).items())}
    )
    samples = _samples(decoded, source, info)
    return LogData(info, samples)


def _samples(decoded: list[tuple[Record, Any]], source: tuple[int, int], info: LogInfo) -> list[Sample]:
    types = Counter(rec[3] for rec, _ in decoded if (rec[4], rec[5]) == source)
    params: dict[str, float] = {}
    for rec, msg in decoded:
        if rec[3] == PARAM_VALUE and (rec[4], rec[5]) == source:
            name = _param_name(msg.param_id)
            if name in PARAMS_OF_INTEREST:
                params[name] = float(msg.param_value)
    info.params = params
    use_quat = types[ATTITUDE_QUATERNION] > 0
    ardupilot = info.autopilot == AUTOPILOT_ARDUPILOT
    guided_throttle = ardupilot and int(params.get("GUID_OPTIONS", 0)) & 8 != 0
    set_targets = sum(
        1 for rec, m in decoded if rec[3] == SET_ATTITUDE_TARGET and m.target_system == source[0]
    )
    thrust_id: int | None = None
    if types[ATTITUDE_TARGET] and (not ardupilot or guided_throttle):
        thrust_id, info.thrust_source = ATTITUDE_TARGET, "ATTITUDE_TARGET.thrust"
    elif set_targets and (not ardupilot or guided_throttle):
        thrust_id, info.thrust_source = (
            SET_ATTITUDE_TARGET,
            "SET_ATTITUDE_TARGET.thrust (sent to the vehicle)",
        )
    elif ardupilot and types[VFR_HUD] and info.vehicle_type in _MULTIROTOR:
        thrust_id, info.thrust_source = VFR_HUD, "VFR_HUD.throttle (motor throttle, 1 % steps)"
    if ardupilot and (types[ATTITUDE_TARGET] or set_targets) and not guided_throttle:
        info.notes.append(
            "attitude targets ignored as thrust: GUID_OPTIONS bit 3 not set (or not in the log), "
            "so ArduPilot read their thrust as a climb-rate demand"
        )
    if thrust_id is not None:
        info.thrust_meaning = "normalized"
        if thrust_id != VFR_HUD and ardupilot and params.get("ATC_ANGLE_BOOST", 1.0) != 0.0:
            info.thrust_meaning = "normalized_angle_boost"  # ArduPilot divides it by cos(tilt)

    out: list[Sample] = []
    last_t = -1  # last time_boot_ms from the autopilot
    last_mode: tuple[int, int, int, int] | None = None
    sysid = source[0]
    for rec, m in decoded:
        msgid, src = rec[3], (rec[4], rec[5])
        if src == source:
            t = getattr(m, "time_boot_ms", None)
            if t is not None:
                if last_t < 0 and last_mode is not None:  # a heartbeat came before any clock
                    out.append(ModeSample(int(t), *last_mode))
                last_t = int(t)
            if msgid == LOCAL_POSITION_NED:
                out.append(PositionSample(last_t, (m.x, m.y, m.z), (m.vx, m.vy, m.vz)))
            elif msgid == ATTITUDE_QUATERNION and use_quat:
                q = normalized((m.q1, m.q2, m.q3, m.q4))
                if q is not None:
                    out.append(AttitudeSample(last_t, q))
            elif msgid == ATTITUDE and not use_quat:
                if math.isfinite(m.roll) and math.isfinite(m.pitch) and math.isfinite(m.yaw):
                    out.append(AttitudeSample(last_t, quat_from_euler(m.roll, m.pitch, m.yaw)))
            elif msgid == HEARTBEAT:
                mode = (m.autopilot, m.base_mode, m.custom_mode, m.system_status)
                if mode != last_mode:
                    if last_t >= 0:
                        out.append(ModeSample(last_t, *mode))
                    last_mode = mode
            elif msgid == thrust_id == ATTITUDE_TARGET and not m.type_mask & IGNORE_THRUST:
                out.append(ThrustSample(last_t, float(m.thrust), normalized(tuple(m.q))))
            elif msgid == thrust_id == VFR_HUD and last_t >= 0:
                out.append(ThrustSample(last_t, m.throttle / 100.0, None))
        elif (
            msgid == thrust_id == SET_ATTITUDE_TARGET
            and m.target_system == sysid
            and not m.type_mask & IGNORE_THRUST
            and last_t >= 0
        ):
            out.append(ThrustSample(last_t, float(m.thrust), normalized(tuple(m.q))))
    return out
