"""The supervisor: a pure state machine that makes every mode and reference decision.

It is driven by events (heartbeat, any message from the vehicle, accepted sample, parameter check,
command result, operator request) and by :meth:`Supervisor.tick`, every call carrying ``now_s``
from a monotonic clock: it owns no clock, no socket, no task, so every failsafe rule is testable on
an injected clock. It answers with :class:`Action` s that the runner carries out (send a command,
hold here, track from there, (re)start or reset the observer) and exposes ``streaming`` (setpoints
may be sent now). The runner decides nothing itself.

States::

    WAIT_VEHICLE -> WAIT_ESTIMATE -> [TAKING_OFF] -> PRESTREAM --(>= prestream_s, preconditions)-->
        ENGAGING (mode requested) or WAIT_PILOT  --(mode shows OFFBOARD/GUIDED)--> ENGAGED -> DONE

Rules:

- streaming starts in PRESTREAM, holding the point where it began (``HOLD``), for at least
  ``prestream_s`` before any mode request (waiting for the pilot, the hold follows the vehicle,
  which the pilot may be flying anywhere); preconditions (armed, fresh estimate, parameters) are
  checked right before it; unmet, no request is sent and a message says what to change;
- entering ENGAGED restarts the observer (``START_ESTIMATION``: our setpoints fly from now on) and
  starts the trajectory from the hover point (``TRACK``), once ``track_gate(now)`` allows;
  after ``duration_s`` of tracking the run ends with a hand-back;
- the mode leaves OFFBOARD/GUIDED while engaged: streaming stops at once, never re-requested;
- a position older than ``stale_s`` (dated by the loop): stop streaming, hand back once;
- a measured position outside the fence by more than its margin: hand back once;
- a vehicle reboot, or no message from the vehicle for ``link_lost_s``: observer reset,
  disengaged; engaging again needs :meth:`request_engage`. No HEARTBEAT for ``mode_lost_s``
  (the mode is unknown): hand back;
- another source sending offboard setpoints to the vehicle: refuse to engage, or hand back;
- a parameter check with a problem (:meth:`on_params`, at start-up or whenever the vehicle
  reports a checked parameter): refuse to engage, or hand back;
- :meth:`request_stop` (signal, exception, end of trajectory): hand back once, streaming off;
  :meth:`release`: streaming off without a hand-back (a planner asked for another mode);
- ``engage = "request"``: after the prestream, streaming waits (as for the pilot) until
  :meth:`request_engage` (the Python API, a planner's mode request through the proxy), which
  then engages under the same preconditions; unmet, the request is refused with the reason and
  streaming goes on. :meth:`request_takeoff` arms and takes off on request (SITL / mock only);
- ``engage = "request"``: the vehicle in OFFBOARD/GUIDED without our request (an ArduPilot
  planner's take-off asks for GUIDED on the ground, as MAVSDK's does) is not an engagement, and
  while waiting nothing is streamed to it (:attr:`paused`); nor ever to an autopilot that needs
  no prestream (ArduPilot: a planner may switch to GUIDED at any moment, seen only at the next
  heartbeat). ArduPilot flies SET_ATTITUDE_TARGET in GUIDED at once
  (``ArduCopter/mode_guided.cpp``, ``angle_control_run``: a positive thrust on the ground even
  starts a take-off), so our hold setpoints would take the vehicle from its own controller.
  :meth:`request_engage` engages from that mode as from any other (the mode request is sent
  again, the stream starts from where the vehicle is);
- a live reference (``reference_timeout_s`` set): once tracking, no new reference
  (:meth:`on_reference`) for ``reference_timeout_s``: hand back once.

Verdicts are typed: every refusal, engagement, take-off, hand-back and release is an
:data:`Event` (:class:`Refused`, :class:`Engaged`, :class:`TookOff`, :class:`HandedBack`,
:class:`Released`, and :class:`Transition` for every state change) carrying a :class:`Reason`;
they go to ``events`` and to the ``on_event`` callback as they happen, so a request's caller
learns its answer at once (:class:`~eso_offboard.runner.session.Session`). Their ``text`` is for
humans and ground stations only (``messages``, ``transitions``); code decides on the types.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from eso_offboard.autopilot import Autopilot, CommandResult, ParamCheck
from eso_offboard.core.fence import Fence, FenceConfig
from eso_offboard.core.params import bounded
from eso_offboard.core.vec3 import Vec3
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
    TAKEOFF = "takeoff"  # run the autopilot's arm + take-off commands
    ENGAGE = "engage"  # request OFFBOARD / GUIDED
    HANDBACK = "handback"  # request hold / land (``Action.handback``)
    RESET_OBSERVER = "reset_observer"  # forget the loop's observer, samples and gate history
    START_ESTIMATION = "start_estimation"  # our setpoints fly now: (re)start the observer
    HOLD = "hold"  # hover at ``Action.pos_ned_m``
    TRACK = "track"  # fly the trajectory from ``Action.pos_ned_m``, its clock starting now


@dataclass(frozen=True, slots=True)
class Action:
    kind: ActionKind
    reason: str = ""
    pos_ned_m: Vec3 | None = None
    handback: str = ""
    altitude_m: float | None = None  # TAKEOFF: the altitude requested (None: the configured one)


class Request(Enum):
    """What an operator or planner asked for (a :class:`Refused` says which it answers)."""

    ENGAGE = "engage"
    TAKEOFF = "takeoff"


class Reason(Enum):
    """Why a request was refused or an engagement ended."""

    PRECONDITIONS = "preconditions"  # armed, estimate, parameters, prestream, fence, other senders
    PARAMETERS = "parameters"  # the parameter check found a problem (at start-up or while engaged)
    VEHICLE_REJECTED = "vehicle_rejected"  # the mode request was answered with a refusal
    NOT_CONFIRMED = "not_confirmed"  # the mode did not show within engage_timeout_s
    PRECONDITION_TIMEOUT = "precondition_timeout"  # engage = "auto": never became possible
    BUSY = "busy"  # the supervisor's state does not take the request
    ARMED = "armed"  # take-off: armed already
    NO_ESTIMATE = "no_estimate"  # take-off: no fresh position
    TAKEOFF_FAILED = "takeoff_failed"
    TAKEOFF_TIMEOUT = "takeoff_timeout"
    STOPPED = "stopped"  # request_stop: signal, exception, API exit
    FINISHED = "finished"  # the trajectory's duration is over
    MODE_CHANGED = "mode_changed"  # the pilot or the autopilot left the engaged mode
    RELEASED = "released"  # a planner asked the vehicle for another mode (release)
    STALE = "stale"
    FENCE = "fence"
    LINK_LOST = "link_lost"
    MODE_LOST = "mode_lost"
    REBOOT = "reboot"
    OTHER_SENDER = "other_sender"
    REFERENCE_TIMEOUT = "reference_timeout"
    LAND = "land"  # the requester's target is on the ground: handed to the autopilot's landing
    MODE_REFUSED = "mode_refused"  # the vehicle refused the mode the requester asked for
    TIMEOUT = "timeout"  # the requester gave up waiting for an answer


@dataclass(frozen=True, slots=True)
class Refused:
    """``request`` will not be carried out (the supervisor keeps going; ask again if it may)."""

    request: Request
    reason: Reason
    text: str
    t_s: float


@dataclass(frozen=True, slots=True)
class Engaged:
    """Our setpoints fly and the reference has started (``tracking``)."""

    t_s: float


@dataclass(frozen=True, slots=True)
class TookOff:
    """The requested take-off reached its altitude: streaming hover setpoints."""

    t_s: float


@dataclass(frozen=True, slots=True)
class HandedBack:
    """Streaming stopped and the hand-back (``handback``: hold / land) was requested."""

    reason: Reason
    text: str
    handback: str
    t_s: float


@dataclass(frozen=True, slots=True)
class Released:
    """Streaming stopped without a hand-back (someone else chose the mode, or none can be asked)."""

    reason: Reason
    text: str
    t_s: float


@dataclass(frozen=True, slots=True)
class Transition:
    """Any state change."""

    old: State
    new: State
    text: str
    t_s: float


Event = Refused | Engaged | TookOff | HandedBack | Released | Transition


@dataclass(frozen=True)
class SupervisorConfig:
    """The ``supervisor`` config section."""

    engage: str = bounded(
        "pilot", choices=("pilot", "auto", "request"), doc="who switches to OFFBOARD/GUIDED"
    )
    auto_arm: bool = False  # arm and take off (SITL / mock only)
    takeoff_alt_m: float = bounded(2.0, gt=0.0, le=100.0)
    handback: str = bounded("hold", choices=("hold", "land"))
    duration_s: float = bounded(
        30.0, ge=0.0, le=86_400.0, doc="tracking time, ramp included; 0: the trajectory's own (if finite)"
    )
    prestream_s: float = bounded(1.0, ge=0.5, le=60.0, doc="setpoints streamed before a mode request")
    prestream_margin_s: float = bounded(
        0.25, ge=0.0, le=5.0, doc="the first setpoint leaves on the next tick"
    )
    link_lost_s: float = bounded(3.0, gt=0.0, le=60.0, doc="no message from the vehicle: disengage")
    mode_lost_s: float = bounded(10.0, gt=0.0, le=120.0, doc="no HEARTBEAT (mode unknown): hand back")
    engage_timeout_s: float = bounded(3.0, gt=0.0, le=60.0)
    takeoff_timeout_s: float = bounded(30.0, gt=0.0, le=600.0)
    precondition_timeout_s: float = bounded(10.0, gt=0.0, le=600.0, doc="give up waiting to engage")


MODE_CONFIRM_S = 1.5  # a mode change someone with the right to asked for, not carried out by then: refused
_STREAMING = (State.PRESTREAM, State.WAIT_PILOT, State.ENGAGING, State.ENGAGED)
_COMMANDING = (State.ENGAGING, State.ENGAGED)


class Supervisor:
    """``stale_s``: the loop's freshness limit (``loop.stale_s``), applied to the dated sample
    times :meth:`on_position` receives; ``fence``: ``limits.fence``; ``duration_s``: the tracking
    time (already resolved against the trajectory's own duration)."""

    def __init__(
        self,
        autopilot: Autopilot,
        config: SupervisorConfig | None = None,
        *,
        stale_s: float = 0.2,
        fence: FenceConfig | None = None,
        duration_s: float | None = None,
        track_gate: Callable[[float], bool] | None = None,
        reference_timeout_s: float | None = None,
        on_event: Callable[[Event], None] | None = None,
    ) -> None:
        self.autopilot = autopilot
        self.cfg = config if config is not None else SupervisorConfig()
        self.stale_s = stale_s
        self.fence_config = fence if fence is not None else FenceConfig(enabled=False)
        self.duration_s = self.cfg.duration_s if duration_s is None else duration_s
        self.track_gate = track_gate
        self.state = State.WAIT_VEHICLE
        self.reason = ""  # why we are in the current state (for refusals and disengagements)
        self.params: ParamCheck | None = None
        self.mode: ModeSample | None = None
        self.last_heartbeat_s: float | None = None
        self.last_rx_s: float | None = None
        self.last_sample: PositionSample | None = None
        self.last_sample_s: float | None = None  # when it was measured (dated), our clock
        self.hover_pos_ned_m: Vec3 | None = None
        self.engaged_s: float | None = None  # when the current engagement began
        self.track_start_s: float | None = None  # when the trajectory clock started
        self.fence: Fence | None = None
        self.ever_engaged = False
        self.handbacks = 0
        self.engage_requests = 0
        self.other_senders: dict[str, float] = {}  # who else commands the vehicle -> last seen
        self._since_s = 0.0
        self._takeoff_ground_z: float | None = None
        self._waiting_reason = ""
        self._lost = False
        self._mode_lost = False
        self.events: list[Event] = []  # every verdict and state change, in order
        self.on_event = on_event  # called with each event as it happens
        self.messages: list[str] = []  # the text of refusals and disengagements, for humans
        self.transitions: list[str] = []  # every state change, "old -> new: reason", for humans
        self.reference_timeout_s = reference_timeout_s
        self.reference_s: float | None = None  # when the live reference was last updated
        self.takeoff_alt_m: float | None = None
        self._engage_requested = False
        self._ground_start = False
        self._mode_request: tuple[str, float] | None = None  # (who asked, deadline): expect_mode_change

    @property
    def _prestream_s(self) -> float:
        return self.cfg.prestream_s + self.cfg.prestream_margin_s

    # -- outputs ---------------------------------------------------------------------------
    @property
    def streaming(self) -> bool:
        return self.state in _STREAMING and not self.paused

    @property
    def paused(self) -> bool:
        """Waiting for an engage request where our setpoints could fly without one (the vehicle
        in the engaged mode by someone else's request, or an autopilot that needs no prestream):
        none are sent (module docstring)."""
        if self.cfg.engage != "request" or self.state not in (State.PRESTREAM, State.WAIT_PILOT):
            return False
        if not self.autopilot.needs_prestream:
            return True
        return self.mode is not None and self.autopilot.is_engaged(self.mode)

    @property
    def tracking(self) -> bool:
        return self.state is State.ENGAGED and self.track_start_s is not None

    def track_time_s(self, now_s: float) -> float:
        return 0.0 if self.track_start_s is None else now_s - self.track_start_s

    def fresh(self, now_s: float) -> bool:
        return self.last_sample_s is not None and now_s - self.last_sample_s <= self.stale_s

    # -- helpers ---------------------------------------------------------------------------
    def _emit(self, event: Event, message: bool = False) -> None:
        self.events.append(event)
        if message:
            self.messages.append(event.text)  # type: ignore[union-attr]
        if self.on_event is not None:
            self.on_event(event)

    def _refuse(self, request: Request, why: Reason, text: str, now_s: float) -> None:
        """A refusal that leaves the state as it is (the caller may change it)."""
        self._emit(Refused(request, why, text, now_s), message=True)

    def _go(self, state: State, now_s: float, reason: str = "") -> list[Action]:
        """Enter ``state``; the actions entering it implies."""
        previous = self.state
        self.state, self.reason, self._since_s = state, reason, now_s
        if state is not previous:
            log.info("supervisor: %s -> %s %s", previous.value, state.value, reason)
            self.transitions.append(f"{previous.value} -> {state.value}" + (f": {reason}" if reason else ""))
            self._emit(Transition(previous, state, reason, now_s))
        if state in (State.REFUSED, State.IDLE) and reason:
            self.messages.append(reason)
        if state is not State.ENGAGED:
            self.track_start_s = None
            if previous is State.ENGAGED:
                self.engaged_s = None
            return []
        if previous is State.ENGAGED:
            return []
        self.ever_engaged = True
        self.engaged_s = now_s
        return [Action(ActionKind.START_ESTIMATION)]

    def _handback(
        self, now_s: float, why: Reason, reason: str, state: State, kind: str | None = None
    ) -> list[Action]:
        """Hand back once per engagement (``kind``: hold / land, default ``handback``) and stop
        streaming."""
        kind = self.cfg.handback if kind is None else kind
        self._go(state, now_s, reason)
        self.handbacks += 1
        self._emit(HandedBack(why, reason, kind, now_s))
        return [Action(ActionKind.HANDBACK, reason, handback=kind)]

    def _stop_streaming(self, now_s: float, why: Reason, reason: str, state: State) -> list[Action]:
        """Enter ``state`` without a hand-back; a :class:`Released` if setpoints were streaming."""
        streaming = self.state in _STREAMING
        actions = self._go(state, now_s, reason)
        if streaming:
            self._emit(Released(why, reason, now_s))
        return actions

    def _disengage(self, now_s: float, why: Reason, reason: str, handback: bool) -> list[Action]:
        if self.state in _COMMANDING and handback:
            return self._handback(now_s, why, reason, State.IDLE)
        if self.state in _COMMANDING or self.ever_engaged or self.state is State.IDLE:
            return self._stop_streaming(now_s, why, reason, State.IDLE)
        return self._stop_streaming(now_s, why, reason, State.WAIT_ESTIMATE)

    def preconditions(self, now_s: float) -> list[str]:
        """What stops an engage request now (empty: may engage)."""
        missing: list[str] = []
        if self.params is None:
            missing.append("parameters not read yet")
        elif self.params.problems:
            missing.extend(self.params.problems)
        if self.mode is None or not self.mode.armed:
            # the advice its requester can follow: a planner or the API arms (or takes off)
            # itself; eso-offboard run can also arm and take off on SITL / the mock
            if self.cfg.engage == "request":
                missing.append("vehicle disarmed: arm it (or take off) first")
            else:
                missing.append("vehicle disarmed: arm it (or pass --auto-arm on SITL / the mock)")
        if not self.fresh(now_s):
            missing.append(f"no position estimate in the last {self.stale_s * 1000:.0f} ms")
        if self.state in (State.PRESTREAM, State.WAIT_PILOT) and now_s - self._since_s < self._prestream_s:
            missing.append(f"setpoints streamed for less than {self.cfg.prestream_s:g} s")
        if self.fence is not None and self.hover_pos_ned_m is not None:
            excess = self.fence.excess_m(self.hover_pos_ned_m)
            if excess > 0.0:
                c = self.fence.config
                missing.append(
                    f"the hover point is {excess:.1f} m outside the fence (altitude {c.min_alt_m:g}.."
                    f"{c.max_alt_m:g} m, limits.fence)"
                )
        missing.extend(self._others(now_s))
        return missing

    def _others(self, now_s: float) -> list[str]:
        recent = [who for who, t in self.other_senders.items() if now_s - t <= 2.0]
        return [f"{who} is sending offboard setpoints to the vehicle" for who in recent]

    # -- events ----------------------------------------------------------------------------
    def on_alive(self, now_s: float) -> None:
        """Any message from the pinned vehicle (liveness)."""
        self.last_rx_s = now_s
        self._lost = False

    def on_heartbeat(self, mode: ModeSample, now_s: float) -> list[Action]:
        self.mode, self.last_heartbeat_s, self._mode_lost = mode, now_s, False
        self.on_alive(now_s)
        if self.state is State.WAIT_VEHICLE:
            self._go(State.WAIT_ESTIMATE, now_s)
        engaged_mode = self.autopilot.is_engaged(mode)
        if self._mode_request is not None and self.state in _COMMANDING and not engaged_mode:
            what, self._mode_request = self._mode_request[0], None
            name = self.autopilot.mode_name(mode.custom_mode)
            text = f"{what}: the vehicle is in {name}: stopped streaming, not handing back"
            return self._stop_streaming(now_s, Reason.RELEASED, text, State.IDLE)
        if self.state is State.ENGAGED and not engaged_mode:
            # The pilot or the autopilot took over; stop at once and never ask again.
            return self._stop_streaming(
                now_s,
                Reason.MODE_CHANGED,
                f"mode changed to {self.autopilot.mode_name(mode.custom_mode)} while engaged: "
                "stopped streaming, not re-engaging",
                State.IDLE,
            )
        if engaged_mode and (
            self.state is State.ENGAGING or (self.state is State.WAIT_PILOT and self.cfg.engage != "request")
        ):
            return self._go(State.ENGAGED, now_s)
        return []

    def on_params(self, check: ParamCheck, now_s: float) -> list[Action]:
        """The parameter check, at start-up and again whenever the vehicle reports a checked
        parameter (whoever set it): a problem refuses engaging for good, and while commanding
        it hands back at once (the failsafe it relies on may be gone)."""
        self.params = check
        if not check.problems or self.state in (State.DONE, State.REFUSED):
            return []
        if self.state in _COMMANDING:
            text = "vehicle parameter changed while engaged: " + "; ".join(check.problems) + ": handed back"
            return self._handback(now_s, Reason.PARAMETERS, text, State.REFUSED)
        text = "refusing to engage: " + "; ".join(check.problems)
        self._go(State.REFUSED, now_s, text)
        self._emit(Refused(Request.ENGAGE, Reason.PARAMETERS, text, now_s))
        return []

    def on_position(self, sample: PositionSample, measured_s: float, reboot: bool = False) -> list[Action]:
        """An accepted sample, measured at ``measured_s`` on our clock (``reboot``: its time went
        back, the autopilot restarted)."""
        actions: list[Action] = []
        if reboot:
            actions.append(Action(ActionKind.RESET_OBSERVER, "vehicle reboot"))
            reason = (
                "vehicle rebooted (time_boot_ms went back): observer reset, disengaged; "
                "re-engage needs an explicit request"
            )
            actions += self._disengage(measured_s, Reason.REBOOT, reason, handback=False)
        self.last_sample, self.last_sample_s = sample, measured_s
        if self.cfg.engage == "pilot" and self.state in (State.PRESTREAM, State.WAIT_PILOT):
            # The pilot may fly anywhere and switch at any moment (seen only at the next
            # heartbeat): the stream must hold where the vehicle is, never where it was.
            actions += self._hold_here(sample.pos_ned_m)
        fence = self.fence
        if fence is not None and self.state in _COMMANDING:
            fence.observe(sample.pos_ned_m)
            excess = fence.excess_m(sample.pos_ned_m)
            if excess > fence.config.margin_m:
                actions += self._handback(
                    measured_s, Reason.FENCE, f"outside the fence by {excess:.1f} m: handed back", State.IDLE
                )
        return actions

    def on_other_sender(self, who: str, now_s: float) -> list[Action]:
        """Another source (``who``, e.g. ``"system 1 component 191 at 127.0.0.1:5000"``) sends
        offboard setpoints to the vehicle: two controllers must never fight."""
        first = who not in self.other_senders
        self.other_senders[who] = now_s
        if first:
            log.warning("%s is sending offboard setpoints to the vehicle", who)
        if self.state in _COMMANDING:
            text = f"{who} is also sending offboard setpoints: handed back"
            return self._handback(now_s, Reason.OTHER_SENDER, text, State.IDLE)
        return []

    def on_engage_result(self, result: CommandResult, now_s: float) -> list[Action]:
        if self.state is not State.ENGAGING:
            return []
        if result.accepted:
            return self._go(State.ENGAGED, now_s)
        if result is not CommandResult.NO_ANSWER:
            name = self.autopilot.engaged_mode_name
            self._engage_failed(
                now_s, Reason.VEHICLE_REJECTED, f"the vehicle rejected the {name} request ({result.name})"
            )
        return []

    def _engage_failed(self, now_s: float, why: Reason, text: str) -> None:
        """The mode request failed: back to waiting for a request (the requester may ask again),
        or (engage = "auto") refused for good."""
        if self.cfg.engage == "request":
            self._refuse(Request.ENGAGE, why, f"engage refused: {text}", now_s)
            self._go(State.WAIT_PILOT, now_s, text)
            self._since_s -= self._prestream_s
        else:
            self._go(State.REFUSED, now_s, text)
            self._emit(Refused(Request.ENGAGE, why, text, now_s))

    def on_takeoff_failed(self, reason: str, now_s: float) -> list[Action]:
        if self.state is State.TAKING_OFF:
            text = f"take-off failed: {reason}"
            self._go(State.REFUSED, now_s, text)
            self._emit(Refused(Request.TAKEOFF, Reason.TAKEOFF_FAILED, text, now_s))
        return []

    def request_engage(self, now_s: float, on_ground: bool = False) -> list[Action]:
        """Explicit operator request (the only way out of IDLE). ``on_ground``: the vehicle is
        armed and landed (the requester knows, e.g. from EXTENDED_SYS_STATE): engage there, the
        fence's floor at the ground until the take-off climbs through it
        (:class:`~eso_offboard.core.fence.Fence`)."""
        self._ground_start = on_ground
        if self.state is State.IDLE:
            self.ever_engaged = False
            self._engage_requested = self.cfg.engage == "request"
            self._go(State.WAIT_ESTIMATE, now_s, "engage requested")
            return []
        if self.cfg.engage != "request":
            return []
        if self.state in (State.REFUSED, State.DONE):
            self._refuse(
                Request.ENGAGE, Reason.BUSY, f"engage refused: the supervisor is {self.state.value}", now_s
            )
            return []
        if self.state in (State.WAIT_VEHICLE, State.WAIT_ESTIMATE, State.TAKING_OFF, State.PRESTREAM):
            self._engage_requested = True  # engages once prestreamed
            return []
        if self.state is State.WAIT_PILOT:
            return self._engage_on_request(now_s)
        return []

    def request_takeoff(self, now_s: float, altitude_m: float) -> list[Action]:
        """Arm and take off to ``altitude_m`` (SITL / the mock only) before engaging; refused
        (a message says why) when armed already or not waiting."""
        if self.state not in (State.WAIT_ESTIMATE, State.PRESTREAM, State.WAIT_PILOT):
            self._refuse(
                Request.TAKEOFF, Reason.BUSY, f"take-off refused: the supervisor is {self.state.value}", now_s
            )
            return []
        if self.mode is not None and self.mode.armed:
            self._refuse(
                Request.TAKEOFF, Reason.ARMED, "take-off refused: the vehicle is armed already", now_s
            )
            return []
        if not self.fresh(now_s) or self.last_sample is None:
            self._refuse(
                Request.TAKEOFF, Reason.NO_ESTIMATE, "take-off refused: no fresh position estimate", now_s
            )
            return []
        self.takeoff_alt_m = altitude_m
        self._takeoff_ground_z = self.last_sample.pos_ned_m[2]
        self._go(State.TAKING_OFF, now_s, f"take-off to {altitude_m:g} m requested")
        return [Action(ActionKind.TAKEOFF, altitude_m=altitude_m)]

    def on_reference(self, updated_s: float) -> None:
        """The live reference was last updated at ``updated_s``."""
        self.reference_s = updated_s

    def _engage_on_request(self, now_s: float) -> list[Action]:
        """Engage from where the vehicle is now (it may have moved since the prestream began,
        e.g. a take-off by the planner): the hold point and the fence move there first."""
        self._engage_requested = False
        actions: list[Action] = []
        s = self.last_sample
        moved = s is not None and s.pos_ned_m != self.hover_pos_ned_m
        if s is not None and self.fresh(now_s) and (moved or self._ground_start):
            actions += self._hold_here(s.pos_ned_m)
        missing = self.preconditions(now_s)
        if missing:
            self._refuse(Request.ENGAGE, Reason.PRECONDITIONS, "engage refused: " + "; ".join(missing), now_s)
            return actions
        self._go(State.ENGAGING, now_s, "engage requested")
        self.engage_requests += 1
        return [*actions, Action(ActionKind.ENGAGE)]

    def request_handback(
        self, now_s: float, why: Reason, reason: str, kind: str | None = None
    ) -> list[Action]:
        """The requester asks us to hand back and wait for its next request (``kind``: ``land``
        for a target on the ground, the autopilot's own landing, which descends, detects
        touchdown and disarms; default the configured hand-back)."""
        if self.state in _COMMANDING:
            return self._handback(now_s, why, reason, State.IDLE, kind=kind)
        return []

    def expect_mode_change(self, now_s: float, what: str) -> None:
        """Someone with the right to (the planner behind the proxy) asked the vehicle for another
        mode: keep streaming until its heartbeat shows a mode other than the engaged one, then
        stop without a hand-back, which would override their request (a :class:`Released`,
        :attr:`Reason.RELEASED`, not a pilot's :attr:`Reason.MODE_CHANGED`); if it still shows the
        engaged mode :data:`MODE_CONFIRM_S` later, the vehicle refused: hand back
        (:attr:`Reason.MODE_REFUSED`), it is never left in OFFBOARD / GUIDED without setpoints.
        Only while commanding, and the first request counts until it is settled."""
        if self.state in _COMMANDING and self._mode_request is None:
            self._mode_request = (what, now_s + MODE_CONFIRM_S)

    @property
    def mode_change_expected(self) -> bool:
        return self._mode_request is not None

    def request_stop(self, now_s: float, reason: str, why: Reason = Reason.STOPPED) -> list[Action]:
        """Signal, exception or end of the run: hand back once if commanding, stop streaming."""
        if self.state is State.DONE:
            return []
        if self._mode_request is not None and self.state in _COMMANDING:  # theirs, not a hand-back
            what, self._mode_request = self._mode_request[0], None
            text = f"{what}, then {reason}: stopped streaming, not handing back"
            self._stop_streaming(now_s, Reason.RELEASED, text, State.IDLE)
        if self.state in _COMMANDING:
            return self._handback(now_s, why, reason, State.DONE)
        return self._stop_streaming(now_s, why, reason, State.DONE)

    # -- time ------------------------------------------------------------------------------
    def tick(self, now_s: float) -> list[Action]:
        cfg = self.cfg
        st = self.state
        if st in (State.DONE, State.REFUSED):
            return []
        request = self._mode_request
        if request is not None and (st not in _COMMANDING or now_s >= request[1]):
            self._mode_request = None
            if st in _COMMANDING:
                text = f"{request[0]}: the vehicle did not change mode within {MODE_CONFIRM_S:g} s"
                text += ": handed back"
                return self._handback(now_s, Reason.MODE_REFUSED, text, State.IDLE)
        if self.last_rx_s is not None and now_s - self.last_rx_s > cfg.link_lost_s:
            return self._link_lost(now_s, st)
        if (
            self.last_heartbeat_s is not None
            and now_s - self.last_heartbeat_s > cfg.mode_lost_s
            and not self._mode_lost
            and st in _COMMANDING
        ):
            self._mode_lost = True
            text = f"no HEARTBEAT for {cfg.mode_lost_s:g} s: the vehicle's mode is unknown"
            return self._handback(now_s, Reason.MODE_LOST, text, State.IDLE)
        if st in _STREAMING and not self.fresh(now_s):
            age = "never" if self.last_sample_s is None else f"{(now_s - self.last_sample_s) * 1000:.0f} ms"
            return self._disengage(
                now_s,
                Reason.STALE,
                f"position estimate stale ({age} old, limit {self.stale_s * 1000:.0f} ms): stopped streaming",
                handback=True,
            )
        if st is State.WAIT_ESTIMATE:
            return self._tick_wait_estimate(now_s)
        if st is State.TAKING_OFF:
            return self._tick_taking_off(now_s)
        if st is State.PRESTREAM and now_s - self._since_s >= self._prestream_s:
            return self._tick_prestreamed(now_s)
        if st is State.ENGAGING and now_s - self._since_s > cfg.engage_timeout_s:
            name = self.autopilot.engaged_mode_name
            text = f"{name} not confirmed within {cfg.engage_timeout_s:g} s of the request"
            self._engage_failed(now_s, Reason.NOT_CONFIRMED, text)
        elif st is State.ENGAGED:
            return self._tick_engaged(now_s)
        return []

    def _link_lost(self, now_s: float, st: State) -> list[Action]:
        if self._lost or st is State.WAIT_VEHICLE:
            return []
        self._lost = True
        cfg = self.cfg
        reason = (
            f"no message from the vehicle for {cfg.link_lost_s:g} s: observer reset, "
            "disengaged; re-engage needs an explicit request"
        )
        actions = [Action(ActionKind.RESET_OBSERVER, "vehicle lost")]
        if st in _COMMANDING:
            return actions + self._handback(now_s, Reason.LINK_LOST, reason, State.IDLE)
        state = State.IDLE if self.ever_engaged or st is State.IDLE else State.WAIT_VEHICLE
        return actions + self._stop_streaming(now_s, Reason.LINK_LOST, reason, state)

    def _tick_wait_estimate(self, now_s: float) -> list[Action]:
        if not (self.fresh(now_s) and self.params is not None and self.mode):
            return []
        assert self.last_sample is not None
        if self.cfg.auto_arm and not self.mode.armed:
            self._takeoff_ground_z = self.last_sample.pos_ned_m[2]
            self._go(State.TAKING_OFF, now_s)
            return [Action(ActionKind.TAKEOFF)]
        return self._start_prestream(now_s)

    def _tick_taking_off(self, now_s: float) -> list[Action]:
        cfg = self.cfg
        s = self.last_sample
        alt = self.takeoff_alt_m if self.takeoff_alt_m is not None else cfg.takeoff_alt_m
        if s is not None and self._takeoff_ground_z is not None and self.fresh(now_s):
            climbed = self._takeoff_ground_z - s.pos_ned_m[2]
            settled = climbed >= alt - 0.5 and abs(s.vel_ned_m_s[2]) < 0.5
            finished = climbed >= 1.0 and self.mode is not None and self.autopilot.takeoff_complete(self.mode)
            if settled or finished:
                actions = self._start_prestream(now_s)
                self._emit(TookOff(now_s))
                return actions
        if now_s - self._since_s > cfg.takeoff_timeout_s:
            reason = f"take-off did not reach {alt:g} m within {cfg.takeoff_timeout_s:g} s"
            self._go(State.REFUSED, now_s, reason)
            self._emit(Refused(Request.TAKEOFF, Reason.TAKEOFF_TIMEOUT, reason, now_s))
        return []

    def _tick_prestreamed(self, now_s: float) -> list[Action]:
        name = self.autopilot.engaged_mode_name
        if (
            self.cfg.engage != "request"
            and self.mode is not None
            and self.autopilot.is_engaged(self.mode)
            and not self._others(now_s)
        ):
            return self._go(State.ENGAGED, now_s)  # e.g. ArduPilot already in GUIDED after our take-off
        if self.cfg.engage != "auto":
            who = "an engage request" if self.cfg.engage == "request" else f"the pilot to switch to {name}"
            sending = "paused" if self.paused else "streaming"  # judged alike in PRESTREAM and WAIT_PILOT
            self._go(State.WAIT_PILOT, now_s, f"{sending}; waiting for {who}")
            self._since_s -= self._prestream_s  # the stream has already run that long
            return self._engage_on_request(now_s) if self._engage_requested else []
        missing = self.preconditions(now_s)
        if not missing:
            self._go(State.ENGAGING, now_s)
            self.engage_requests += 1
            return [Action(ActionKind.ENGAGE)]
        text = "not engaging: " + "; ".join(missing)
        if text != self._waiting_reason:
            self._waiting_reason = text
            log.warning(text)
        if now_s - self._since_s > self.cfg.precondition_timeout_s:
            self._go(State.REFUSED, now_s, text)
            self._emit(Refused(Request.ENGAGE, Reason.PRECONDITION_TIMEOUT, text, now_s))
        return []

    def _tick_engaged(self, now_s: float) -> list[Action]:
        if self.track_start_s is None:
            if self.track_gate is not None and not self.track_gate(now_s):
                return []
            assert self.hover_pos_ned_m is not None
            self.track_start_s = now_s
            self._emit(Engaged(now_s))
            return [Action(ActionKind.TRACK, pos_ned_m=self.hover_pos_ned_m)]
        if math.isfinite(self.duration_s) and now_s - self.track_start_s >= self.duration_s:
            return self.request_stop(now_s, "trajectory finished", Reason.FINISHED)
        timeout = self.reference_timeout_s
        if timeout is not None:
            last = max(self.reference_s if self.reference_s is not None else -math.inf, self.track_start_s)
            if now_s - last > timeout:
                return self._handback(
                    now_s,
                    Reason.REFERENCE_TIMEOUT,
                    f"no new reference for {timeout:g} s (reference.timeout_s): handed back",
                    State.IDLE,
                )
        return []

    def _start_prestream(self, now_s: float) -> list[Action]:
        assert self.last_sample is not None
        self._go(State.PRESTREAM, now_s)
        return self._hold_here(self.last_sample.pos_ned_m)

    def _hold_here(self, pos_ned_m: Vec3) -> list[Action]:
        """Hold ``pos_ned_m``, the fence centred there (its floor at the ground for an engage
        request on the ground)."""
        self.hover_pos_ned_m = pos_ned_m
        ground = -pos_ned_m[2] if self._ground_start else None
        self.fence = Fence(self.fence_config, pos_ned_m, ground) if self.fence_config.enabled else None
        return [Action(ActionKind.HOLD, pos_ned_m=pos_ned_m)]
