"""``.tlog`` reader: MAVLink telemetry logs to the samples the live link yields.

This is the offline side of the link layer: frames come from :mod:`.tlog_framing` (our own
framing, for byte offsets and speed) and are decoded by pymavlink's decoder, but only the
message types the replay uses are decoded (the others are CRC-checked and counted).

Samples, all from the autopilot's system/component (see :func:`choose_source`):

- ``LOCAL_POSITION_NED`` -> :class:`PositionSample`;
- ``ATTITUDE_QUATERNION`` (preferred) or ``ATTITUDE`` -> :class:`AttitudeSample`;
- thrust, the first of: ``ATTITUDE_TARGET`` from the autopilot, ``SET_ATTITUDE_TARGET`` addressed
  to it, ``VFR_HUD.throttle`` -> :class:`ThrustSample`, as the autopilot's module says they read
  (``Autopilot.log_thrust``: ArduPilot attitude targets count as thrust only when the log's
  ``GUID_OPTIONS`` has bit 3, else ``thrust`` is a climb-rate demand; ``VFR_HUD.throttle`` only
  on an ArduPilot multirotor, the motor throttle in percent). A log whose autopilot is not known
  reads attitude-target thrust as MAVLink defines it (normalised) and says so in a note;
- ``HEARTBEAT`` -> :class:`ModeSample` (on change);
- ``EXTENDED_SYS_STATE.landed_state`` -> :class:`LandedSample` (on change, as
  :func:`~eso_offboard.autopilot.base.landed_from_state` reads it; not known: not used).

Messages without ``time_boot_ms`` (HEARTBEAT, VFR_HUD) and messages from other systems
(SET_ATTITUDE_TARGET) are keyed by the last ``time_boot_ms`` seen from the autopilot.
"""

from __future__ import annotations

import math
import struct
from array import array
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from eso_offboard.autopilot import LogThrust, lookup, registered
from eso_offboard.autopilot.base import landed_from_state
from eso_offboard.autopilot.identity import Heartbeat, vehicle_candidates
from eso_offboard.core.attitude import normalized, quat_from_euler
from eso_offboard.replay.readers.base import (
    IntegrityIssue,
    LandedSample,
    LogData,
    LogError,
    LogInfo,
    Sample,
)
from eso_offboard.replay.readers.registry import REGISTRY
from eso_offboard.replay.readers.tlog_framing import (
    CHUNK_BYTES,
    MAGIC_V1,
    MAGIC_V2,
    MAVLINK_MAP,
    MSG_NAMES,
    NAME_TO_ID,
    MAVError,
    decoder,
    iter_tlog,
)
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample

# message ids decoded by the replay
HEARTBEAT, PARAM_VALUE, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED = 0, 22, 30, 31, 32
VFR_HUD, SET_ATTITUDE_TARGET, ATTITUDE_TARGET, EXTENDED_SYS_STATE = 74, 82, 83, 245
_DECODED = frozenset(NAME_TO_ID[n] for n in REGISTRY["tlog"].message_names)  # what this reader registered
assert _DECODED == {HEARTBEAT, PARAM_VALUE, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, VFR_HUD,
                    SET_ATTITUDE_TARGET, ATTITUDE_TARGET, EXTENDED_SYS_STATE}  # fmt: skip

# parameters the replay uses, where a log carries them (PARAM_VALUE): every autopilot module's
PARAMS_OF_INTEREST = frozenset(name for ap in registered() for name in ap.log_param_names)
# a log of an autopilot no module describes: thrust as MAVLink defines it
_UNKNOWN_AUTOPILOT_THRUST = LogThrust(
    attitude_targets=True,
    note="the log's autopilot is unknown: attitude-target thrust read as MAVLink defines it (normalised)",
)

IGNORE_THRUST = 64  # (SET_)ATTITUDE_TARGET type_mask bit


def vehicle_name(autopilot: int | None, mav_type: int | None) -> str:
    """The mode-table key (``px4``, ``copter``, ``sub``, ...) from the autopilot's module, or ``""``."""
    module = lookup(autopilot)
    return "" if module is None else module.vehicle_name(mav_type)


