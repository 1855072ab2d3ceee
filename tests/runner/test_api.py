"""The live-reference API (eso_offboard.connect) against the mock over real UDP on 127.0.0.1.

Five flights run concurrently on one event loop in simulated time (eso_offboard.clock: each mock
runs on that loop, in lockstep with the API): the documented example (a step and a square of
waypoints under 3 N of constant wind plus gusts), a reference step, a reference that stops
coming, a reference outside the fence, and a pilot's mode switch then an exception in the block.
The mock's true state scores them.
"""

from __future__ import annotations

import asyncio
import importlib.util
import math
import socket
from pathlib import Path
from typing import Any

import pytest

from eso_offboard.api import Vehicle, VehicleError, connect
from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.core.fence import Fence
from eso_offboard.runner.supervisor import State

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "fly_waypoints.py"
WIND = {"constant_n": (3.0, 0.0, 0.0), "gust_std_n": 1.0, "gust_time_constant_s": 1.0}

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def config(**over: Any):
    return load_config("default", {"runner.rate_hz": 100.0, **over})


class Mock:
    """A mock vehicle sending to a fresh port, and the URL the API listens on; entered on the
    running event loop, it runs on that loop (``MockVehicle.start(loop)``)."""

    def __init__(self, disturbance: Any = "none", seed: int = 0) -> None:
        from eso_offboard_sitl import MockVehicle

        self.port = free_port()
        self.url = f"udpin://127.0.0.1:{self.port}"
        self.mock = MockVehicle(
            autopilot="px4", targets=[("127.0.0.1", self.port)], disturbance=disturbance, seed=seed
        )
        self.truth: list[tuple[float, tuple[float, float, float]]] = []

    def __enter__(self) -> Mock:
        self.mock.start(asyncio.get_running_loop())
        return self

    def __exit__(self, *exc: Any) -> None:
        self.mock.stop()

    def pos(self) -> tuple[float, float, float]:
        return self.mock.snapshot().pos_ned_m


async def watch(vehicle: Vehicle, mock: Mock, out: list) -> None:
    """(reference position, true position) every 20 ms while tracking."""
    while True:
        await asyncio.sleep(0.02)
        sup = vehicle.runner.supervisor
        if sup is not None and sup.tracking:
            snap = mock.mock.snapshot()
            ref = vehicle.runner.reference_at(snap.clock_s)
            out.append((snap.clock_s, ref, snap.pos_ned_m, sup.state))


async def flight_example() -> dict:
    spec = importlib.util.spec_from_file_location("fly_waypoints", EXAMPLE)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with Mock(WIND, seed=3) as m:
        status = await mod.main(m.url, config())
        snap = m.mock.snapshot()
    return {"status": status, "mode": snap.mode, "sigma_true": snap.sigma_m_s2}


async def flight_step() -> dict:
    trace: list = []
    with Mock("none") as m:
        async with connect(m.url, config()) as v:
            await v.takeoff(2.0)
            await v.engage()
            task = asyncio.get_running_loop().create_task(watch(v, m, trace))
            x, y, z = v.pos_ned_m
            target = (x + 4.0, y - 2.0, z - 1.0)
            v.set_reference(pos_ned_m=target, yaw_rad=0.5)
            await v.hold(9.0)
            end_err = math.dist(m.pos(), target)
            task.cancel()
    return {"trace": trace, "target": target, "end_err": end_err}


async def flight_stall() -> dict:
    trace: list = []
    cfg = config(**{"reference.timeout_s": 2.0, "reference.hold_after_s": 0.3})
    with Mock("none") as m:
        async with connect(m.url, cfg) as v:
            await v.takeoff(2.0)
            await v.engage()
            task = asyncio.get_running_loop().create_task(watch(v, m, trace))
            x, y, z = v.pos_ned_m
            for _ in range(25):  # 0.5 s of a 1 m/s velocity reference, then silence
                v.set_reference(vel_ned_m_s=(1.0, 0.0, 0.0))
                await asyncio.sleep(0.02)
            t_last = v.clock()
            sup = v.runner.supervisor
            while sup.state is State.ENGAGED and v.clock() - t_last < 6.0:
                await asyncio.sleep(0.05)
            t_handback = v.clock()
            held = m.pos()
            with pytest.raises(VehicleError, match="not engaged"):
                v.set_reference(pos_ned_m=(x, y, z))
            task.cancel()
            messages = list(sup.messages)
            state = sup.state
    return {
        "trace": trace,
        "start": (x, y, z),
        "held": held,
        "after_s": t_handback - t_last,
        "messages": messages,
        "state": state,
    }


async def flight_fence() -> dict:
    trace: list = []
    cfg = config(**{"limits.fence.radius_m": 4.0, "limits.fence.max_alt_m": 5.0})
    with Mock("none") as m:
        async with connect(m.url, cfg) as v:
            await v.takeoff(2.0)
            await v.engage()
            task = asyncio.get_running_loop().create_task(watch(v, m, trace))
            x, y, z = v.pos_ned_m
            v.set_reference(pos_ned_m=(x + 50.0, y, z - 30.0))
            await v.hold(10.0)
            fence: Fence = v.runner.supervisor.fence
            task.cancel()
            clipped = v.reference.clipped
            state = v.runner.supervisor.state
    return {"trace": trace, "fence": fence, "clipped": clipped, "state": state, "start": (x, y, z)}


