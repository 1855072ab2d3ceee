"""The supervisor state machine on an injected clock (QUALITY.md R5-R9, R13 at the logic level)."""

from __future__ import annotations

from eso_offboard.runner.adapters import ArduPilotAdapter, ParamCheck, Px4Adapter, px4_custom_mode
from eso_offboard.runner.supervisor import ActionKind, State, Supervisor, SupervisorConfig
from eso_offboard.samples import ModeSample, PositionSample

POSCTL, OFFBOARD = px4_custom_mode(3), px4_custom_mode(6)
OK = ParamCheck(problems=())


def hb(custom: int = POSCTL, armed: bool = True, autopilot: int = 12) -> ModeSample:
    return ModeSample(0, autopilot, 1 | (128 if armed else 0), custom, 4)


def pos(ms: int) -> PositionSample:
    return PositionSample(ms, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0))


class Sim:
    """Feeds a supervisor heartbeats at 1 Hz and positions at 50 Hz on a fake clock."""

    def __init__(self, sup: Supervisor, mode: int = POSCTL, armed: bool = True) -> None:
        self.sup, self.t, self.mode, self.armed = sup, 100.0, mode, armed
        self.actions: list = []
        self.positions = True
        self.heartbeats = True
        self.streamed: list[float] = []

    def run(self, duration_s: float, dt: float = 0.004) -> None:
        end = self.t + duration_s
        while self.t < end - 1e-9:
            self.t += dt
            k = round(self.t / dt)
            new = []
            if self.heartbeats and k % 250 == 0:
                new += self.sup.on_heartbeat(hb(self.mode, self.armed), self.t)
            if self.positions and k % 5 == 0:
                new += self.sup.on_position(pos(int(self.t * 1000)), self.t)
            new += self.sup.tick(self.t)
            if self.sup.streaming:
                self.streamed.append(self.t)
            if any(a.kind is ActionKind.ENGAGE for a in new):
                self.mode = OFFBOARD  # the vehicle accepts
            self.actions += new

    def kinds(self) -> list[ActionKind]:
        return [a.kind for a in self.actions]


def make(auto: bool = True, **kw) -> Sim:
    sup = Supervisor(Px4Adapter(), SupervisorConfig(auto_engage=auto, **kw))
    sup.on_params(OK, 0.0)
    return Sim(sup)


def engaged_sim(**kw) -> Sim:
    sim = make(**kw)
    sim.run(4.0)
    assert sim.sup.state is State.ENGAGED, sim.sup.messages
    return sim


def test_streams_at_least_prestream_before_the_engage_request() -> None:
    sim = make()
    sim.run(4.0)
    first_stream = sim.streamed[0]
    assert sim.kinds().count(ActionKind.ENGAGE) == 1
    engage_t = sim.sup.track_t0_s
    assert engage_t is not None and engage_t - first_stream >= 1.0


def test_r6_mode_change_stops_streaming_and_never_reengages() -> None:
    sim = engaged_sim()
    sim.mode = POSCTL
    sim.sup.on_heartbeat(hb(POSCTL), sim.t)
    assert not sim.sup.streaming  # the very next tick sends nothing
    sim.run(10.0)
    assert sim.kinds().count(ActionKind.ENGAGE) == 1
    assert sim.sup.state is State.IDLE and "POSCTL" in sim.sup.messages[-1]


def test_r5_stale_position_hands_back_once_within_threshold_plus_tick() -> None:
    sim = engaged_sim()
    sim.positions = False
    last = sim.sup.last_sample_s
    sim.run(3.0)
    assert sim.kinds().count(ActionKind.HANDBACK) == 1
    stopped = [t for t in sim.streamed if t > last]
    assert stopped and max(stopped) - last <= 0.2 + 0.004 + 1e-9
    assert sim.sup.state is State.IDLE


def test_r7_heartbeat_lost_resets_and_needs_explicit_request() -> None:
    sim = engaged_sim()
    sim.heartbeats = False
    sim.run(4.0)
    assert ActionKind.RESET_OBSERVER in sim.kinds() and sim.sup.state is State.IDLE
    sim.heartbeats = True
    sim.mode = POSCTL
    sim.run(5.0)
    assert sim.sup.state is State.IDLE and sim.kinds().count(ActionKind.ENGAGE) == 1
    sim.sup.request_engage(sim.t)
    sim.run(4.0)
    assert sim.sup.state is State.ENGAGED and sim.kinds().count(ActionKind.ENGAGE) == 2


def test_r7_reboot_resets_observer_and_disengages() -> None:
    sim = engaged_sim()
    acts = sim.sup.on_position(pos(10), sim.t, reboot=True)
    assert [a.kind for a in acts] == [ActionKind.RESET_OBSERVER]
    assert sim.sup.state is State.IDLE and not sim.sup.streaming


def test_r8_disarmed_vehicle_is_never_asked_to_engage() -> None:
    sim = make(precondition_timeout_s=3.0)
    sim.armed = False
    sim.run(6.0)
    assert ActionKind.ENGAGE not in sim.kinds()
    assert sim.sup.state is State.REFUSED and "disarmed" in sim.sup.messages[-1]


def test_r8_ardupilot_without_guid_options_bit3_is_refused_before_streaming() -> None:
    ad = ArduPilotAdapter()
    check = ad.check_params({"GUID_OPTIONS": 0.0, "ATC_ANGLE_BOOST": 1.0}, 3.0)
    sup = Supervisor(ad, SupervisorConfig(auto_engage=True))
    sup.on_params(check, 0.0)
    sim = Sim(sup, mode=5)
    sim.run(3.0)
    assert ActionKind.ENGAGE not in sim.kinds() and not sim.streamed
    assert "GUID_OPTIONS = 8" in sup.messages[-1]


def test_r8_px4_offboard_loss_timeout_must_be_sane() -> None:
    check = Px4Adapter().check_params({"COM_OF_LOSS_T": 10.0}, 3.0)
    assert check.problems and "COM_OF_LOSS_T" in check.problems[0]
    assert not Px4Adapter().check_params({"COM_OF_LOSS_T": 1.0}, 3.0).problems


def test_r9_stop_hands_back_once() -> None:
    sim = engaged_sim()
    acts = sim.sup.request_stop(sim.t, "SIGINT")
    acts += sim.sup.request_stop(sim.t + 0.01, "SIGINT")
    assert [a.kind for a in acts] == [ActionKind.HANDBACK]
    assert not sim.sup.streaming and sim.sup.state is State.DONE


def test_pilot_mode_waits_for_the_pilot() -> None:
    sim = make(auto=False)
    sim.run(5.0)
    assert ActionKind.ENGAGE not in sim.kinds() and sim.sup.state is State.WAIT_PILOT
    sim.mode = OFFBOARD
    sim.run(1.1)
    assert sim.sup.state is State.ENGAGED
