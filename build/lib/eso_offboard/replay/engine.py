"""The replay engine: a log's samples through the plausibility gate and the observer, offline.

The same pieces as the live loop (:class:`~eso_offboard.samples.SampleGate`, the core observer,
optionally the controller), on the log's own clock (``time_boot_ms``): no wall clock, one pass in
log order, so the same input always gives the same output.

Observer input (DESIGN.md section 1, "feed the ESO the force actually applied"): between two
position samples the applied acceleration ``tau/M`` is the log's thrust along the *measured*
attitude (:func:`~eso_offboard.core.setpoint.force_from_attitude_thrust` with the log's hover
thrust), held from each attitude/thrust sample to the next and averaged over the interval the
observer integrates (eq. 8 takes one ``tau/M`` per update). Where the log has no thrust (or it is
stale) the configured assumption is used and accounted for (``input_time_s`` in the summary).

Restarts: the first accepted sample, a gap longer than ``gate.gap_reset_s`` and a reboot
(``time_boot_ms`` going back) re-initialise the observer from the measurement; the disturbance
statistics skip ``replay.warmup_s`` after each restart.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from eso_offboard.config import Config
from eso_offboard.core.saturation import saturate_force
from eso_offboard.core.setpoint import (
    ThrustModel,
    attitude_thrust_from_force,
    body_z_ned,
    force_from_attitude_thrust,
)
from eso_offboard.core.trajectories import anchored
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.factory import (
    build_controller,
    build_limits,
    build_observer,
    build_thrust_model,
    build_trajectory,
)
from eso_offboard.replay import modes
from eso_offboard.replay.readers.base import LogData, LogInfo
from eso_offboard.replay.stats import disturbance_stats
from eso_offboard.samples import (
    AttitudeSample,
    ModeSample,
    PositionSample,
    SampleGate,
    ThrustSample,
    Verdict,
)

AXES = ("n", "e", "d")
_MIN_COS_TILT = 0.5  # level_along_attitude: tilt capped at 60 deg


def _cols(prefix: str) -> list[str]:
    return [f"{prefix}_{a}" for a in AXES]


BASE_COLUMNS = (
    ["time_boot_ms", "time_s", "elapsed_s", "boot", "segment", "event"]
    + _cols("pos_m") + _cols("vel_m_s")
    + _cols("sigma_m_s2") + _cols("force_dist_n")
    + _cols("pos_residual_m") + _cols("vel_residual_m_s")
    + _cols("accel_input_m_s2") + ["input", "mode", "armed"]
)  # fmt: skip
REFERENCE_COLUMNS = _cols("ref_pos_m") + _cols("cmd_force_n") + ["cmd_thrust", "cmd_tilt_deg"]


@dataclass(slots=True)
class ReplayResult:
    """One replayed log: the CSV columns, the per-log summary and the mode spans for plots."""

    info: LogInfo
    columns: dict[str, list[Any]]
    summary: dict[str, Any]
    mode_spans: list[tuple[float, float, str]] = field(default_factory=list)  # elapsed_s
    restarts: list[tuple[float, str]] = field(default_factory=list)  # elapsed_s, reason
    reboots: list[float] = field(default_factory=list)  # elapsed_s

    @property
    def usable(self) -> bool:
        return self.summary["status"] == "ok"


def hover_thrust_for(info: LogInfo, cfg: Config) -> tuple[float, str]:
    """The hover thrust to interpret the log's thrust with, and where it comes from."""
    if cfg.replay.hover_thrust_from_log:
        p = info.params
        for key in ("hover_thrust_estimate", "MPC_THR_HOVER", "MOT_THST_HOVER"):
            if 0.0 < p.get(key, 0.0) <= 1.0:
                return p[key], f"log {key}"
        if 0.0 < p.get("THR_MID", 0.0) <= 1000.0:
            return p["THR_MID"] / 1000.0, "log THR_MID / 1000"
    return cfg.vehicle.hover_thrust, "config vehicle.hover_thrust"