def choose_source(
    heartbeats: dict[tuple[int, int], tuple[int, int]],
    counts: Counter[tuple[int, int]],
    position_counts: Counter[tuple[int, int]],
    sysid: int | None,
) -> tuple[tuple[int, int] | None, str]:
    """Pick the autopilot's (sysid, compid) and say why.

    Candidates are the sources the live link would take for the vehicle
    (:func:`eso_offboard.autopilot.identity.vehicle_candidates`: HEARTBEAT from component 1
    naming a real autopilot and a vehicle ``type``, of system ``sysid`` if given); where the live
    link would refuse two, the log's busiest is taken. Without any such heartbeat the source
    sending the most ``LOCAL_POSITION_NED`` is taken (and the reason says so).
    """
    heard = {s: Heartbeat(s[0], s[1], autopilot, mav_type) for s, (autopilot, mav_type) in heartbeats.items()}
    cands = vehicle_candidates(heard, sysid)
    if cands:
        best = max(cands, key=lambda s: (counts[s], -s[0], -s[1]))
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


_PASS1_DECODED = frozenset((HEARTBEAT, PARAM_VALUE, SET_ATTITUDE_TARGET))
_PAYLOAD_START = {MAGIC_V1: 6, MAGIC_V2: 10}


def read_tlog(path: str | Path, sysid: int | None = None) -> LogData:
    """Read a ``.tlog`` file in two streaming passes (see the module docstring).

    The first pass frames the whole file (every frame CRC-checked, damage reported), counts
    messages per source, reads HEARTBEAT, PARAM_VALUE and SET_ATTITUDE_TARGET's target and
    keeps the offset of each frame of a type the replay decodes (8 bytes each); the source,
    parameters and thrust source are chosen from it. The returned samples are a generator: the
    second pass reads those frames back in order, a window at a time, and decodes the chosen
    source's.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        f = path.open("rb")
    except OSError as exc:
        raise LogError(f"{path}: cannot open ({exc.strerror})") from exc
    info = LogInfo(path=str(path), format="tlog", size_bytes=size)
    mav = decoder()
    by_type: Counter[tuple[int, int, int]] = Counter()  # (sysid, compid, msgid) -> frames
    heartbeats: dict[tuple[int, int], tuple[int, int]] = {}
    params: dict[tuple[int, int], dict[str, float]] = {}
    set_targets: Counter[int] = Counter()  # SET_ATTITUDE_TARGET frames by target_system
    offsets = array("q")
    decoded_types = _DECODED
    with f:
        for rec, frame in iter_tlog(f, info.add_issue, _PASS1_DECODED):
            _, fs, fe, msgid, sysid_, compid = rec
            by_type[sysid_, compid, msgid] += 1
            if msgid not in decoded_types:
                continue
            offsets.append(fs)
            if frame is None:
                continue
            if msgid == SET_ATTITUDE_TARGET:
                set_targets[_fields(msgid, frame)[9]] += 1
                continue
            if msgid == HEARTBEAT:
                f_ = _fields(msgid, frame)
                heartbeats[sysid_, compid] = (f_[2], f_[1])  # autopilot, type
                continue
            try:
                msg = mav.decode(bytearray(frame))
            except MAVError as exc:  # CRC-valid but undecodable (e.g. wrong length for the type)
                info.add_issue(
                    IntegrityIssue("bad_frame", rec[0], fe - rec[0], f"msgid {msgid}: {exc.message}")
                )
                continue
            name = _param_name(msg.param_id)  # PARAM_VALUE
            if name in PARAMS_OF_INTEREST:
                params.setdefault((sysid_, compid), {})[name] = float(msg.param_value)
    counts: Counter[tuple[int, int]] = Counter()
    position_counts: Counter[tuple[int, int]] = Counter()
    for (s_, c_, m_), n in by_type.items():
        counts[s_, c_] += n
        if m_ == LOCAL_POSITION_NED:
            position_counts[s_, c_] += n
    info.messages = sum(counts.values())
    info.sources = {f"{s}:{c}": n for (s, c), n in sorted(counts.items())}
    source, info.source_reason = choose_source(heartbeats, counts, position_counts, sysid)
    info.source = source
    if source is None:
        return LogData(info, iter(()), 0)
    if source in heartbeats:
        info.autopilot, info.vehicle_type = heartbeats[source]
    info.vehicle_name = vehicle_name(info.autopilot, info.vehicle_type)
    types = Counter({m_: n for (s_, c_, m_), n in by_type.items() if (s_, c_) == source})
    info.message_counts = Counter({MSG_NAMES.get(m, f"MSG_{m}"): c for m, c in sorted(types.items())})
    info.params = params.get(source, {})
    plan = _plan(info, types, set_targets[source[0]])
    return LogData(info, _samples(path, offsets, source, plan, info), len(offsets))


def _plan(info: LogInfo, types: Counter[int], set_targets: int) -> tuple[bool, int | None]:
    """(attitude from ATTITUDE_QUATERNION?, message id the thrust comes from); fills ``info``."""
    use_quat = types[ATTITUDE_QUATERNION] > 0
    module = lookup(info.autopilot)
    rule = _UNKNOWN_AUTOPILOT_THRUST if module is None else module.log_thrust(info.params, info.vehicle_type)
    attitude_targets = bool(types[ATTITUDE_TARGET] or set_targets)
    thrust_id: int | None = None
    if types[ATTITUDE_TARGET] and rule.attitude_targets:
        thrust_id, info.thrust_source = ATTITUDE_TARGET, "ATTITUDE_TARGET.thrust"
    elif set_targets and rule.attitude_targets:
        thrust_id, info.thrust_source = (
            SET_ATTITUDE_TARGET,
            "SET_ATTITUDE_TARGET.thrust (sent to the vehicle)",
        )
    elif types[VFR_HUD] and rule.motor_throttle:
        thrust_id, info.thrust_source = VFR_HUD, "VFR_HUD.throttle (motor throttle, 1 % steps)"
    if attitude_targets and rule.note:
        info.notes.append(rule.note)
    if thrust_id is not None:
        info.thrust_meaning = "normalized"
        if thrust_id != VFR_HUD and rule.angle_boost:
            info.thrust_meaning = "normalized_angle_boost"  # the autopilot divides it by cos(tilt)
    return use_quat, thrust_id


def _frames(path: Path, offsets: array[int]) -> Iterator[tuple[int, int, int, int, bytes]]:
    """The frames starting at ``offsets`` (ascending, each a complete CRC-valid frame), read a
    window at a time: (offset, msgid, sysid, compid, frame)."""
    with path.open("rb") as f:
        buf, base, n = b"", 0, 0
        for fs in offsets:
            p = fs - base
            if p + _MAX_FRAME > n:
                f.seek(fs)
                buf, base, p = f.read(CHUNK_BYTES), fs, 0
                n = len(buf)
            if buf[p] == MAGIC_V2:
                end = p + 12 + buf[p + 1] + (13 if buf[p + 2] & 1 else 0)
                yield (
                    fs,
                    buf[p + 7] | (buf[p + 8] << 8) | (buf[p + 9] << 16),
                    buf[p + 5],
                    buf[p + 6],
                    buf[p:end],
                )
            else:
                yield fs, buf[p + 5], buf[p + 3], buf[p + 4], buf[p : p + 8 + buf[p + 1]]


_MAX_FRAME = 12 + 255 + 13


def _fields(msgid: int, frame: bytes) -> tuple[Any, ...]:
    """The payload of a CRC-checked frame unpacked in wire order, as pymavlink's decoder does
    (MAVLink 2 drops trailing zero bytes: padded back), without building a message object."""
    unpacker = _UNPACKERS[msgid]
    start = _PAYLOAD_START[frame[0]]
    payload = frame[start : start + frame[1]]
    if len(payload) < unpacker.size:
        payload += bytes(unpacker.size - len(payload))
    return unpacker.unpack_from(payload)


_RATES = ("body_roll_rate", "body_pitch_rate", "body_yaw_rate")


def _check_wire_orders() -> dict[int, struct.Struct]:
    """The unpackers of the decoded messages, checking the dialect has the wire order the
    field indices below assume."""
    expect = {
        HEARTBEAT: ("custom_mode", "type", "autopilot", "base_mode", "system_status"),
        ATTITUDE: ("time_boot_ms", "roll", "pitch", "yaw"),
        ATTITUDE_QUATERNION: ("time_boot_ms", "q1", "q2", "q3", "q4"),
        LOCAL_POSITION_NED: ("time_boot_ms", "x", "y", "z", "vx", "vy", "vz"),
        VFR_HUD: ("airspeed", "groundspeed", "alt", "climb", "heading", "throttle"),
        SET_ATTITUDE_TARGET: ("time_boot_ms", "q", *_RATES, "thrust", "target_system", "target_component",
                              "type_mask"),
        ATTITUDE_TARGET: ("time_boot_ms", "q", *_RATES, "thrust", "type_mask"),
        EXTENDED_SYS_STATE: ("vtol_state", "landed_state"),
    }  # fmt: skip
    out = {}
    for msgid, names in expect.items():
        cls = MAVLINK_MAP[msgid]
        if tuple(cls.ordered_fieldnames[: len(names)]) != names:  # pragma: no cover - another dialect
            raise RuntimeError(
                f"pymavlink {cls.msgname}: wire order {cls.ordered_fieldnames}, expected {names}"
            )
        out[msgid] = cls.unpacker
    return out


_UNPACKERS = _check_wire_orders()
_TIMED = frozenset((ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, SET_ATTITUDE_TARGET, ATTITUDE_TARGET))


def _samples(
    path: Path,
    offsets: array[int],
    source: tuple[int, int],
    plan: tuple[bool, int | None],
    info: LogInfo,
) -> Iterator[Sample]:
    """The second pass: the chosen source's samples, in file order (fields by wire index)."""
    use_quat, thrust_id = plan
    last_t = -1  # last time_boot_ms from the autopilot
    last_mode: tuple[int, int, int, int] | None = None
    last_landed: bool | None = None
    sysid, compid = source
    for _, msgid, s_, c_, frame in _frames(path, offsets):
        own = s_ == sysid and c_ == compid
        if not own and not (msgid == thrust_id == SET_ATTITUDE_TARGET):
            continue
        if msgid == PARAM_VALUE:
            continue  # read by the first pass
        f = _fields(msgid, frame)
        if own:
            if msgid in _TIMED:
                t = f[0]
                if last_t < 0 and last_mode is not None:  # a heartbeat came before any clock
                    yield ModeSample(t, *last_mode)
                last_t = t
            if msgid == LOCAL_POSITION_NED:
                yield PositionSample(last_t, (f[1], f[2], f[3]), (f[4], f[5], f[6]))
            elif msgid == ATTITUDE_QUATERNION and use_quat:
                q = normalized((f[1], f[2], f[3], f[4]))
                if q is not None:
                    yield AttitudeSample(last_t, q)
            elif msgid == ATTITUDE and not use_quat:
                if math.isfinite(f[1]) and math.isfinite(f[2]) and math.isfinite(f[3]):
                    yield AttitudeSample(last_t, quat_from_euler(f[1], f[2], f[3]))
            elif msgid == HEARTBEAT:
                mode = (f[2], f[3], f[0], f[4])  # autopilot, base_mode, custom_mode, system_status
                if mode != last_mode:
                    if last_t >= 0:
                        yield ModeSample(last_t, *mode)
                    last_mode = mode
            elif msgid == thrust_id == ATTITUDE_TARGET and not f[9] & IGNORE_THRUST:
                yield ThrustSample(last_t, f[8], normalized((f[1], f[2], f[3], f[4])))
            elif msgid == thrust_id == VFR_HUD and last_t >= 0:
                yield ThrustSample(last_t, f[5] / 100.0, None)
            elif msgid == EXTENDED_SYS_STATE and last_t >= 0:
                landed = landed_from_state(f[1])
                if landed is not None and landed != last_landed:
                    yield LandedSample(last_t, landed)
                    last_landed = landed
        elif f[9] == sysid and not f[11] & IGNORE_THRUST and last_t >= 0:
            yield ThrustSample(last_t, f[8], normalized((f[1], f[2], f[3], f[4])))
