"""PX4 ``.ulg`` reader (pyulog).

Samples (ULog ``timestamp`` is microseconds since boot, converted to ``time_boot_ms``):

- ``vehicle_local_position`` ``x y z vx vy vz`` -> :class:`PositionSample`; samples PX4 marks
  invalid (``xy_valid``, ``z_valid``, ``v_xy_valid``, ``v_z_valid``) are dropped and counted;
- ``vehicle_attitude`` ``q[0..3]`` (w, x, y, z; NED -> FRD) -> :class:`AttitudeSample`;
- ``vehicle_thrust_setpoint`` ``-xyz[2]`` (normalized body thrust; else
  ``vehicle_attitude_setpoint.thrust_body[2]``) -> :class:`ThrustSample`;
- ``vehicle_status`` ``nav_state``/``arming_state`` -> :class:`ModeSample` (``custom_mode`` as
  PX4 would send it in HEARTBEAT);
- ``vehicle_land_detected`` ``landed`` -> :class:`LandedSample` (on change).

The hover thrust comes from the log too: the median of ``hover_thrust_estimate`` where valid,
else the ``MPC_THR_HOVER`` parameter. All topics are merged in time order (ties: topic order
above, then publication order), so the engine sees them as the live link would: each topic is
put in time order by an index array and the topics are merged lazily, so the samples are a
generator over pyulog's arrays. pyulog holds the selected topics in memory (their raw bytes
while parsing, then numpy arrays: about twice their size in the file, the other topics not at
all); that is the reader's memory, not the whole file.
"""

from __future__ import annotations

import heapq
import math
import statistics
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from eso_offboard.autopilot import autopilot_for
from eso_offboard.autopilot.base import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED as CUSTOM_MODE_ENABLED
from eso_offboard.autopilot.base import MAV_MODE_FLAG_SAFETY_ARMED as SAFETY_ARMED
from eso_offboard.autopilot.px4 import custom_mode_from_nav_state
from eso_offboard.core.attitude import normalized
from eso_offboard.extras import MissingExtra, require
from eso_offboard.replay.readers.base import AUTOPILOT_PX4, LandedSample, LogData, LogError, LogInfo, Sample
from eso_offboard.replay.readers.registry import REGISTRY
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample

_TOPICS = list(REGISTRY["ulog"].message_names)  # the topics this reader registered
_ARMING_STATE_ARMED = 2


def _topic(ulog: Any, name: str) -> dict[str, Any] | None:
    """Data of instance 0 of ``name`` (``multi_id`` 0), or None."""
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return d.data
    return None