class BootClock:
    """The vehicle clock across reboots: ``time_boot_ms`` going back by more than ``back_ms``
    (from the latest time of the current boot) is a reboot; ``elapsed_s`` continues across it
    (the time the vehicle was down is unknown and counted as zero). A time more than
    ``max_jump_ms`` ahead is a damaged stamp (DataFlash has no CRC), not a gap."""

    def __init__(self, back_ms: int, max_jump_ms: int) -> None:
        self.back_ms = back_ms
        self.max_jump_ms = max_jump_ms
        self.max_ms: int | None = None
        self.offset_s = 0.0
        self.boot = 0
        self.reboots: list[tuple[float, int, int]] = []  # (elapsed_s, last ms before, first ms after)

    def see(self, t_ms: int) -> str:
        """Account for a sample at ``t_ms``: ``"reboot"`` if it starts a new boot, ``"jump"`` if
        it lies implausibly far ahead (a damaged time stamp: the sample is to be dropped), else
        ``""``."""
        if self.max_ms is None:
            self.max_ms, self.offset_s = t_ms, -t_ms * 1e-3
            return ""
        if t_ms > self.max_ms + self.max_jump_ms:
            return "jump"
        if t_ms < self.max_ms - self.back_ms:
            before_s = self.elapsed_s(self.max_ms)
            self.reboots.append((before_s, self.max_ms, t_ms))
            self.boot += 1
            self.offset_s = before_s - t_ms * 1e-3
            self.max_ms = t_ms
            return "reboot"
        if t_ms > self.max_ms:
            self.max_ms = t_ms
        return ""

    def elapsed_s(self, t_ms: int) -> float:
        return t_ms * 1e-3 + self.offset_s


def time_outliers(samples: list[Any], jump_ms: int) -> set[int]:
    """Indices of samples whose time stamp is a single-sample spike in their own stream: more than
    ``jump_ms`` away from both neighbours, which agree with each other (within ``jump_ms``).

    A damaged stamp (DataFlash and ULog have no CRC) looks like that; a reboot or a gap does not
    (the stream continues from the new time). Offline, the replay can look one sample ahead.
    """
    streams: dict[type, list[int]] = {}
    for i, s in enumerate(samples):
        streams.setdefault(type(s), []).append(i)
    out: set[int] = set()
    for idx in streams.values():
        t = [samples[i].time_boot_ms for i in idx]
        for k in range(1, len(t) - 1):
            a, b, c = t[k - 1], t[k], t[k + 1]
            if abs(b - a) > jump_ms and abs(c - b) > jump_ms and abs(c - a) <= jump_ms:
                out.add(idx[k])
    return out


class _Input:
    """The applied acceleration ``tau/M`` (gravity excluded), held between samples."""

    def __init__(self, model: ThrustModel, cfg: Config) -> None:
        self.model = model
        self.mass_kg = model.mass_kg
        self.g = model.gravity_m_s2
        r = cfg.replay
        self.assumption = r.thrust_assumption
        self.att_timeout_ms = r.attitude_timeout_s * 1000.0
        self.thr_timeout_ms = r.thrust_timeout_s * 1000.0
        self.att: AttitudeSample | None = None
        self.thr: ThrustSample | None = None
        self.time_s: Counter[str] = Counter()
        self.clear()

    def clear(self, t_ms: int | None = None) -> None:
        self.last_ms = t_ms
        self.ax = self.ay = self.az = 0.0
        self.covered_s = 0.0

    def forget_after(self, t_ms: int) -> None:
        """After a reboot: drop samples stamped later than the new boot's time."""
        if self.att is not None and self.att.time_boot_ms > t_ms:
            self.att = None
        if self.thr is not None and self.thr.time_boot_ms > t_ms:
            self.thr = None

    def current(self, t_ms: int) -> tuple[Vec3, str]:
        """The input at ``t_ms`` from the latest fresh samples, and where it comes from."""
        att, thr = self.att, self.thr
        q = att.q_wxyz if att is not None and t_ms - att.time_boot_ms <= self.att_timeout_ms else None
        if thr is not None and t_ms - thr.time_boot_ms <= self.thr_timeout_ms:
            level: Quat = (1.0, 0.0, 0.0, 0.0)
            f = force_from_attitude_thrust(q if q is not None else level, thr.thrust, self.model)
            m = self.mass_kg
            label = "thrust" if q is not None else "thrust, no attitude (level)"
            return (f[0] / m, f[1] / m, f[2] / m), label
        g = self.g
        if q is None:
            return (0.0, 0.0, -g), "assumed minus_z (no attitude)"
        if self.assumption == "minus_z":
            return (0.0, 0.0, -g), "assumed minus_z"
        bz = body_z_ned(q)  # thrust acts along -bz
        mag = g
        if self.assumption == "level_along_attitude":
            mag = g / max(bz[2], _MIN_COS_TILT)
        return (-mag * bz[0], -mag * bz[1], -mag * bz[2]), f"assumed {self.assumption}"

    def advance(self, t_ms: int) -> None:
        """Hold the current input from the last event up to ``t_ms``."""
        last = self.last_ms
        if last is not None and t_ms > last:
            dt_s = (t_ms - last) * 1e-3
            (x, y, z), label = self.current(t_ms)
            self.ax += x * dt_s
            self.ay += y * dt_s
            self.az += z * dt_s
            self.covered_s += dt_s
            self.time_s[label] += dt_s
        if last is None or t_ms > last:
            self.last_ms = t_ms

    def take_average(self, t_ms: int) -> tuple[Vec3, str]:
        """Mean input since the last position sample (the current one if no time passed)."""
        a, label = self.current(t_ms)
        if self.covered_s > 0.0:
            c = self.covered_s
            a = (self.ax / c, self.ay / c, self.az / c)
        self.clear(t_ms)
        return a, label


