"""A planner written like MAVSDK's stock ``offboard_position_ned`` example (arm on the ground, one
setpoint, offboard start at once, four targets, the last at ground level, offboard stop), in raw
MAVLink with pymavlink (``benchmarks.stock_planners``), through ``eso-offboard proxy`` and,
for comparison, straight to the mock's own position controller tuned for the vehicle within the
autopilot's ranges (the strongest cascade baseline), on both personalities under 3 N of wind plus
gusts, judged on the mock's true state. Simulated time: the mock, the proxy and the planner step
together on one event loop (~30 s of wall time for six flights of ~50 s each).

- PX4 accepts OFFBOARD armed on the ground; through the proxy the ESO takes off along the
  reference; for the ground-level target it flies the descent and hands the touchdown to the
  autopilot's landing (which disarms).
- ArduCopter does not fly position targets while landed (``mode_guided.cpp``): the stock flow
  without a take-off leaves it on the ground, and the planner is told why; with a take-off first
  (GUIDED, arm, NAV_TAKEOFF, as MAVSDK's ArduPilot users fly), the targets fly.
- A planner that reaches the vehicle around the proxy is named.
"""

from __future__ import annotations

import asyncio
from functools import partial
from typing import Any

import pytest
from benchmarks.planner_flight import PlannerFlight, fly_planner
from benchmarks.stock_planners import (
    STOCK_HOLDS_S,
    STOCK_TARGETS,
    Heard,
    Planner,
    PlannerFailed,
    phase_errors,
    pymavlink_offboard,
)

from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard_sitl.profile import load_profile
from eso_offboard_sitl.tuning import tuned_params

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)

WIND = {"constant_n": (3.0, 0.0, 0.0), "gust_std_n": 1.0, "gust_time_constant_s": 1.0}
BASE = {"px4": {}, "ardupilot": {"GUID_OPTIONS": 8.0}}  # bit 3: SET_ATTITUDE_TARGET thrust is thrust
AIRBORNE = range(3)  # the targets in the air; the fourth is on the ground
TAKEOFF_ALT_M = 5.0


def _flight(
    autopilot: str,
    via_proxy: bool,
    takeoff: bool,
    heard: Heard,
    over: dict[str, Any] | None = None,
    **kw: Any,
) -> Any:
    params = dict(BASE[autopilot])
    if not via_proxy:
        params.update(tuned_params(autopilot, load_profile("realistic")))
    script = partial(pymavlink_offboard, heard=heard, takeoff_alt_m=TAKEOFF_ALT_M if takeoff else None)
    return fly_planner(
        script,
        load_config("default", {"runner.rate_hz": 100.0, **(over or {})}),
        via_proxy=via_proxy,
        disturbance=WIND,
        seed=3,
        autopilot=autopilot,
        params=params or None,
        hold_s=max(STOCK_HOLDS_S),
        timeout_s=200.0,
        after=lambda p, m: asyncio.sleep(3.0),
        **kw,
    )


@pytest.fixture(scope="module")
def flights() -> dict[str, tuple[PlannerFlight, Heard]]:
    cases = {
        "px4_proxy": ("px4", True, False),
        "px4_cascade": ("px4", False, False),
        "apm_proxy": ("ardupilot", True, True),
        "apm_cascade": ("ardupilot", False, True),
        "apm_ground": ("ardupilot", True, False),
        # the prediction over AC_AttitudeControl's shaping (docs/robustness.md 2.8)
        "apm_shaped": ("ardupilot", True, True, {"loop.attitude_shaping": "vehicle"}),
    }
    heard = {name: Heard() for name in cases}

    async def all_() -> list[PlannerFlight]:
        return await asyncio.gather(*(_flight(*c[:3], heard[name], *c[3:]) for name, c in cases.items()))

    done = run_simulated(all_())
    return {name: (f, heard[name]) for name, f in zip(cases, done, strict=True)}


def _errors(flights: dict, autopilot: str) -> tuple[list[float], list[float]]:
    proxied, _ = flights[f"{autopilot}_proxy"]
    cascade, _ = flights[f"{autopilot}_cascade"]
    assert proxied.error is None and cascade.error is None, (proxied.error, cascade.error)
    ours = phase_errors(proxied.trace, STOCK_TARGETS, STOCK_HOLDS_S)
    return ours, phase_errors(cascade.trace, STOCK_TARGETS, STOCK_HOLDS_S)


@pytest.mark.parametrize("autopilot", ["px4", "apm"])
def test_the_stock_flow_reaches_every_target_below_the_tuned_cascades_error(
    flights: dict, autopilot: str
) -> None:
    ours, theirs = _errors(flights, autopilot)
    for i in AIRBORNE:
        assert ours[i] < 0.10 and ours[i] < theirs[i], (i, ours, theirs)
    # the ground-level target: on the ground next to it, disarmed by the autopilot's landing
    proxied, _ = flights[f"{autopilot}_proxy"]
    ap = proxied.mock.ap
    assert ap.on_ground and not ap.armed, (ap.mode, ap.on_ground, ap.armed)
    assert ours[3] < 0.25, ours
    assert proxied.proxy is not None and proxied.proxy.landings == 1


