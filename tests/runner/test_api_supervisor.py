"""The supervisor's live-reference rules on an injected clock: engage on request (and refusals
the requester hears about), take-off on request, a hand-back when the live reference stops, and
a release without hand-back when a planner asks for another mode."""

from __future__ import annotations

import math

from eso_offboard.autopilot import CommandResult, ParamCheck, autopilot_for
from eso_offboard.autopilot.px4 import custom_mode
from eso_offboard.core.fence import FenceConfig
from eso_offboard.runner.supervisor import (
    ActionKind,
    HandedBack,
    Reason,
    Released,
    State,
    Supervisor,
    SupervisorConfig,
)
from eso_offboard.samples import ModeSample, PositionSample

PX4, ARDUPILOT = autopilot_for("px4"), autopilot_for("ardupilot")
POSCTL, OFFBOARD, LOITER = custom_mode(3), custom_mode(6), custom_mode(4, 3)
STABILIZE, GUIDED = 0, 4  # ArduCopter


class Sim:
    """Heartbeats at 1 Hz, positions at 50 Hz, ticks at 250 Hz on a fake clock; the vehicle
    accepts every ENGAGE."""

    def __init__(self, armed: bool = True, autopilot=PX4, **sup_kw) -> None:  # type: ignore[no-untyped-def]
        cfg = SupervisorConfig(engage="request")
        self.ap = autopilot
        self.sup = Supervisor(autopilot, cfg, fence=FenceConfig(), duration_s=math.inf, **sup_kw)
        self.sup.on_params(ParamCheck(problems=()), 0.0)
        self.t, self.armed = 100.0, armed
        self.mode = POSCTL if autopilot is PX4 else STABILIZE
        self.where = (0.0, 0.0, -2.0)
        self.actions: list = []

    def run(self, duration_s: float, dt: float = 0.004) -> None:
        end = self.t + duration_s
        while self.t < end - 1e-9:
            self.t += dt
            k = round(self.t / dt)
            new = []
            if k % 250 == 0:
                hb = ModeSample(0, self.ap.mav_autopilot, 1 | (128 * self.armed), self.mode, 4)
                new += self.sup.on_heartbeat(hb, self.t)
            if k % 5 == 0:
                self.sup.on_alive(self.t)
                new += self.sup.on_position(
                    PositionSample(int(self.t * 1000), self.where, (0.0,) * 3), self.t
                )
            new += self.sup.tick(self.t)
            self.apply(new)

    def apply(self, new: list) -> None:
        self.actions += new
        if any(a.kind is ActionKind.ENGAGE for a in new):  # the vehicle accepts
            self.mode = OFFBOARD if self.ap is PX4 else GUIDED
            self.apply(self.sup.on_engage_result(CommandResult.ACCEPTED, self.t))

    def kinds(self) -> list[ActionKind]:
        return [a.kind for a in self.actions]


def test_request_mode_streams_and_waits_then_engages_on_request_from_where_it_is() -> None:
    s = Sim()
    s.run(3.0)
    assert s.sup.state is State.WAIT_PILOT and ActionKind.ENGAGE not in s.kinds()
    assert s.sup.streaming
    s.where = (1.0, 0.0, -5.0)  # the planner flew it elsewhere meanwhile
    s.run(0.1)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    assert s.sup.state is State.ENGAGED and s.sup.tracking
    track = [a for a in s.actions if a.kind is ActionKind.TRACK]
    assert track and track[0].pos_ned_m == (1.0, 0.0, -5.0)  # not the old hold point
    assert s.sup.fence is not None and s.sup.fence.center_ned_m == (1.0, 0.0, -5.0)


def test_ardupilot_put_in_guided_by_a_planner_is_not_engaged_and_gets_no_setpoint_until_asked() -> None:
    s = Sim(autopilot=ARDUPILOT)
    s.run(3.0)
    assert s.sup.state is State.WAIT_PILOT
    assert not s.sup.streaming  # ArduPilot needs no prestream: a GUIDED switch would fly our stream
    s.mode = GUIDED  # MAVSDK's take-off asks for GUIDED: the vehicle's own controller flies
    s.run(2.0)
    assert s.sup.state is State.WAIT_PILOT and not s.sup.streaming and not s.sup.ever_engaged
    s.where = (0.0, 0.0, -3.0)  # its take-off climbed
    s.run(0.1)
    s.apply(s.sup.request_engage(s.t))  # offboard start, in the air: engage from GUIDED
    assert ActionKind.ENGAGE in s.kinds() and s.sup.streaming
    s.run(0.5)
    assert s.sup.tracking
    track = [a for a in s.actions if a.kind is ActionKind.TRACK]
    assert track[0].pos_ned_m == (0.0, 0.0, -3.0)


