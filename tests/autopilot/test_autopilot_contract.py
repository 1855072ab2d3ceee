"""Every rule of every registered autopilot module returns well-formed results, and an autopilot
no module describes is refused wherever a rule would be needed (pure, no vehicle)."""

from __future__ import annotations

import math

import pytest

from eso_offboard.autopilot import (
    CommandResult,
    HoverPrior,
    LogThrust,
    ParamCheck,
    UnsupportedAutopilot,
    autopilot_for,
    autopilot_names,
    lookup,
    registered,
)
from eso_offboard.autopilot.base import HOVER_RANGE
from eso_offboard.autopilot.frames import (
    FRAME_GLOBAL_INT,
    FRAME_LOCAL_NED,
    IGNORE_ACC,
    IGNORE_VEL,
    FrameError,
    LocalTarget,
)
from eso_offboard.autopilot.identity import Heartbeat, is_autopilot, vehicle_candidates
from eso_offboard.samples import ModeSample

AUTOPILOTS = registered()
IDS = [a.name for a in AUTOPILOTS]
LEVEL = (1.0, 0.0, 0.0, 0.0)
HERE = (10.0, 20.0, -3.0)
ORIGIN = (47.397742, 8.545594)


def _vehicle(ap):  # noqa: ANN001, ANN202
    return ap.vehicle_name(2)  # a quadrotor's mode table


def test_the_registry_knows_each_module_by_name_and_heartbeat_id() -> None:
    assert len(AUTOPILOTS) >= 2 and autopilot_names() == tuple(IDS) and len(set(IDS)) == len(IDS)
    for ap in AUTOPILOTS:
        assert (
            autopilot_for(ap.name) is ap and autopilot_for(ap.mav_autopilot) is ap and lookup(ap.name) is ap
        )
    assert len({a.mav_autopilot for a in AUTOPILOTS}) == len(AUTOPILOTS)
    for unknown in ("pixhawk-os", 99, None):
        assert lookup(unknown) is None
        with pytest.raises(UnsupportedAutopilot, match="expected one of"):
            autopilot_for(unknown)


@pytest.mark.parametrize("ap", AUTOPILOTS, ids=IDS)
def test_names_and_flags(ap) -> None:  # noqa: ANN001
    assert ap.name and ap.display_name and ap.engaged_mode_name
    assert isinstance(ap.needs_prestream, bool) and isinstance(ap.takeoff_in_engaged_mode, bool)
    for names in (ap.param_names, ap.log_param_names):
        assert names and all(isinstance(n, str) and n and len(n) <= 16 for n in names)  # PARAM_VALUE id: 16
    assert all(isinstance(n, str) and n for n in ap.mass_param_names)
    assert all(isinstance(v, float) for v in ap.required_params.values())


@pytest.mark.parametrize("ap", AUTOPILOTS, ids=IDS)
def test_the_mode_table_round_trips_and_the_engaged_mode_is_engaged(ap) -> None:  # noqa: ANN001
    vehicle = _vehicle(ap)
    cmd, params = ap.engage_command()
    assert isinstance(cmd, int) and all(isinstance(p, float) for p in params)
    engaged = ap.mode_number(ap.engaged_mode_name, vehicle)
    assert engaged is not None and ap.mode_name(engaged, vehicle) == ap.engaged_mode_name
    armed = ModeSample(0, ap.mav_autopilot, 1 | 128, engaged, 4)
    assert ap.is_engaged(armed) and ap.describe_mode(vehicle, armed) == ap.engaged_mode_name
    assert ap.describe_mode(vehicle, ModeSample(0, ap.mav_autopilot, 1, engaged, 4)).endswith("(disarmed)")
    assert ap.describe_mode(vehicle, None) == "unknown"
    named = 0
    for number in range(1 << 16):  # every number whose name the table knows comes back from the name
        custom = number if number < 64 else (number & 0xFF) << 16 | (number >> 8) << 24
        name = ap.mode_name(custom, vehicle)
        back = ap.mode_number(name, vehicle)
        if back is not None:
            assert ap.mode_name(back, vehicle) == name
            named += 1
    assert named >= 5
    assert ap.mode_number("NO_SUCH_MODE", vehicle) is None
    for kind in ("hold", "land"):
        cmd, params = ap.handback_command(kind)
        assert (
            isinstance(cmd, int) and params and not ap.is_engaged(ModeSample(0, ap.mav_autopilot, 129, -1, 4))
        )
    steps = ap.takeoff_commands(5.0)
    assert steps and all(isinstance(c, int) and isinstance(p, tuple) for c, p in steps)


