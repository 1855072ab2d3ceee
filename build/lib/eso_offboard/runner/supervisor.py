"""The supervisor: a pure state machine deciding whether the loop may command at all.

It is driven by events (heartbeat, accepted sample, parameter check, command result, operator
request) and by :meth:`Supervisor.tick`, every call carrying ``now_s`` from a monotonic clock
(QUALITY.md R13): it owns no clock, no socket, no task, so every failsafe rule is testable on an
injected clock. It answers with :class:`Action` s for the runner to carry out and exposes
``streaming`` (setpoints may be sent now) and ``tracking`` (follow the trajectory, else hover).

States and rules (QUALITY.md R5-R9)::

    WAIT_VEHICLE -> WAIT_ESTIMATE -> [TAKING_OFF] -> PRESTREAM --(>= prestream_s, preconditions)-->
        ENGAGING (mode requested) or WAIT_PILOT  --(mode shows OFFBOARD/GUIDED)--> ENGAGED -> DONE

- streaming starts in PRESTREAM (hover at the point where it began) and lasts >= prestream_s
  before any mode request; preconditions (armed, fresh estimate, parameters) are checked right
  before it, unmet -> no request and a message saying what to change (R8);
- ENGAGED and the mode leaves OFFBOARD/GUIDED -> streaming stops at once, never re-requested (R6);
- position older than stale_s -> stop using it, stop streaming, hand-back requested once (R5);
- vehicle reboot or heartbeat lost for heartbeat_lost_s -> observer reset, disengaged; engaging
  again needs :meth:`request_engage` (R7);
- :meth:`request_stop` (signal, exception, end of trajectory) -> hand-back once, streaming off (R9).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import Enum

from eso_offboard.core.vec3 import Vec3
from eso_offboard.runner.adapters import ArduPilotAdapter, ParamCheck, Px4Adapter
from eso_offboard.samples import ModeSample, PositionSample

log = logging.getLogger(__name__)


class State(Enum):
    WAIT_VEHICLE = "wait_vehicle"
    WAIT_ESTIMATE = "wait_estimate"
    TAKING_OFF = "taking_off"
    PRESTREAM = "prestream"
    WAIT_PILOT = "wait_pilot"
    ENGAGING = "engaging"
    ENGAGED = "engaged"
    IDLE = "idle"  # disengaged after a fault or a mode change: only request_engage() leaves it
    REFUSED = "refused"
    DONE = "done"


class ActionKind(Enum):
    TAKEOFF = "takeoff"  # run the adapter's arm + take-off commands
    ENGAGE = "engage"  # request OFFBOARD / GUIDED
    HANDBACK = "handback"  # request hold / land
    RESET_OBSERVER = "reset_observer"


@dataclass(frozen=True, slots=True)
class Action:
    kind: ActionKind
    reason: str = ""


@dataclass(frozen=True, slots=True)
class SupervisorConfig:
    auto_engage: bool = False  # request the mode ourselves; else wait for the pilot to switch
    auto_arm: bool = False  # arm and take off ourselves (SITL / mock only)
    takeoff_alt_m: float = 2.0
    prestream_s: float = 1.0
    prestream_margin_s: float = 0.25  # the first setpoint leaves on the next tick; autopilot clocks
    stale_s: float = 0.2
    heartbeat_lost_s: float = 3.0
    engage_timeout_s: float = 3.0
    takeoff_timeout_s: float = 30.0
    precondition_timeout_s: float = 10.0


_STREAMING = (State.PRESTREAM, State.WAIT_PILOT, State.ENGAGING, State.ENGAGED)
_COMMANDING = (State.ENGAGING, State.ENGAGED)


class Supervisor:
    def __init__(self, adapter: Px4Adapter | ArduPilotAdapter, config: SupervisorConfig) -> None:
        self.adapter = adapter
        self.cfg = config
        self.state = State.WAIT_VEHICLE
        self.reason = ""  # why we are in the current state (for refusals and disengagements)
        self.params: ParamCheck | None = None
        self.mode: ModeSample | None = None
        self.last_heartbeat_s: float | None = None
        self.last_sample: PositionSample | None = None
        self.last_sample_s: float | None = None
        self.hover_pos_ned_m: Vec3 | None = None
        self.track_t0_s: float | None = None
        self.ever_engaged = False
        self.handbacks = 0
        self.engage_requests = 0
        self._since_s = 0.0
        self._takeoff_ground_z: float | None = None
        self._waiting_reason = ""
        self._hb_lost = False
        self.messages: list[str] = []  # user-facing refusals and disengagements, in order

    @property
    def _prestream_s(self) -> float:
        return self.cfg.prestream_s + self.cfg.prestream_margin_s

    # -- outputs ---------------------------------------------------------------------------
    @property
    def streaming(self) -> bool:
        return self.state in _STREAMING

    @property
    def tracking(self) -> bool:
        return self.state is State.ENGAGED

    def track_time_s(self, now_s: float) -> float:
        return 0.0 if self.track_t0_s is None else now_s - self.track_t0_s

    def fresh(self, now_s: float) -> bool:
        return self.last_sample_s is not None and now_s - self.last_sample_s <= self.cfg.stale_s

    # -- helpers ---------------------------------------------------------------------------
    def _go(self, state: State, now_s: float, reason: str = "") -> None:
        if state is not self.state:
            log.info("supervisor: %s -> %s %s", self.state.value, state.value, reason)
        self.state, self.reason, self._since_s = state, reason, now_s
        if state in (State.REFUSED, State.IDLE) and reason:
            self.messages.append(reason)
        if state is State.ENGAGED:
            self.ever_engaged = True
            self.track_t0_s = now_s

    def _handback(self, now_s: float, reason: str, state: State) -> list[Action]:
        """Hand back once per engagement and stop streaming."""
        self._go(state, now_s, reason)
        self.handbacks += 1
        return [Action(ActionKind.HANDBACK, reason)]

    def _disengage(self, now_s: float, reason: str, handback: bool) -> list[Action]:
        if self.state in _COMMANDING:
            return self._handback(now_s, reason, State.IDLE) if handback else self._idle(now_s, reason)
        if self.ever_engaged or self.state is State.IDLE:
            return self._idle(now_s, reason)
        self._go(State.WAIT_ESTIMATE, now_s, reason)
        return []

    def _idle(self, now_s: float, reason: str) -> list[Action]:
        self._go(State.IDLE, now_s, reason)
        return []

    def preconditions(self, now_s: float) -> list[str]:
        """What stops an engage request now (empty: may engage)."""
        missing: list[str] = []
        if self.params is None:
            missing.append("parameters not read yet")
        elif self.params.problems:
            missing.extend(self.params.problems)
        if self.mode is None or not self.mode.armed:
            missing.append("vehicle disarmed: arm it (or pass --auto-arm on SITL / the mock)")
        if not self.fresh(now_s):
            missing.append(f"no position estimate in the last {self.cfg.stale_s * 1000:.0f} ms")
        if self.state in (State.PRESTREAM, State.WAIT_PILOT) and now_s - self._since_s < self._prestream_s:
            missing.append(f"setpoints streamed for less than {self.cfg.prestream_s:g} s")
        return missing

    # -- events ----------------------------------------------------------------------------
    def on_heartbeat(self, mode: ModeSample, now_s: float) -> list[Action]:
        self.mode, self.last_heartbeat_s, self._hb_lost = mode, now_s, False
        if self.state is State.WAIT_VEHICLE:
            self._go(State.WAIT_ESTIMATE, now_s)
        engaged_mode = self.adapter.is_engaged(mode)
        if self.state is State.ENGAGED and not engaged_mode:
            # R6: the pilot or the autopilot took over; stop at once and never ask again.
            return self._idle(
                now_s,
                f"mode changed to {self.adapter.mode_name(mode)} while engaged: "
                "stopped streaming, not re-engaging",
            )
        if self.state in (State.ENGAGING, State.WAIT_PILOT) and engaged_mode:
            self._go(State.ENGAGED, now_s)
        return []

    def on_params(self, check: ParamCheck, now_s: float) -> list[Action]:
        self.params = check
        if check.problems and self.state not in (State.DONE,):
            reason = "refusing to engage: " + "; ".join(check.problems)
            self._go(State.REFUSED, now_s, reason)
        return []

    def on_position(self, sample: PositionSample, now_s: float, reboot: bool = False) -> list[Action]:
        """An accepted sample (``reboot``: its time went back, the autopilot restarted)."""
        actions: list[Action] = []
        if reboot:
            actions.append(Action(ActionKind.RESET_OBSERVER, "vehicle reboot"))
            reason = (
                "vehicle rebooted (time_boot_ms went back): observer reset, disengaged; "
                "re-engage needs an explicit request"
            )
            actions += self._disengage(now_s, reason, handback=False)
        self.last_sample, self.last_sample_s = sample, now_s
        return actions

    def on_engage_result(self, accepted: bool | None, now_s: float) -> list[Action]:
        if self.state is not State.ENGAGING:
            return []
        if accepted:
            self._go(State.ENGAGED, now_s)
            return []
        if accepted is False:
            name = self.adapter.engaged_mode_name
            self._go(State.REFUSED, now_s, f"the vehicle rejected the {name} request")
        return []

    def on_takeoff_failed(self, reason: str, now_s: float) -> list[Action]:
        if self.state is State.TAKING_OFF:
            self._go(State.REFUSED, now_s, f"take-off failed: {reason}")
        return []

    def request_engage(self, now_s: float) -> list[Action]:
        """Explicit operator request (the only way out of IDLE)."""
        if self.state is State.IDLE:
            self.ever_engaged = False
            self._go(State.WAIT_ESTIMATE, now_s, "engage requested")
        return []

    def request_stop(self, now_s: float, reason: str) -> list[Action]:
        """Signal, exception or end of the run: hand back once if commanding, stop streaming."""
        if self.state is State.DONE:
            return []
        if self.state in _COMMANDING:
            return self._handback(now_s, reason, State.DONE)
        self._go(State.DONE, now_s, reason)
        return []

    # -- time ------------------------------------------------------------------------------
    def tick(self, now_s: float) -> list[Action]:
        cfg = self.cfg
        st = self.state
        if st in (State.DONE, State.REFUSED):
            return []
        actions: list[Action] = []
        if self.last_heartbeat_s is not None and now_s - self.last_heartbeat_s > cfg.heartbeat_lost_s:
            if self._hb_lost or st is State.WAIT_VEHICLE:
                return []
            self._hb_lost = True
            reason = (
                f"vehicle heartbeat lost for {cfg.heartbeat_lost_s:g} s: observer reset, "
                "disengaged; re-engage needs an explicit request"
            )
            actions = [Action(ActionKind.RESET_OBSERVER, "heartbeat lost")]
            if st in _COMMANDING:
                actions += self._handback(now_s, reason, State.IDLE)
            elif self.ever_engaged or st is State.IDLE:
                self._idle(now_s, reason)
            else:
                self._go(State.WAIT_VEHICLE, now_s, reason)
            return actions
        if st in _STREAMING and not self.fresh(now_s):
            age = "never" if self.last_sample_s is None else f"{(now_s - self.last_sample_s) * 1000:.0f} ms"
            return self._disengage(
                now_s,
                f"position estimate stale ({age} old, limit {cfg.stale_s * 1000:.0f} ms): stopped streaming",
                handback=True,
            )
        if st is State.WAIT_ESTIMATE and self.fresh(now_s) and self.params is not None and self.mode:
            assert self.last_sample is not None
            if cfg.auto_arm and not self.mode.armed:
                self._takeoff_ground_z = self.last_sample.pos_ned_m[2]
                self._go(State.TAKING_OFF, now_s)
                return [Action(ActionKind.TAKEOFF)]
            self._start_prestream(now_s)
        elif st is State.TAKING_OFF:
            s = self.last_sample
            if s is not None and self._takeoff_ground_z is not None and self.fresh(now_s):
                climbed = self._takeoff_ground_z - s.pos_ned_m[2]
                settled = climbed >= cfg.takeoff_alt_m - 0.5 and abs(s.vel_ned_m_s[2]) < 0.5
                finished = (
                    climbed >= 1.0 and self.mode is not None and self.adapter.takeoff_complete(self.mode)
                )
                if settled or finished:
                    self._start_prestream(now_s)
            if self.state is State.TAKING_OFF and now_s - self._since_s > cfg.takeoff_timeout_s:
                self._go(
                    State.REFUSED,
                    now_s,
                    f"take-off did not reach {cfg.takeoff_alt_m:g} m within {cfg.takeoff_timeout_s:g} s",
                )
        elif st is State.PRESTREAM and now_s - self._since_s >= self._prestream_s:
            if self.mode is not None and self.adapter.is_engaged(self.mode):
                self._go(State.ENGAGED, now_s)  # e.g. ArduPilot already in GUIDED after our take-off
            elif not cfg.auto_engage:
                self._go(
                    State.WAIT_PILOT,
                    now_s,
                    f"streaming; waiting for the pilot to switch to {self.adapter.engaged_mode_name}",
                )
                self._since_s -= self._prestream_s  # the stream has already run that long
            else:
                missing = self.preconditions(now_s)
                if not missing:
                    self._go(State.ENGAGING, now_s)
                    self.engage_requests += 1
                    return [Action(ActionKind.ENGAGE)]
                text = "not engaging: " + "; ".join(missing)
                if text != self._waiting_reason:
                    self._waiting_reason = text
                    log.warning(text)
                if now_s - self._since_s > cfg.precondition_timeout_s:
                    self._go(State.REFUSED, now_s, text)
        elif st is State.ENGAGING and now_s - self._since_s > cfg.engage_timeout_s:
            self._go(
                State.REFUSED,
                now_s,
                f"{self.adapter.engaged_mode_name} not confirmed within "
                f"{cfg.engage_timeout_s:g} s of the request",
            )
        return actions

    def _start_prestream(self, now_s: float) -> None:
        assert self.last_sample is not None
        self.hover_pos_ned_m = self.last_sample.pos_ned_m
        self._go(State.PRESTREAM, now_s)
