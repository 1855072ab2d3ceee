"""``eso-offboard proxy`` in front of the mock's ArduPilot Copter personality, with unmodified
MAVSDK 4.1 (native binding) planners over real UDP on 127.0.0.1; two flights at once (~27 s):

- MAVSDK's offboard position pattern (arm, take-off via action, one setpoint, offboard start,
  position/yaw targets, offboard stop, land) under 3 N of constant wind plus gusts. On ArduPilot
  both MAVSDK's take-off and its offboard start ask for GUIDED: the first, on the ground, must
  reach the vehicle (its own take-off); the second, in the air, engages the ESO controller;
- global targets (``offboard.set_position_global``: SET_POSITION_TARGET_GLOBAL_INT, altitude
  above home and AMSL) converted around the origin the vehicle reported, then a yaw rate alone
  (``offboard.set_velocity_body`` with zero velocity).
"""

from __future__ import annotations

import asyncio
import importlib.util
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("mavsdk")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import (  # noqa: E402
    OffboardAsync,
    PositionGlobalYaw,
    PositionNedYaw,
    VelocityBodyYawspeed,
)
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402

from eso_offboard.config import load_config  # noqa: E402
from eso_offboard.proxy.mockflight import PlannerFlight, fly_planner  # noqa: E402
from eso_offboard_sitl.geodesy import ned_to_global  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mavsdk_offboard_position.py"
WIND = {"constant_n": (3.0, 0.0, 0.0), "gust_std_n": 1.0, "gust_time_constant_s": 1.0}
TARGETS = ((0.0, 0.0, -3.0, 0.0), (3.0, 0.0, -3.0, 90.0), (3.0, 2.0, -4.0, 0.0))
HOLD_S = 5.0
# GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is a throttle (the supervisor refuses without it)
PARAMS = {"GUID_OPTIONS": 8.0}


# (north, east, down) from home, sent as lat/lon with the altitude above home, then AMSL
GLOBAL_TARGETS = ((2.0, 1.0, -4.0, PositionGlobalYaw.AltitudeType.REL_HOME),
                  (-1.0, 2.0, -3.0, PositionGlobalYaw.AltitudeType.AMSL))  # fmt: skip


YAW_RATE_DEG_S = 30.0
YAWS: list[tuple[float, float]] = []  # (time, yaw deg) while the global planner turns


async def global_planner(url: str, on_target: Any) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as drone:
        await drone.add_any_connection(url)
        system = await drone.first_autopilot(timeout_s=15.0)
        assert system is not None
        action, offboard, telemetry = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
        await action.set_takeoff_altitude(3.0)
        await action.arm()
        await action.takeoff()
        for _ in range(300):
            if (await telemetry.position_velocity_ned()).position.down_m < -2.5:
                break
            await asyncio.sleep(0.05)
        home = await telemetry.home()
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
        await offboard.start()
        for i, (n, e, d, kind) in enumerate(GLOBAL_TARGETS):
            lat, lon, amsl = ned_to_global(
                home.latitude_deg, home.longitude_deg, home.absolute_altitude_m, (n, e, d)
            )
            alt = -d if kind is PositionGlobalYaw.AltitudeType.REL_HOME else amsl
            await offboard.set_position_global(PositionGlobalYaw(lat, lon, alt, 0.0, kind))
            on_target(i, (n, e, d, 0.0))  # the mock's home is its local origin
            await asyncio.sleep(HOLD_S)
        # then a yaw rate alone (MAVSDK's set_velocity_body: BODY_NED, yaw ignored, rate used)
        await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, YAW_RATE_DEG_S))
        for _ in range(6):
            await asyncio.sleep(0.5)
            YAWS.append((time.monotonic(), (await telemetry.attitude_euler()).yaw_deg))
        await offboard.stop()
        await action.land()


@pytest.fixture(scope="module")
def flights() -> tuple[PlannerFlight, PlannerFlight]:
    spec = importlib.util.spec_from_file_location("mavsdk_offboard_position", EXAMPLE)
    assert spec and spec.loader
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)

    async def script(url: str, on_target: Any) -> None:
        await ex.fly(url, TARGETS, hold_s=HOLD_S, on_target=on_target)

    kw: dict[str, Any] = dict(autopilot="ardupilot", params=PARAMS, hold_s=HOLD_S, window_s=2.0)
    cfg = load_config("default", {"runner.rate_hz": 100.0})

    async def both() -> tuple[PlannerFlight, PlannerFlight]:
        return await asyncio.gather(
            fly_planner(script, cfg, via_proxy=True, disturbance=WIND, seed=5, **kw),
            fly_planner(global_planner, cfg, via_proxy=True, seed=7, **kw),
        )

    return asyncio.run(both())


