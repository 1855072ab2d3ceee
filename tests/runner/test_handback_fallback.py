"""A hand-back the vehicle refuses is not the end of it: ArduCopter refuses BRAKE (and LOITER)
without a position (``Copter::set_mode``: ``requires_GPS()``, "requires position"), which is
exactly when a companion hands back for a stale estimate; the runner then asks for LAND, which
needs none, instead of leaving the vehicle in GUIDED without setpoints. On the mock's ArduPilot
with its own estimate lost mid-flight (fault ``position_lost``: no LOCAL_POSITION_NED, position
modes refused), judged on its truth."""

from __future__ import annotations

import asyncio

import pytest

from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import fly_mock

pytestmark = pytest.mark.flight


@pytest.mark.timeout(120)
def test_brake_refused_without_a_position_falls_back_to_land_and_the_vehicle_lands() -> None:
    cfg = load_config(
        "default",
        {"supervisor.engage": "auto", "supervisor.auto_arm": True, "trajectory.kind": "hover"},
    )  # fmt: skip
    seen: list[tuple[float, str, bool, bool]] = []
    fault_at: list[float] = []

    async def during(runner, mock) -> None:  # type: ignore[no-untyped-def]
        while getattr(runner.supervisor, "track_start_s", None) is None:
            await asyncio.sleep(0.05)
        await asyncio.sleep(2.0)
        fault_at.append(mock.sim_time())
        mock.inject("position_lost")
        while mock.sim_time() - fault_at[0] < 12.0:
            s = mock.snapshot()
            seen.append((mock.sim_time() - fault_at[0], s.mode, s.armed, s.landed))
            await asyncio.sleep(0.1)
        runner.request_stop("seen enough")

    r = run_simulated(
        fly_mock(cfg, autopilot="ardupilot", disturbance=None, seed=1, during=during,
                 runner_kw={"exit_on_disengage": False})
    )  # fmt: skip
    modes = [m for _, m, _, _ in seen]
    assert "BRAKE" not in modes and "LAND" in modes, modes
    to_land = next(t for t, m, _, _ in seen if m == "LAND")
    assert to_land < 0.6, to_land  # the stale estimate (0.2 s), BRAKE refused, LAND at once
    assert any(landed for *_, landed in seen), seen[-1]  # it came down
    assert any("stale" in m for m in r.messages), r.messages
    assert r.runner.handback_failed is False
