"""The fence in flight (docs/quality.md R18): a reference that leaves it is clipped, and a vehicle
pushed out of it is handed back; judged on the mock's true state. Both flights fly concurrently in
simulated time (eso_offboard.clock)."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import fly_mock
from eso_offboard.runner.runner import EXIT_DISENGAGED, EXIT_OK, Runner

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def cfg(**over: Any):
    base = {"supervisor.engage": "auto", "supervisor.auto_arm": True}
    return load_config("default", {**base, **over})


def test_a_climbing_reference_is_clipped_and_a_vehicle_blown_out_is_handed_back() -> None:
    heights: list[float] = []

    async def watch(runner: Runner, mock: Any) -> None:
        while True:
            heights.append(-mock.snapshot().pos_ned_m[2])
            await asyncio.sleep(0.05)

    climb = cfg(
        **{"trajectory.kind": "helix", "trajectory.radius_m": 1.0, "trajectory.climb_rate_m_s": 1.0},
        **{"limits.fence.max_alt_m": 4.0, "supervisor.duration_s": 10.0},
    )
    # 25 N of side force: more than a 2 kg vehicle at 35 degrees can hold (13.7 N)
    blown = cfg(**{"trajectory.kind": "hover", "limits.fence.radius_m": 3.0, "limits.fence.margin_m": 1.0})

    async def go():
        return await asyncio.gather(
            fly_mock(climb, disturbance="none", during=watch),
            fly_mock(
                blown, disturbance={"constant_n": [25.0, 0.0, 0.0]}, runner_kw={"exit_on_disengage": True}
            ),
        )

    clipped, out = run_simulated(go())
    assert clipped.exit_code == EXIT_OK, clipped.messages
    assert clipped.runner.loop.clipped > 100  # the helix would climb to 12 m
    assert max(heights) < 4.3, max(heights)
    assert out.exit_code == EXIT_DISENGAGED and "outside the fence" in out.messages[-1], out.messages
    assert out.runner.supervisor.handbacks == 1 and out.mock.snapshot().mode == "AUTO.LOITER"