def test_px4_in_offboard_by_someone_else_is_not_engaged_and_the_stream_pauses() -> None:
    s = Sim()
    s.run(3.0)
    assert s.sup.streaming
    s.mode = OFFBOARD
    s.run(1.5)
    assert s.sup.state is State.WAIT_PILOT and not s.sup.streaming
    s.mode = POSCTL
    s.run(1.5)
    assert s.sup.streaming


def test_an_early_request_engages_once_prestreamed() -> None:
    s = Sim()
    s.run(0.1)
    s.apply(s.sup.request_engage(s.t))
    s.run(1.0)
    assert s.sup.state is not State.ENGAGED  # prestream first
    s.run(2.0)
    assert s.sup.state is State.ENGAGED


def test_a_refused_request_says_why_and_keeps_streaming() -> None:
    s = Sim(armed=False)
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    assert s.sup.messages and "engage refused" in s.sup.messages[-1] and "disarmed" in s.sup.messages[-1]
    s.run(1.0)
    assert s.sup.state is State.WAIT_PILOT and s.sup.streaming  # may ask again, not REFUSED


def test_take_off_on_request() -> None:
    s = Sim(armed=False)
    s.run(2.0)
    s.apply(s.sup.request_takeoff(s.t, 3.0))
    assert s.sup.state is State.TAKING_OFF and s.actions[-1].altitude_m == 3.0
    s.armed = True
    s.where = (0.0, 0.0, -5.0)  # climbed 3 m
    s.run(1.0)
    assert s.sup.state in (State.PRESTREAM, State.WAIT_PILOT)
    assert s.sup.hover_pos_ned_m == (0.0, 0.0, -5.0)
    s.sup.request_takeoff(s.t, 3.0)
    assert "armed already" in s.sup.messages[-1]


def test_a_stopped_reference_hands_back_after_the_timeout() -> None:
    s = Sim(reference_timeout_s=1.0)
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.2)
    t0 = s.t
    for _ in range(100):  # a reference every 20 ms for 2 s
        s.sup.on_reference(s.t)
        s.run(0.02)
    assert s.sup.state is State.ENGAGED
    last = s.t - 0.02
    s.run(2.0)
    assert s.sup.state is State.IDLE and s.kinds().count(ActionKind.HANDBACK) == 1
    assert "no new reference" in s.sup.messages[-1]
    assert t0 < last


def test_a_mode_change_asked_for_keeps_streaming_until_the_vehicle_shows_it_then_no_hand_back() -> None:
    s = Sim()
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    s.sup.expect_mode_change(s.t, "the planner requested another mode")
    s.run(0.5)  # the vehicle has not changed mode yet: still ours
    assert s.sup.state is State.ENGAGED and s.sup.streaming and s.sup.mode_change_expected
    s.mode = LOITER
    s.run(1.01)  # the next heartbeat shows it
    assert s.sup.state is State.IDLE and not s.sup.streaming
    assert ActionKind.HANDBACK not in s.kinds()
    assert "the vehicle is in AUTO.LOITER: stopped streaming, not handing back" in s.sup.reason
    assert any(t.startswith("engaged -> idle") for t in s.sup.transitions)
    assert not any("mode changed" in m for m in s.sup.messages)  # not taken for the pilot's


def test_a_mode_change_the_vehicle_refuses_is_handed_back_after_the_confirm_time() -> None:
    s = Sim()
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    t0 = s.t
    s.sup.expect_mode_change(s.t, "the planner requested another mode")
    s.run(1.45)
    assert s.sup.state is State.ENGAGED
    s.run(0.1)
    assert s.sup.state is State.IDLE and s.kinds().count(ActionKind.HANDBACK) == 1
    assert "did not change mode within 1.5 s" in s.sup.reason and s.t - t0 >= 1.5


def test_stopping_while_a_mode_change_is_pending_lets_go_without_a_hand_back() -> None:
    s = Sim()
    s.run(3.0)
    s.apply(s.sup.request_engage(s.t))
    s.run(0.5)
    s.sup.expect_mode_change(s.t, "the planner requested another mode")
    s.apply(s.sup.request_stop(s.t, "proxy stopped"))
    assert s.sup.state is State.DONE and ActionKind.HANDBACK not in s.kinds()
    stops = [e for e in s.sup.events if isinstance(e, (HandedBack, Released))]
    assert len(stops) == 1 and isinstance(stops[0], Released) and stops[0].reason is Reason.RELEASED
    assert "then proxy stopped" in stops[0].text