@pytest.mark.parametrize("ap", AUTOPILOTS, ids=IDS)
def test_parameters_hover_prior_and_encoding(ap) -> None:  # noqa: ANN001
    unknown = ap.check_params({n: None for n in ap.param_names})
    assert isinstance(unknown, ParamCheck) and unknown.hover_thrust is None
    good = ap.check_params({n: ap.required_params.get(n, 0.5) for n in ap.param_names})
    assert isinstance(good, ParamCheck) and all(isinstance(p, str) and p for p in good.problems)
    low, high = HOVER_RANGE
    assert 0.0 < low < high < 1.0
    assert good.hover_thrust is not None and low <= good.hover_thrust <= high
    # the hover prior: from the vehicle's parameter, or refused with the reason outside the range
    assert ap.hover_prior({}) == HoverPrior(None)
    hover_params = [n for n in ap.param_names if ap.hover_prior({n: 0.4}).value is not None]
    assert len(hover_params) == 1
    (name,) = hover_params
    prior = ap.hover_prior({name: 0.4})
    assert prior.value == 0.4 and prior.source == name and prior.problem is None
    bad = ap.hover_prior({name: 0.99})
    assert bad.value is None and bad.problem and name in bad.problem
    assert any(name in p for p in ap.check_params({n: 0.99 for n in ap.param_names}).problems)
    # parameter encoding: a float stays itself; an integer parameter decodes to an integer
    assert ap.decode_param(0.25, 9) == 0.25  # MAV_PARAM_TYPE_REAL32
    assert ap.decode_param(8.0, 6) == 8.0  # an INT32 sent as a plain cast


@pytest.mark.parametrize("ap", AUTOPILOTS, ids=IDS)
def test_log_rules(ap) -> None:  # noqa: ANN001
    for params in ({}, {n: 8.0 for n in ap.log_param_names}):
        rule = ap.log_thrust(params, 2)
        assert isinstance(rule, LogThrust) and isinstance(rule.attitude_targets, bool)
        assert rule.attitude_targets or rule.note  # not thrust: says why
    assert ap.is_multirotor(_vehicle(ap))


@pytest.mark.parametrize("ap", AUTOPILOTS, ids=IDS)
def test_local_frames(ap) -> None:  # noqa: ANN001
    assert FRAME_LOCAL_NED in ap.local_frames
    target = LocalTarget((1.0, 2.0, -5.0), (0.5, 0.0, 0.0), (0.0, 0.1, 0.0), 0.3)
    kw = {"vehicle_pos_ned_m": HERE, "vehicle_q_wxyz": LEVEL, "vehicle_yaw_rad": 0.0}
    assert ap.local_target(FRAME_LOCAL_NED, 0, target.pos_ned_m, target, **kw) == target
    for frame in ap.local_frames:
        got = ap.local_target(frame, 0, target.pos_ned_m, target, **kw)
        assert isinstance(got, LocalTarget)
        for vec in got[:3]:
            assert vec is None or (len(vec) == 3 and all(math.isfinite(c) for c in vec))
        # level and facing north, velocity and acceleration read the same in every frame
        assert got.vel_ned_m_s in (None, target.vel_ned_m_s) and got.acc_ned_m_s2 in (
            None,
            target.acc_ned_m_s2,
        )
        no_va = ap.local_target(frame, IGNORE_VEL | IGNORE_ACC, target.pos_ned_m, target._replace(
            vel_ned_m_s=None, acc_ned_m_s2=None), **kw)  # fmt: skip
        assert no_va.vel_ned_m_s is None and no_va.acc_ned_m_s2 is None
    for frame in set(range(22)) - set(ap.local_frames):
        with pytest.raises(FrameError, match=str(frame)):
            ap.local_target(frame, 0, target.pos_ned_m, target, **kw)