def replay(data: LogData, cfg: Config, progress: Callable[[int], None] | None = None) -> ReplayResult:
    """Run the observer (and, with ``replay.reference``, the controller open loop) over a log."""
    info, r = data.info, cfg.replay
    hover, hover_src = hover_thrust_for(info, cfg)
    model = replace(
        build_thrust_model(cfg),
        hover_thrust=hover,
        thr_mdl_fac=0.0,  # logged thrust is thrust-linear (PX4 and ArduPilot linearise at the motors)
        angle_boost=info.thrust_meaning == "normalized_angle_boost",
    )
    observer = build_observer(cfg)
    if observer is None:
        raise ValueError("observer.kind is 'none': the replay needs an observer (holder or linear)")
    controller = build_controller(cfg) if r.reference else None
    limits = build_limits(cfg, model) if r.reference else None
    trajectory = build_trajectory(cfg) if r.reference else None
    seg_traj = None
    gate = SampleGate(cfg.gate)
    inp = _Input(model, cfg)
    mass = cfg.vehicle.mass_kg
    names = BASE_COLUMNS + (REFERENCE_COLUMNS if r.reference else [])
    cols: dict[str, list[Any]] = {n: [] for n in names}
    col = [cols[n] for n in names]
    mode: ModeSample | None = None
    clock = BootClock(round(cfg.gate.reboot_back_s * 1000.0), round(r.max_time_jump_s * 1000.0))
    time_jumps: Counter[str] = Counter()
    segment = seg_start_ms = 0
    prev: PositionSample | None = None
    restarts: list[tuple[float, str]] = []
    gaps: list[tuple[float, float]] = []
    stat_rows: list[tuple[str, bool, Vec3]] = []
    spans: list[tuple[float, str]] = []  # (elapsed_s, mode label) at each mode change
    observer_errors = 0
    outliers = time_outliers(data.samples, clock.back_ms)
    for i, s in enumerate(data.samples):
        if progress is not None and i & 4095 == 0:
            progress(i)
        t_ms = s.time_boot_ms
        event = "jump" if i in outliers else clock.see(t_ms)
        if event == "jump":
            time_jumps[type(s).__name__] += 1
            continue
        if event == "reboot":
            inp.forget_after(t_ms)
        if isinstance(s, AttitudeSample):
            inp.advance(t_ms)
            inp.att = s
            continue
        if isinstance(s, ThrustSample):
            if math.isfinite(s.thrust):
                inp.advance(t_ms)
                inp.thr = s
            continue
        if isinstance(s, ModeSample):
            mode = s
            label = modes.describe(info.vehicle_name, mode)
            if not spans or spans[-1][1] != label:
                spans.append((clock.elapsed_s(t_ms), label))
            continue
        verdict = gate.check(s)
        if not verdict.accepted:
            continue
        elapsed_s = clock.elapsed_s(t_ms)
        if verdict is Verdict.GAP and prev is not None:
            gaps.append((round(elapsed_s, 3), (t_ms - prev.time_boot_ms) * 1e-3))
        if verdict.restarts:
            observer.reset()
            observer.initialize(s.pos_ned_m, s.vel_ned_m_s)
            inp.clear(t_ms)
            segment += 1
            seg_start_ms = t_ms
            restarts.append((elapsed_s, verdict.value))
            if trajectory is not None:
                seg_traj = anchored(trajectory, s.pos_ned_m, t_ms * 1e-3)
            accel, label = inp.current(t_ms)
        else:
            inp.advance(t_ms)
            accel, label = inp.take_average(t_ms)
            try:
                observer.update((t_ms - prev.time_boot_ms) * 1e-3, s.pos_ned_m, s.vel_ned_m_s, accel)
            except ValueError:  # non-finite input: restart from this sample rather than stop
                observer_errors += 1
                observer.reset()
                observer.initialize(s.pos_ned_m, s.vel_ned_m_s)
                seg_start_ms = t_ms
        prev = s
        sig = observer.sigma_m_s2
        mode_label = modes.describe(info.vehicle_name, mode)
        row: list[Any] = [
            t_ms, t_ms * 1e-3, elapsed_s, clock.boot, segment, verdict.value,
            *s.pos_ned_m, *s.vel_ned_m_s, *sig, mass * sig[0], mass * sig[1], mass * sig[2],
            *observer.pos_residual_m, *observer.vel_residual_m_s, *accel, label,
            mode_label, int(mode.armed) if mode is not None else "",
        ]  # fmt: skip
        if seg_traj is not None and controller is not None and limits is not None:
            ref = seg_traj.sample(t_ms * 1e-3)
            f = saturate_force(controller.force_ned_n(s.pos_ned_m, s.vel_ned_m_s, ref, sig), limits)
            q, thrust = attitude_thrust_from_force(f, ref.yaw_rad, model)
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, body_z_ned(q)[2]))))
            row += [*ref.pos_ned_m, *f, thrust, tilt]
        for c, v in zip(col, row, strict=True):
            c.append(v)
        if (t_ms - seg_start_ms) * 1e-3 >= r.warmup_s:
            stat_rows.append((mode_label, mode is not None and mode.armed, sig))
    used = len(cols["time_boot_ms"])
    rejected = {
        v.value: n for v, n in sorted(gate.counts.items(), key=lambda kv: kv[0].value) if not v.accepted
    }
    rejected.update({f"reader_{k}": n for k, n in sorted(info.rejected.items())})
    if time_jumps["PositionSample"]:
        rejected["damaged_time"] = time_jumps["PositionSample"]
    status, message = "ok", ""
    if used < 2:
        status = "no_position"
        message = (
            f"{info.path}: no usable position samples ({used} accepted; position messages in the log: "
            f"{_position_count(info)}); nothing to replay"
        )
    summary: dict[str, Any] = {
        "file": info.path,
        "format": info.format,
        "status": status,
        "message": message,
        "size_bytes": info.size_bytes,
        "messages": info.messages,
        "source": None if info.source is None else f"{info.source[0]}:{info.source[1]}",
        "source_reason": info.source_reason,
        "sources": info.sources,
        "autopilot": info.autopilot,
        "vehicle": info.vehicle_name,
        "integrity": {
            "issue_counts": dict(sorted(info.issue_counts.items())),
            "issues": [
                {"kind": x.kind, "offset": x.offset, "length": x.length, "detail": x.detail}
                for x in info.issues
            ],
        },
        "notes": list(info.notes),
        "thrust": {
            "source": info.thrust_source or None,
            "meaning": info.thrust_meaning or None,
            "hover_thrust": hover,
            "hover_thrust_source": hover_src,
            "assumption_when_missing": r.thrust_assumption,
            "input_time_s": {k: round(v, 6) for k, v in sorted(inp.time_s.items())},
            "no_thrust_in_log": not info.thrust_source,
        },
        "position_samples": {
            "used": used,
            "rejected": rejected,
            "first_time_s": cols["time_s"][0] if used else None,
            "last_time_s": cols["time_s"][-1] if used else None,
            "span_s": round(cols["elapsed_s"][-1] - cols["elapsed_s"][0], 6) if used else 0.0,
            "median_period_s": _median_period(cols["time_boot_ms"]),
        },
        "resets": {v: sum(1 for _, why in restarts if why == v) for v in ("first", "gap", "reboot")}
        | {"observer_error": observer_errors},
        "damaged_time_dropped": dict(sorted(time_jumps.items())),
        "reboots": [{"at_elapsed_s": round(e, 3), "time_boot_ms": [a, b]} for e, a, b in clock.reboots],
        "gaps": {
            "count": len(gaps),
            "max_s": max((g for _, g in gaps), default=0.0),
            "first": [{"at_elapsed_s": a, "length_s": g} for a, g in gaps[:20]],
        },
        "disturbance": disturbance_stats(stat_rows, mass, r.warmup_s),
    }
    if info.vehicle_name in ("sub", "plane", "rover"):
        summary["notes"].append(
            f"the vehicle is an ArduPilot {info.vehicle_name}: the multirotor model (thrust along body -z "
            "against gravity) does not describe it, so sigma^ is only the residual acceleration"
        )
    if not info.thrust_source:
        summary["notes"].append(
            f"no thrust in this log: the applied force is assumed ({r.thrust_assumption}; "
            "see thrust.input_time_s)"
        )
    end_s = clock.elapsed_s(clock.max_ms) if clock.max_ms is not None else 0.0
    mode_spans = [(t, spans[k + 1][0] if k + 1 < len(spans) else end_s, m) for k, (t, m) in enumerate(spans)]
    return ReplayResult(info, cols, summary, mode_spans, restarts, [e for e, _, _ in clock.reboots])


def _position_count(info: LogInfo) -> int:
    c = info.message_counts
    return (
        c.get("LOCAL_POSITION_NED", 0)
        + c.get("XKF1", 0)
        + c.get("NKF1", 0)
        + c.get("vehicle_local_position", 0)
    )


def _median_period(times_ms: list[int]) -> float | None:
    d = sorted(b - a for a, b in zip(times_ms, times_ms[1:], strict=False) if b > a)
    return d[len(d) // 2] * 1e-3 if d else None