def read_ulog(path: str | Path) -> LogData:
    """Read a PX4 ``.ulg`` log (see the module docstring)."""
    try:
        ULog = require("pyulog", "reading a PX4 .ulg log").ULog  # heavy: imported when used
    except MissingExtra as exc:  # this log is not read; the others of a batch still are
        raise LogError(f"{path}: {exc}") from exc

    path = Path(path)
    try:
        ulog = ULog(str(path), _TOPICS)
    except Exception as exc:  # pyulog raises plain exceptions on a bad header or file
        raise LogError(f"{path}: not a readable ULog file ({type(exc).__name__}: {exc})") from exc
    info = LogInfo(path=str(path), format="ulog", size_bytes=path.stat().st_size)
    px4 = autopilot_for(AUTOPILOT_PX4)  # ULog is PX4's format
    info.autopilot, info.vehicle_name = px4.mav_autopilot, px4.vehicle_name(None)
    info.source_reason = "ULog (one vehicle, no system ids)"
    if getattr(ulog, "file_corruption", False):
        info.notes.append("pyulog reports file corruption: data after the damage may be missing")
    params = ulog.initial_parameters
    info.params = {k: float(params[k]) for k in px4.log_param_names if k in params}
    hte = _topic(ulog, "hover_thrust_estimate")
    if hte is not None:
        valid = [float(h) for h, v in zip(hte["hover_thrust"], hte["valid"], strict=True) if v and 0 < h < 1]
        if valid:
            info.params["hover_thrust_estimate"] = statistics.median(valid)

    counts: Counter[str] = Counter()
    streams: list[Iterator[tuple[int, int, int, Sample]]] = []
    lp = _topic(ulog, "vehicle_local_position")
    if lp is not None:
        counts["vehicle_local_position"] = len(lp["timestamp"])
        flags = [lp[k] for k in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid") if k in lp]
        valid = np.ones(len(lp["timestamp"]), dtype=bool)
        for f in flags:
            valid &= f.astype(bool)
        invalid = int((~valid).sum())
        if invalid:
            info.rejected["position_marked_invalid"] += invalid
        streams.append(_positions(lp, valid))
    att = _topic(ulog, "vehicle_attitude")
    if att is not None:
        counts["vehicle_attitude"] = len(att["timestamp"])
        streams.append(_attitudes(att))
    thr = _topic(ulog, "vehicle_thrust_setpoint")
    field = "xyz[2]"
    if thr is not None:
        info.thrust_source = "vehicle_thrust_setpoint.xyz[2] (normalized, body -z)"
    else:
        thr, field = _topic(ulog, "vehicle_attitude_setpoint"), "thrust_body[2]"
        if thr is not None and field in thr:
            info.thrust_source = "vehicle_attitude_setpoint.thrust_body[2] (normalized, body -z)"
        else:
            thr = None
    if thr is not None:
        info.thrust_meaning = "normalized"
        counts["thrust"] = len(thr["timestamp"])
        streams.append(_thrusts(thr, field))
    st = _topic(ulog, "vehicle_status")
    if st is not None:
        counts["vehicle_status"] = len(st["timestamp"])
        streams.append(_modes(st))
    ld = _topic(ulog, "vehicle_land_detected")
    if ld is not None and "landed" in ld:
        counts["vehicle_land_detected"] = len(ld["timestamp"])
        streams.append(_landed(ld))
    info.message_counts = counts
    info.messages = sum(counts.values())
    merged = (k[3] for k in heapq.merge(*streams, key=lambda k: k[:3]))
    return LogData(info, merged, info.messages)


def _order(ts: np.ndarray) -> np.ndarray:
    """Indices in time order (ties in publication order)."""
    return np.argsort(ts, kind="stable")


def _positions(lp: dict[str, Any], valid: np.ndarray) -> Iterator[tuple[int, int, int, Sample]]:
    ts, x, y, z, vx, vy, vz = (lp[k] for k in ("timestamp", "x", "y", "z", "vx", "vy", "vz"))
    for i in _order(ts).tolist():
        if valid[i]:
            t = int(ts[i])
            pos = (float(x[i]), float(y[i]), float(z[i]))
            yield t, 0, i, PositionSample(t // 1000, pos, (float(vx[i]), float(vy[i]), float(vz[i])))


def _attitudes(att: dict[str, Any]) -> Iterator[tuple[int, int, int, Sample]]:
    ts = att["timestamp"]
    q = [att[f"q[{k}]"] for k in range(4)]
    for i in _order(ts).tolist():
        qi = normalized((float(q[0][i]), float(q[1][i]), float(q[2][i]), float(q[3][i])))
        if qi is not None:
            t = int(ts[i])
            yield t, 1, i, AttitudeSample(t // 1000, qi)


def _thrusts(thr: dict[str, Any], field: str) -> Iterator[tuple[int, int, int, Sample]]:
    ts, v = thr["timestamp"], thr[field]
    for i in _order(ts).tolist():
        f = -float(v[i])
        if math.isfinite(f):
            t = int(ts[i])
            yield t, 2, i, ThrustSample(t // 1000, f, None)


def _landed(ld: dict[str, Any]) -> Iterator[tuple[int, int, int, Sample]]:
    ts, landed = ld["timestamp"], ld["landed"]
    last: bool | None = None
    for i in _order(ts).tolist():
        now = bool(landed[i])
        if now != last:
            t = int(ts[i])
            yield t, 4, i, LandedSample(t // 1000, now)
            last = now


def _modes(st: dict[str, Any]) -> Iterator[tuple[int, int, int, Sample]]:
    ts, nav, arming = st["timestamp"], st["nav_state"], st["arming_state"]
    for i in _order(ts).tolist():
        t = int(ts[i])
        custom = custom_mode_from_nav_state(int(nav[i]))
        armed = int(arming[i]) == _ARMING_STATE_ARMED
        base = CUSTOM_MODE_ENABLED | (SAFETY_ARMED if armed else 0)
        yield t, 3, i, ModeSample(t // 1000, AUTOPILOT_PX4, base, custom if custom is not None else 0, 0)