async def flight_pilot_and_exception() -> dict:
    """The pilot switches to POSCTL during fly(); then, re-engaged, an exception in the block."""
    from eso_offboard.core.trajectories import Waypoints

    out: dict[str, Any] = {}
    with Mock("none") as m:
        with pytest.raises(RuntimeError, match="user code failed"):
            async with connect(m.url, config()) as v:
                await v.takeoff(2.0)
                await v.engage()
                x, y, z = v.pos_ned_m
                line = Waypoints(points_ned_m=((0.0, 0.0, 0.0), (4.0, 0.0, 0.0)), origin_ned_m=(x, y, z))
                asyncio.get_running_loop().call_later(2.0, m.mock.inject, "mode_switch:mode=POSCTL")
                try:
                    await v.fly(line)
                except VehicleError as err:
                    out["fly_error"] = str(err)
                out["state_after_switch"] = v.runner.supervisor.state
                out["handbacks_after_switch"] = v.runner.supervisor.handbacks
                await v.engage()  # an explicit request re-engages
                out["reengaged"] = v.runner.supervisor.tracking
                raise RuntimeError("user code failed")
        out["handbacks"] = v.runner.supervisor.handbacks
        out["exit"] = v.runner.exit_code
        await asyncio.sleep(1.5)
        out["mode"] = m.mock.snapshot().mode
    return out


@pytest.fixture(scope="module")
def flights() -> dict:
    async def all_() -> list:
        return await asyncio.gather(
            flight_example(), flight_step(), flight_stall(), flight_fence(), flight_pilot_and_exception()
        )

    ex, step, stall, fence, pilot = run_simulated(all_())
    return {"example": ex, "step": step, "stall": stall, "fence": fence, "pilot": pilot}


def test_example_flies_waypoints_under_wind_and_hands_back(flights: dict) -> None:
    ex = flights["example"]
    st = ex["status"]
    assert st["state"] == "engaged" and st["messages"] == []
    assert st["err_m"] < 0.3
    # the ESO sees the 3 N (1.5 m/s^2) northward push, within the gusts
    assert st["sigma_m_s2"][0] == pytest.approx(ex["sigma_true"][0], abs=0.6)
    assert st["sigma_m_s2"][0] > 0.8
    assert ex["mode"] != "OFFBOARD"  # handed back when the block ended
    # 1.5 m/s^2 sideways takes atan(1.5 / 9.8) = 8.7 deg of the 35 deg tilt budget
    assert 0.15 < st["headroom"]["tilt_share"] < 0.4


def test_a_reference_step_is_eased_in_and_reached(flights: dict) -> None:
    step = flights["step"]
    refs = [r for _, r, _, _ in step["trace"]]
    jumps = [math.dist(a, b) for a, b in zip(refs, refs[1:], strict=False)]
    assert max(jumps) < 0.1  # 20 ms apart: at most 3 m/s, never the 4.6 m step
    assert step["end_err"] < 0.15


def test_a_stalled_reference_is_held_then_handed_back(flights: dict) -> None:
    st = flights["stall"]
    # reference.timeout_s = 2 s after the last reference (20 ms before t_last), seen by a 50 ms
    # poll: 2.0 s in simulated time (the wall clock's scheduling needed up to 2.8 s)
    assert 1.95 < st["after_s"] < 2.1, st["after_s"]
    assert st["state"] is State.IDLE
    assert any("no new reference" in m for m in st["messages"])
    x0 = st["start"][0]
    # 1 m/s for 0.5 s + 0.3 s before the hold: the vehicle held about 0.8 m further on, not more
    assert 0.2 < st["held"][0] - x0 < 1.5


def test_a_reference_outside_the_fence_is_clipped_and_the_vehicle_stays_inside(flights: dict) -> None:
    f = flights["fence"]
    assert f["clipped"] >= 1
    assert f["state"] is State.ENGAGED  # clipped, not handed back
    fence: Fence = f["fence"]
    worst = max(fence.excess_m(p) for _, _, p, _ in f["trace"])
    assert worst < 0.3
    ref_worst = max(fence.excess_m(r) for _, r, _, _ in f["trace"])
    assert ref_worst < 1e-6
    end = f["trace"][-1][2]
    assert math.hypot(end[0] - fence.center_ned_m[0], end[1] - fence.center_ned_m[1]) > 3.5


def test_a_pilot_mode_switch_stops_fly_and_an_exception_hands_back(flights: dict) -> None:
    p = flights["pilot"]
    assert "not engaged" in p["fly_error"] and "POSCTL" in p["fly_error"]
    assert p["state_after_switch"] is State.IDLE and p["handbacks_after_switch"] == 0
    assert p["reengaged"]
    assert p["handbacks"] == 1  # the exception left the block: handed back once
    assert p["mode"] == "AUTO.LOITER"
