"""Typed verdicts: every refusal, engagement, hand-back and release leaves the supervisor as an
event with an enum reason, and the session settles each request with the event that decides it
(the moment it is decided, whatever the text says)."""

from __future__ import annotations

import math

import pytest

from eso_offboard.autopilot import CommandResult, ParamCheck, autopilot_for
from eso_offboard.autopilot.px4 import custom_mode
from eso_offboard.core.fence import FenceConfig
from eso_offboard.runner.supervisor import (
    ActionKind,
    Engaged,
    Event,
    HandedBack,
    Reason,
    Refused,
    Released,
    Request,
    State,
    Supervisor,
    SupervisorConfig,
    TookOff,
)
from eso_offboard.samples import ModeSample, PositionSample

PX4 = autopilot_for("px4")
POSCTL, OFFBOARD = custom_mode(3), custom_mode(6)


class Sim:
    """Heartbeats at 1 Hz, positions at 50 Hz, ticks at 250 Hz on a fake clock."""

    def __init__(self, armed: bool = True, accept: CommandResult = CommandResult.ACCEPTED, **cfg_kw) -> None:  # type: ignore[no-untyped-def]
        self.heard: list[Event] = []
        cfg = SupervisorConfig(**{"engage": "request", **cfg_kw})
        self.sup = Supervisor(PX4, cfg, fence=FenceConfig(), duration_s=math.inf, on_event=self.heard.append)
        self.sup.on_params(ParamCheck(problems=()), 0.0)
        self.t, self.armed, self.accept = 100.0, armed, accept
        self.mode = POSCTL
        self.where = (0.0, 0.0, -2.0)
        self.positions = True

    def run(self, duration_s: float, dt: float = 0.004) -> None:
        end = self.t + duration_s
        while self.t < end - 1e-9:
            self.t += dt
            k = round(self.t / dt)
            new = []
            if k % 250 == 0:
                hb = ModeSample(0, PX4.mav_autopilot, 1 | (128 * self.armed), self.mode, 4)
                new += self.sup.on_heartbeat(hb, self.t)
            if k % 5 == 0 and self.positions:
                self.sup.on_alive(self.t)
                new += self.sup.on_position(
                    PositionSample(int(self.t * 1000), self.where, (0.0,) * 3), self.t
                )
            new += self.sup.tick(self.t)
            self.apply(new)

    def apply(self, new: list) -> None:
        if any(a.kind is ActionKind.ENGAGE for a in new):
            if self.accept.accepted:
                self.mode = OFFBOARD
            self.apply(self.sup.on_engage_result(self.accept, self.t))

    def of(self, kind: type) -> list:
        return [e for e in self.heard if isinstance(e, kind)]


def test_unmet_preconditions_are_a_refusal_with_its_reason_at_the_request_time() -> None:
    s = Sim(armed=False)
    s.run(3.0)
    assert s.sup.state is State.WAIT_PILOT
    s.apply(s.sup.request_engage(s.t))
    (refused,) = s.of(Refused)
    assert refused.request is Request.ENGAGE and refused.reason is Reason.PRECONDITIONS
    assert refused.t_s == s.t  # decided in the call, not on a later tick
    assert "disarmed" in refused.text and s.sup.events[-1] is refused
    assert s.sup.state is State.WAIT_PILOT  # still streaming: the requester may ask again


def test_engaged_comes_when_tracking_starts_and_the_end_is_a_hand_back_finished() -> None:
    s = Sim()
    s.sup.duration_s = 2.0
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    (engaged,) = s.of(Engaged)
    assert s.sup.tracking and engaged.t_s == s.sup.track_start_s
    s.run(2.5)
    (back,) = s.of(HandedBack)
    assert back.reason is Reason.FINISHED and back.handback == "hold" and s.sup.state is State.DONE


def test_a_vehicle_rejection_and_a_mode_change_are_told_apart_by_type_not_text() -> None:
    s = Sim(accept=CommandResult.DENIED)
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    (refused,) = s.of(Refused)
    assert refused.reason is Reason.VEHICLE_REJECTED and "DENIED" in refused.text

    s = Sim()
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    s.mode = POSCTL  # the pilot takes over
    s.run(1.1)
    (released,) = s.of(Released)
    assert released.reason is Reason.MODE_CHANGED and not s.of(HandedBack)


@pytest.mark.parametrize(
    ("armed", "reason"), [(True, Reason.ARMED), (False, None)], ids=["armed-already", "disarmed"]
)
def test_take_off_requests_are_settled_by_a_typed_event(armed: bool, reason: Reason | None) -> None:
    s = Sim(armed=armed)
    s.run(1.5)  # a heartbeat and an estimate
    s.sup.request_takeoff(s.t, 2.0)
    if reason is not None:
        (refused,) = s.of(Refused)
        assert refused.request is Request.TAKEOFF and refused.reason is reason
        return
    assert s.sup.state is State.TAKING_OFF
    s.armed, s.where = True, (0.0, 0.0, -2.0 - 2.0)  # climbed 2 m from where it stood
    s.run(1.5)
    assert s.of(TookOff) and s.sup.state in (State.PRESTREAM, State.WAIT_PILOT)


def test_a_stale_estimate_while_engaged_hands_back_with_reason_stale() -> None:
    s = Sim()
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    s.positions = False
    s.run(0.5)
    (back,) = s.of(HandedBack)
    assert back.reason is Reason.STALE and s.sup.state is State.IDLE