@pytest.mark.parametrize("ap", AUTOPILOTS, ids=IDS)
def test_global_positions_land_where_they_are(ap) -> None:  # noqa: ANN001
    assert ap.local_ne(*ORIGIN, *ORIGIN) == pytest.approx((0.0, 0.0), abs=1e-9)
    n, e = ap.local_ne(*ORIGIN, ORIGIN[0] + 0.001, ORIGIN[1])  # 0.001 deg north: ~111 m
    assert n == pytest.approx(111.2, rel=3e-3) and abs(e) < 1e-6
    n, e = ap.local_ne(*ORIGIN, ORIGIN[0], ORIGIN[1] + 0.001)  # east, shrunk by cos(latitude)
    assert e == pytest.approx(111.2 * math.cos(math.radians(ORIGIN[0])), rel=3e-3) and abs(n) < 1e-3


def test_the_proxy_and_the_replay_refuse_an_unknown_autopilot() -> None:
    from eso_offboard.proxy.frames import target_from
    from eso_offboard.proxy.geo import GeoPoint, global_to_local

    with pytest.raises(UnsupportedAutopilot):
        target_from("pixhawk-os", FRAME_LOCAL_NED, 0, HERE, HERE, HERE, 0.0, vehicle_pos_ned_m=HERE,
                    vehicle_q_wxyz=LEVEL, vehicle_yaw_rad=0.0, ref_pos_ned_m=HERE)  # fmt: skip
    with pytest.raises(UnsupportedAutopilot):
        global_to_local(
            "pixhawk-os", FRAME_GLOBAL_INT, *ORIGIN, 500.0, origin=GeoPoint(*ORIGIN, 488.0), home_alt_m=None
        )
    from eso_offboard.config import load_config
    from eso_offboard.replay.engine import hover_thrust_for
    from eso_offboard.replay.readers.base import LogInfo

    cfg = load_config(None, {"vehicle.hover_thrust": 0.45})
    info = LogInfo(
        path="x", format="tlog", autopilot=99, params={"MPC_THR_HOVER": 0.3, "MOT_THST_HOVER": 0.3}
    )
    assert hover_thrust_for(info, cfg) == (0.45, "config vehicle.hover_thrust")  # nobody's rules for it


def test_parameter_reads_need_a_known_autopilot() -> None:
    import asyncio

    from eso_offboard.link.requests import Requests

    async def go() -> None:
        r = Requests(None, lambda m: None, lambda: (1, 1), lambda: None)
        with pytest.raises(UnsupportedAutopilot):
            await r.read_param("ANY")
        assert CommandResult.from_mav_result(None) is CommandResult.NO_ANSWER

    asyncio.run(go())


def test_one_rule_says_which_source_is_the_vehicle() -> None:
    quad = Heartbeat(1, 1, 12, 2)
    assert is_autopilot(quad) and is_autopilot(Heartbeat(1, 1, 99, 2))  # an autopilot we fly or not
    assert not is_autopilot(quad._replace(component=191))  # not component 1
    assert not is_autopilot(quad._replace(autopilot=8))  # MAV_AUTOPILOT_INVALID: a ground station, ...
    assert not is_autopilot(quad._replace(mav_type=6)) and not is_autopilot(quad._replace(mav_type=18))
    heard = {"a": quad, "b": Heartbeat(2, 1, 3, 2), "c": Heartbeat(2, 1, 8, 6), "d": Heartbeat(3, 190, 3, 2)}
    assert vehicle_candidates(heard, None) == ["a", "b"]
    assert vehicle_candidates(heard, 2) == ["b"] and vehicle_candidates(heard, 3) == []