@pytest.fixture(scope="module")
def flight(flights: tuple[PlannerFlight, PlannerFlight]) -> PlannerFlight:
    return flights[0]


def test_the_eso_flies_mavsdks_targets_on_ardupilot_under_wind(flight: PlannerFlight) -> None:
    assert flight.error is None, flight.error
    proxy = flight.proxy
    assert proxy is not None
    assert [r for _, r in proxy.engage_replies][:1] == [0]  # offboard start (GUIDED) acked ACCEPTED
    assert proxy.targets_flown > 100  # MAVSDK streams its setpoint; the ESO flew them
    assert proxy.link.stats.setpoints_sent > 800  # SET_ATTITUDE_TARGET at 100 Hz
    for s in flight.scores:
        assert s.mean_err_m < 0.15 and s.max_err_m < 0.4, s
        assert s.yaw_err_deg < 5.0, s
    # while on the targets (until offboard stop's LOITER) the mock flew our attitude setpoints,
    # not its own position cascade
    on_targets = [c for _, i, c, m in flight.controls if i >= 0 and m == "GUIDED"]
    assert on_targets and on_targets.count("attitude") / len(on_targets) > 0.95


def test_the_take_off_is_the_vehicles_own_and_nothing_of_ours_flies_before_engage(
    flight: PlannerFlight,
) -> None:
    proxy = flight.proxy
    assert proxy is not None
    assert proxy.guided_on_ground == 1  # MAVSDK's take-off GUIDED was forwarded, not an engage
    engaged_at = proxy.engage_replies[0][0]
    before = [(c, m) for t, _, c, m in flight.controls if t < engaged_at - 0.5]
    assert ("position", "GUIDED") in before  # the vehicle's own take-off, in GUIDED
    assert all(c != "attitude" for c, _ in before)  # no SET_ATTITUDE_TARGET of ours flew on the ground
    assert proxy.targets_before_engage > 0  # the planner's setpoint before start: counted, not flown


def test_offboard_stop_is_a_clean_release_and_the_vehicle_lands(flight: PlannerFlight) -> None:
    proxy = flight.proxy
    assert proxy is not None
    sup = proxy.runner.supervisor
    assert sup.handbacks == 0  # MAVSDK's stop (LOITER) was the planner's: no hand-back over it
    assert any("the planner requested another mode" in m for m in sup.messages)
    after = [c for _, i, c, _ in flight.controls if i == len(TARGETS) - 1][-10:]
    assert "attitude" not in after  # our stream stopped
    assert flight.controls[-1][3] == "LAND"  # MAVSDK's land reached the vehicle
    assert proxy.runner.exit_code == 0


def test_global_targets_are_flown_where_the_vehicle_would_fly_them(
    flights: tuple[PlannerFlight, PlannerFlight],
) -> None:
    f = flights[1]
    assert f.error is None, f.error
    proxy = f.proxy
    assert proxy is not None
    assert proxy.link.home_position is not None  # the origin came from the vehicle's HOME_POSITION
    assert not proxy.target_errors, proxy.target_errors
    assert proxy.targets_flown > 50 and "SET_POSITION_TARGET_GLOBAL_INT" not in proxy.planner.stats.dropped
    assert len(f.scores) == len(GLOBAL_TARGETS)
    for s in f.scores:
        assert s.mean_err_m < 0.15 and s.max_err_m < 0.3, s


def test_a_yaw_rate_alone_turns_the_vehicle_at_that_rate(
    flights: tuple[PlannerFlight, PlannerFlight],
) -> None:
    assert flights[1].error is None, flights[1].error
    assert len(YAWS) >= 5
    t0, t1 = YAWS[1][0], YAWS[-1][0]  # from the second sample: the turn has spun up
    turned = sum((b - a + 180.0) % 360.0 - 180.0 for (_, a), (_, b) in zip(YAWS[1:], YAWS[2:], strict=False))
    assert turned / (t1 - t0) == pytest.approx(YAW_RATE_DEG_S, rel=0.15), YAWS
