"""The replay engine: a log's samples through the stages of the live loop, offline.

reader -> gate -> input -> observer step -> row sink, and a summary builder:

- the *reader* (:mod:`eso_offboard.replay.readers`) yields the samples the live link would have
  yielded, streaming; damaged time stamps are dropped by looking one sample ahead
  (:func:`~eso_offboard.replay.clock.flag_time_outliers`) and reboots are found on the vehicle
  clock (:class:`~eso_offboard.replay.clock.BootClock`);
- the *gate* (:class:`~eso_offboard.samples.SampleGate`) accepts or rejects each position
  sample and says when the observer restarts (first sample, gap, reboot);
- the *input* (:class:`~eso_offboard.replay.inputs.LoggedInput`) turns attitude and thrust
  samples into the applied acceleration ``tau/M``, handed to the observer step's input
  accumulator (eq. 8 takes its mean over each update interval);
- the *observer step* (:class:`ObserverStep`) is the core control loop with an external input:
  it advances the ESO (eqs. 8-9) and, with ``replay.reference``, gives the controller's
  open-loop command (eq. 23, saturated);
- the *row sink* (:mod:`eso_offboard.replay.sinks`) takes one row per accepted sample;
- the *summary* (:mod:`eso_offboard.replay.summary`) is built from counters kept on the way.

Everything runs on the log's own clock (``time_boot_ms``): no wall clock, one pass in log order,
so the same input always gives the same output. Memory does not grow with the log except for
the packed statistics (:mod:`eso_offboard.replay.stats`) and what a sink keeps.

Restarts: the first accepted sample, a gap longer than ``gate.gap_reset_s`` and a reboot
re-initialise the observer from the measurement; the disturbance statistics skip
``replay.warmup_s`` after each restart.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from eso_offboard.autopilot import Autopilot, lookup, registered
from eso_offboard.columns import NED, QUAT, column, columns
from eso_offboard.config import Config
from eso_offboard.core.loop import InputAccumulator, Observer, Setpoint
from eso_offboard.core.setpoint import ThrustModel, body_z_ned
from eso_offboard.core.trajectories import Trajectory
from eso_offboard.core.vec3 import Vec3
from eso_offboard.factory import build_loop, build_thrust_model, build_trajectory
from eso_offboard.replay import modes
from eso_offboard.replay.clock import BootClock, flag_time_outliers, time_outliers
from eso_offboard.replay.inputs import LoggedInput
from eso_offboard.replay.readers.base import LandedSample, LogData, LogInfo
from eso_offboard.replay.readers.registry import position_messages
from eso_offboard.replay.sinks import ColumnSink, RowSink
from eso_offboard.replay.summary import Tally, build_summary
from eso_offboard.replay.timeline import FlightTimeline
from eso_offboard.samples import (
    AttitudeSample,
    ModeSample,
    PositionSample,
    SampleGate,
    ThrustSample,
)

__all__ = ["BASE_COLUMNS", "REFERENCE_COLUMNS", "ReplayResult", "replay", "time_outliers"]

AXES = NED
BASE_COLUMNS = (
    ["time_boot_ms", column("time", unit="s"), column("elapsed", unit="s"), "boot", "segment", "event"]
    + columns("pos", "m") + columns("vel", "m_s")
    + columns("sigma", "m_s2") + columns("force_dist", "N")
    + columns("pos_residual", "m") + columns("vel_residual", "m_s")
    + columns("accel_input", "m_s2") + ["input", "mode", "armed"]
)  # fmt: skip
REFERENCE_COLUMNS = columns("ref_pos", "m") + columns("cmd_force", "N") + ["cmd_thrust", "cmd_tilt_deg"]
# after the CSV's columns, for sinks that want the state the input came from (the dataset): the
# latest attitude (NED -> FRD, NaN without one) and logged thrust (normalised, NaN without one)
STATE_COLUMNS = columns("q", axes=QUAT) + ["thrust"]
_NO_Q = (math.nan,) * 4


@dataclass(slots=True)
class ReplayResult:
    """One replayed log: the per-log summary, the mode spans for plots, and the table when the
    sink kept it (:class:`~eso_offboard.replay.sinks.ColumnSink`)."""

    info: LogInfo
    summary: dict[str, Any]
    columns: dict[str, list[Any]] = field(default_factory=dict)
    mode_spans: list[tuple[float, float, str]] = field(default_factory=list)  # elapsed_s
    restarts: list[tuple[float, str]] = field(default_factory=list)  # elapsed_s, reason
    reboots: list[float] = field(default_factory=list)  # elapsed_s

    @property
    def usable(self) -> bool:
        return self.summary["status"] == "ok"


def _autopilots(info: LogInfo) -> tuple[Autopilot, ...]:
    """The module of the log's autopilot; every registered one when the log does not say (their
    parameter names do not overlap); none for an autopilot no module describes."""
    if info.autopilot is None:
        return registered()
    module = lookup(info.autopilot)
    return () if module is None else (module,)


def hover_thrust_for(info: LogInfo, cfg: Config) -> tuple[float, str]:
    """The hover thrust to interpret the log's thrust with, and where it comes from: the
    autopilot module's prior (``Autopilot.hover_prior``, the rule the live start-up check
    uses), else the config's."""
    if cfg.replay.hover_thrust_from_log:
        problem = None
        for module in _autopilots(info):
            prior = module.hover_prior(info.params)
            if prior.value is not None:
                return prior.value, f"log {prior.source}"
            problem = problem or prior.problem
        if problem is not None:
            return cfg.vehicle.hover_thrust, f"config vehicle.hover_thrust (log {problem})"
    return cfg.vehicle.hover_thrust, "config vehicle.hover_thrust"


