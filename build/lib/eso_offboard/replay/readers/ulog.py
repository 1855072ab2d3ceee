"""PX4 ``.ulg`` reader (pyulog).

Samples (ULog ``timestamp`` is microseconds since boot, converted to ``time_boot_ms``):

- ``vehicle_local_position`` ``x y z vx vy vz`` -> :class:`PositionSample`; samples PX4 marks
  invalid (``xy_valid``, ``z_valid``, ``v_xy_valid``, ``v_z_valid``) are dropped and counted;
- ``vehicle_attitude`` ``q[0..3]`` (w, x, y, z; NED -> FRD) -> :class:`AttitudeSample`;
- ``vehicle_thrust_setpoint`` ``-xyz[2]`` (normalized body thrust; else
  ``vehicle_attitude_setpoint.thrust_body[2]``) -> :class:`ThrustSample`;
- ``vehicle_status`` ``nav_state``/``arming_state`` -> :class:`ModeSample` (``custom_mode`` as
  PX4 would send it in HEARTBEAT).

The hover thrust comes from the log too: the median of ``hover_thrust_estimate`` where valid,
else the ``MPC_THR_HOVER`` parameter. All topics are merged in time order (ties: topic order
above, then publication order), so the engine sees them as the live link would.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter
from pathlib import Path
from typing import Any

from eso_offboard.core.attitude import normalized
from eso_offboard.replay.modes import CUSTOM_MODE_ENABLED, SAFETY_ARMED, px4_custom_mode_from_nav_state
from eso_offboard.replay.readers.base import AUTOPILOT_PX4, LogData, LogError, LogInfo, Sample
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample

_TOPICS = ["vehicle_local_position", "vehicle_attitude", "vehicle_thrust_setpoint",
           "vehicle_attitude_setpoint", "vehicle_status", "hover_thrust_estimate"]  # fmt: skip
_ARMING_STATE_ARMED = 2


def _topic(ulog: Any, name: str) -> dict[str, Any] | None:
    """Data of instance 0 of ``name`` (``multi_id`` 0), or None."""
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return d.data
    return None


def read_ulog(path: str | Path) -> LogData:
    """Read a PX4 ``.ulg`` log (see the module docstring)."""
    from pyulog import ULog  # heavy: imported when used

    path = Path(path)
    try:
        ulog = ULog(str(path), _TOPICS)
    except Exception as exc:  # pyulog raises plain exceptions on a bad header or file
        raise LogError(f"{path}: not a readable ULog file ({type(exc).__name__}: {exc})") from exc
    info = LogInfo(path=str(path), format="ulog", size_bytes=path.stat().st_size)
    info.autopilot, info.vehicle_name = AUTOPILOT_PX4, "px4"
    info.source_reason = "ULog (one vehicle, no system ids)"
    if getattr(ulog, "file_corruption", False):
        info.notes.append("pyulog reports file corruption: data after the damage may be missing")
    params = ulog.initial_parameters
    info.params = {k: float(params[k]) for k in ("MPC_THR_HOVER", "THR_MDL_FAC") if k in params}
    hte = _topic(ulog, "hover_thrust_estimate")
    if hte is not None:
        valid = [float(h) for h, v in zip(hte["hover_thrust"], hte["valid"], strict=True) if v and 0 < h < 1]
        if valid:
            info.params["hover_thrust_estimate"] = statistics.median(valid)

    keyed: list[tuple[int, int, int, Sample]] = []
    counts: Counter[str] = Counter()
    lp = _topic(ulog, "vehicle_local_position")
    if lp is not None:
        flags = [lp[k] for k in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid") if k in lp]
        for i, t in enumerate(lp["timestamp"]):
            counts["vehicle_local_position"] += 1
            if not all(f[i] for f in flags):
                info.rejected["position_marked_invalid"] += 1
                continue
            s = PositionSample(
                int(t) // 1000,
                (float(lp["x"][i]), float(lp["y"][i]), float(lp["z"][i])),
                (float(lp["vx"][i]), float(lp["vy"][i]), float(lp["vz"][i])),
            )
            keyed.append((int(t), 0, i, s))
    att = _topic(ulog, "vehicle_attitude")
    if att is not None:
        for i, t in enumerate(att["timestamp"]):
            counts["vehicle_attitude"] += 1
            q = normalized(tuple(float(att[f"q[{k}]"][i]) for k in range(4)))
            if q is not None:
                keyed.append((int(t), 1, i, AttitudeSample(int(t) // 1000, q)))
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
        for i, t in enumerate(thr["timestamp"]):
            counts["thrust"] += 1
            v = -float(thr[field][i])
            if math.isfinite(v):
                keyed.append((int(t), 2, i, ThrustSample(int(t) // 1000, v, None)))
    st = _topic(ulog, "vehicle_status")
    if st is not None:
        for i, t in enumerate(st["timestamp"]):
            counts["vehicle_status"] += 1
            custom = px4_custom_mode_from_nav_state(int(st["nav_state"][i]))
            armed = int(st["arming_state"][i]) == _ARMING_STATE_ARMED
            base = CUSTOM_MODE_ENABLED | (SAFETY_ARMED if armed else 0)
            s = ModeSample(int(t) // 1000, AUTOPILOT_PX4, base, custom if custom is not None else 0, 0)
            keyed.append((int(t), 3, i, s))
    keyed.sort(key=lambda k: k[:3])
    info.message_counts = counts
    info.messages = sum(counts.values())
    return LogData(info, [k[3] for k in keyed])