APM_HALF = (
    "a cell the ESO loses: on the mock's ArduPilot with AC_AttitudeControl's input shaping fitted "
    "to the recorded ArduCopter SITL (tests/sitl/test_mock_fitted_to_ardupilot_logs.py), the "
    "default config holds 3.6 / 3.2 / 2.9 cm against the tuned AC_PosControl's 5.5 / 5.7 / 5.0 "
    "(0.57-0.65x, not 0.5x; seeds 1-6: 12 of 18 targets above 0.5x, the worst 0.79x). "
    "ArduPilot's shaping (ATC_INPUT_TC 0.15 s, "
    "the rate target slewed at ATC_ACCEL_R/P_MAX) puts a 0.16-damped 1.4 Hz mode in the position "
    "loop that flies the sensor noise. The prediction over the modelled shaping "
    "(loop.attitude_shaping: vehicle, docs/robustness.md 2.8) removes the mode: 2.3 / 2.3 / 2.6 "
    "cm here (0.41-0.52x), seeds 1-6: 6 of 18 above 0.5x, the worst 0.70x (the second target "
    "of seeds 4-5: 3.1 / 3.6 cm "
    "against 4.4 / 5.8, the gusts and the reference's own approach); it is off by default since "
    "it holds a time-varying disturbance (1 + Kd T) = 3.1x as far (the paper-disturbance hover "
    "4.1 -> 8.0 cm, Q2 at the paper's phase 4.4 -> 8.1)"
)


def test_ardupilot_flies_the_stock_flow_better_with_its_attitude_shaping_modelled(flights: dict) -> None:
    ours, theirs = _errors(flights, "apm")
    shaped, _ = flights["apm_shaped"]
    assert shaped.error is None, shaped.error
    assert shaped.proxy is not None and shaped.proxy.runner.loop.shaping is not None  # read from the vehicle
    better = phase_errors(shaped.trace, STOCK_TARGETS, STOCK_HOLDS_S)
    for i in AIRBORNE:
        assert better[i] < ours[i], (i, better, ours, theirs)


@pytest.mark.parametrize(
    "autopilot", ["px4", pytest.param("apm", marks=pytest.mark.xfail(strict=True, reason=APM_HALF))]
)
def test_the_stock_flow_holds_every_target_at_half_the_tuned_cascades_error(
    flights: dict, autopilot: str
) -> None:
    ours, theirs = _errors(flights, autopilot)
    for i in AIRBORNE:
        assert ours[i] <= 0.5 * theirs[i], (i, ours, theirs)


def test_px4_engages_armed_on_the_ground_right_after_the_arm_and_the_eso_takes_off(flights: dict) -> None:
    f, heard = flights["px4_proxy"]
    assert f.proxy is not None
    assert [r for _, r in f.proxy.engage_replies] == [0]  # one OFFBOARD request, ACCEPTED
    acks = [(t, m.command) for t, m in heard.messages if m.get_type() == "COMMAND_ACK"]
    arm_s = next(t for t, c in acks if c == 400)
    mode_s = next(t for t, c in acks if c == 176)
    assert mode_s - arm_s < 2.0  # the race: armed is learnt from a requested heartbeat
    climb = [(c, m) for _, i, c, m in f.controls if i == 0]
    assert climb and set(climb) == {("attitude", "OFFBOARD")}  # the ESO flies the climb from the ground
    assert not any("refused" in t for t in heard.texts())
    # after the landing hand-back nothing of ours is reported (no stale setpoint's telemetry)
    texts = [(t, m.text) for t, m in heard.messages if m.get_type() == "STATUSTEXT"]
    landed_s = next(t for t, text in texts if "landed there" in text)
    assert not [text for t, text in texts if t > landed_s + 0.1 and "disturbance uses" in text]


def test_ardupilot_on_the_ground_is_not_flown_and_the_planner_is_told_why(flights: dict) -> None:
    f, heard = flights["apm_ground"]
    assert f.error is None and f.proxy is not None
    assert max(-p[2] for _, _, p, _ in f.trace) < 0.05  # never left the ground, as ArduCopter
    assert f.proxy.ground_targets > 100 and f.proxy.targets_flown == 0
    text = "".join(heard.texts())
    assert "not flown while landed" in text and "take off first" in text
    assert not f.mock.snapshot().armed  # DISARM_DELAY: ArduCopter disarms a vehicle left idle


def test_a_planner_reaching_the_vehicle_around_the_proxy_is_named() -> None:
    where: dict[str, Any] = {}
    heard = Heard()

    async def prepare(mock: Any) -> None:
        where["mock"] = mock.address

    async def around(url: str, on_target: Any) -> None:
        """Listens on the proxy's planner port, but flies the vehicle through a second link
        straight to it (as MAVSDK does when the vehicle also sends to the planner's port)."""
        listen, _ = await Planner.open(heard, int(url.rsplit(":", 1)[1]))
        direct, planner = await Planner.open(Heard(), peer=where["mock"])
        try:
            await asyncio.sleep(3.0)  # the proxy has identified the vehicle
            await planner.command(400, 1.0)
            planner.set((0.0, 0.0, -2.0, 0.0))
            stream = asyncio.get_running_loop().create_task(planner.stream())
            if await planner.command(176, 1.0, 6.0, 0.0) != 0:
                raise PlannerFailed("OFFBOARD refused")
            await asyncio.sleep(4.0)
            stream.cancel()
        finally:
            listen.close()
            direct.close()

    f = run_simulated(
        fly_planner(
            around, load_config("default"), via_proxy=True, hold_s=1.0, prepare_mock=prepare, timeout_s=60.0
        )
    )
    assert f.error is None, f.error
    assert f.proxy is not None and f.proxy.bypasses == 1
    assert "around the proxy" in "".join(heard.texts())