def mass_for(info: LogInfo, cfg: Config) -> tuple[float, str]:
    """The mass the disturbance force ``M sigma^`` is given with, and where it comes from (the
    autopilot's mass parameters, ``Autopilot.mass_param_names``; flight firmware logs carry none
    as a rule)."""
    for module in _autopilots(info):
        for key in module.mass_param_names:
            if 0.0 < info.params.get(key, 0.0) < 1e4:
                return info.params[key], f"log {key}"
    return cfg.vehicle.mass_kg, "config vehicle.mass_kg (the log has no mass parameter)"


def replay_thrust_model(info: LogInfo, cfg: Config, hover: float, mass_kg: float) -> ThrustModel:
    """The thrust model the log's thrust is read with: the log's hover thrust, thrust-linear
    (PX4 and ArduPilot linearise at the motors), ArduPilot's angle boost where it applies."""
    return replace(
        build_thrust_model(cfg),
        hover_thrust=hover,
        thr_mdl_fac=0.0,
        angle_boost=info.thrust_meaning == "normalized_angle_boost",
        mass_kg=mass_kg,
    )


class ObserverStep:
    """The core loop (:class:`~eso_offboard.core.loop.ControlLoop` with ``eso_input =
    "external"``) as the replay drives it: the applied input set from the log
    (:meth:`set_input`), one sample per accepted position (:meth:`on_sample`, restarting the ESO
    from the measurement where the gate says so), and with a ``reference`` the loop's open-loop
    command, the reference anchored where each segment starts. The mean input of each update is
    kept alongside (the same :class:`~eso_offboard.core.loop.InputAccumulator`) for the rows."""

    def __init__(self, cfg: Config, model: ThrustModel, reference: Trajectory | None) -> None:
        if cfg.observer.kind == "none":
            raise ValueError("observer.kind is 'none': the replay needs an observer (holder or linear)")
        loop_cfg = replace(cfg.loop, eso_input="external", predict=False, ramp_s=0.0)
        self.loop = build_loop(replace(cfg, loop=loop_cfg), observe=True, thrust_model=model)
        self.loop.trajectory = None  # no command unless asked (reference)
        self.reference = reference
        self.mean = InputAccumulator()
        self.setpoint: Setpoint | None = None

    @property
    def observer(self) -> Observer:
        obs = self.loop.observer
        assert obs is not None
        return obs

    @property
    def observer_errors(self) -> int:
        return self.loop.observer_errors

    def set_input(self, t_s: float, accel_ned_m_s2: Vec3) -> None:
        self.loop.set_input(t_s, accel_ned_m_s2)
        self.mean.set(t_s, accel_ned_m_s2)

    def on_sample(self, s: PositionSample, t_s: float, *, restart: bool) -> Vec3:
        """Advance the observer to ``s`` at ``t_s``; returns the mean input it was given."""
        u = self.mean.take_mean(t_s)
        if restart and self.reference is not None:
            self.loop.track(self.reference, s.pos_ned_m, t_s, 0.0, ramp_s=0.0)
        self.setpoint = self.loop.on_sample(s, t_s, restart=restart)
        return u

    @property
    def sigma_m_s2(self) -> Vec3:
        return self.loop.sigma_m_s2

    def command(self) -> list[Any]:
        """``ref_pos``, the saturated force, thrust and tilt of the last sample's setpoint
        (REFERENCE_COLUMNS; empty cells when the loop gave no valid setpoint)."""
        sp = self.setpoint
        if sp is None or not sp.valid or sp.ref is None:
            return [""] * len(REFERENCE_COLUMNS)
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, body_z_ned(sp.q_wxyz)[2]))))
        return [*sp.ref.pos_ned_m, *sp.force_sat_ned_n, sp.thrust, tilt]


def replay(
    data: LogData, cfg: Config, sink: RowSink | None = None, progress: Callable[[int], None] | None = None
) -> ReplayResult:
    """Run the stages over a log (module docstring). Rows go to ``sink`` (default: kept in
    memory as ``result.columns``), with the columns :data:`BASE_COLUMNS`, then
    :data:`REFERENCE_COLUMNS` with ``replay.reference``, then :data:`STATE_COLUMNS`; the
    caller commits or aborts the sink (the summary's status
    says whether the log was usable). ``progress(samples_done)`` is called now and then."""
    info, r = data.info, cfg.replay
    hover, hover_src = hover_thrust_for(info, cfg)
    mass = mass_for(info, cfg)
    model = replay_thrust_model(info, cfg, hover, mass[0])
    step = ObserverStep(cfg, model, build_trajectory(cfg) if r.reference else None)
    gate = SampleGate(cfg.gate, recorded=r.jumps)  # a recorded flight: the log's own speeds
    inp = LoggedInput(model, r.thrust_assumption, r.attitude_timeout_s, r.thrust_timeout_s)
    keep = sink is None
    out: RowSink = ColumnSink() if sink is None else sink
    names = BASE_COLUMNS + (REFERENCE_COLUMNS if r.reference else []) + STATE_COLUMNS
    out.open(names)
    clock = BootClock(round(cfg.gate.reboot_back_s * 1000.0), round(r.max_time_jump_s * 1000.0))
    tally = Tally(flight=FlightTimeline(info.vehicle_name, info.format))
    mode: ModeSample | None = None
    mode_label, armed = "unknown", ""
    spans: list[tuple[float, str]] = []  # (elapsed_s, mode label) at each mode change
    segment = seg_start_ms = 0
    prev_ms = 0
    vehicle, warmup_s, reference = info.vehicle_name, r.warmup_s, r.reference
    try:
        for i, (s, outlier) in enumerate(flag_time_outliers(data.samples, clock.back_ms)):
            if progress is not None and i & 4095 == 0:
                progress(i)
            t_ms = s.time_boot_ms
            event = "jump" if outlier else clock.see(t_ms)
            if event == "jump":
                tally.time_jumps[type(s).__name__] += 1
                continue
            if event == "reboot":
                inp.forget_after(t_ms)
            kind = type(s)
            if kind is AttitudeSample or kind is ThrustSample:
                if kind is AttitudeSample:
                    inp.att = s  # type: ignore[assignment]
                elif math.isfinite(s.thrust):  # type: ignore[union-attr]
                    inp.thr = s  # type: ignore[assignment]
                else:
                    continue
                t_s = clock.elapsed_s(t_ms)
                step.set_input(t_s, inp.update(t_ms, t_s)[0])
                continue
            if kind is ModeSample:
                mode = s  # type: ignore[assignment]
                mode_label = modes.describe(vehicle, mode)
                armed = int(mode.armed)
                if not spans or spans[-1][1] != mode_label:
                    spans.append((clock.elapsed_s(t_ms), mode_label))
                tally.flight.mode(clock.elapsed_s(t_ms), mode, mode_label)
                continue
            if kind is LandedSample:
                tally.flight.landed(clock.elapsed_s(t_ms), s.landed)  # type: ignore[union-attr]
                continue
            verdict = gate.check(s)  # type: ignore[arg-type]
            if not verdict.accepted:
                continue
            elapsed_s = clock.elapsed_s(t_ms)
            restart = verdict.restarts
            if restart:
                if verdict.value == "gap" and tally.used:
                    tally.gap(elapsed_s, (t_ms - prev_ms) * 1e-3)
                segment += 1
                seg_start_ms = t_ms
                tally.restarts.append((elapsed_s, verdict.value))
                inp.restart(elapsed_s)
                now, label = inp.update(t_ms, elapsed_s)
                step.on_sample(s, elapsed_s, restart=True)  # type: ignore[arg-type]
                accel = now
            else:
                errors = step.observer_errors
                accel = step.on_sample(s, elapsed_s, restart=False)  # type: ignore[arg-type]
                if step.observer_errors != errors:
                    seg_start_ms = t_ms
                now, label = inp.update(t_ms, elapsed_s)
            step.set_input(elapsed_s, now)
            prev_ms = t_ms
            obs = step.observer
            sig = obs.sigma_m_s2
            m = mass[0]
            row: list[Any] = [
                t_ms, t_ms * 1e-3, elapsed_s, clock.boot, segment, verdict.value,
                *s.pos_ned_m, *s.vel_ned_m_s, *sig, m * sig[0], m * sig[1], m * sig[2],  # type: ignore[union-attr]
                *obs.pos_residual_m, *obs.vel_residual_m_s, *accel, label, mode_label, armed,
            ]  # fmt: skip
            if reference:
                row += step.command()
            att, thr = inp.att, inp.thr
            row += att.q_wxyz if att is not None else _NO_Q
            row.append(thr.thrust if thr is not None else math.nan)
            out.add(row)
            tally.row(t_ms, elapsed_s)
            tally.flight.position(-s.pos_ned_m[2])  # type: ignore[union-attr]
            if (t_ms - seg_start_ms) * 1e-3 >= warmup_s:
                tally.stats.add(mode_label, mode is not None and mode.armed, sig)
    except BaseException:
        out.abort()
        raise
    rejected = {
        v.value: n for v, n in sorted(gate.counts.items(), key=lambda kv: kv[0].value) if not v.accepted
    }
    thrust = {
        "source": info.thrust_source or None,
        "meaning": info.thrust_meaning or None,
        "hover_thrust": hover,
        "hover_thrust_source": hover_src,
        "assumption_when_missing": r.thrust_assumption,
        "input_time_s": {k: round(v, 6) for k, v in sorted(inp.time_s.items())},
        "no_thrust_in_log": not info.thrust_source,
    }
    end_s = clock.elapsed_s(clock.max_ms) if clock.max_ms is not None else 0.0
    summary = build_summary(
        info, tally, rejected, clock=clock, observer_errors=step.observer_errors, thrust=thrust, mass=mass,
        warmup_s=warmup_s, position_messages=position_messages(), end_s=end_s,
    )  # fmt: skip
    mode_spans = [(t, spans[k + 1][0] if k + 1 < len(spans) else end_s, m) for k, (t, m) in enumerate(spans)]
    return ReplayResult(
        info,
        summary,
        out.columns if keep else {},  # type: ignore[attr-defined]
        mode_spans,
        tally.restarts,
        [e for e, _, _ in clock.reboots],
    )
