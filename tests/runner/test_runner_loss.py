"""R4 (docs/quality.md): 30 % random packet loss both ways for 60 s while engaged. Liveness is
any message from the pinned vehicle and the mode comes from heartbeats, so the flight goes on:
no offboard loss in the mock, tracking within 1.5x of the same flight without loss. Both flights
fly concurrently in simulated time (eso_offboard.clock): the minute of loss takes seconds."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from eso_offboard.clock import now_s, run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import fly_mock
from eso_offboard.runner.runner import EXIT_OK, Runner

LOSS_S = 60.0

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def lossy(modes: list[str]):  # type: ignore[no-untyped-def]
    async def during(runner: Runner, mock: Any) -> None:
        t0 = now_s()
        while runner.supervisor is None or runner.supervisor.track_start_s is None:
            assert now_s() - t0 < 30.0
            await asyncio.sleep(0.02)
        mock.inject(f"packet_loss:direction=both,probability=0.3@0+{LOSS_S:g}")
        end = now_s() + LOSS_S
        while now_s() < end:
            modes.append(mock.snapshot().mode)
            await asyncio.sleep(0.1)

    return during


@pytest.mark.timeout(200)
def test_r4_thirty_percent_loss_both_ways_for_a_minute() -> None:
    # At 50 Hz and 30 % loss, 10 samples in a row (the default 0.2 s stale limit) go missing
    # within a minute with a probability of ~1 %, 15 in a row (0.3 s) of ~0.005 %: a lossy link
    # wants a larger loop.stale_s, and this is the setting it is flown with.
    cfg = load_config(
        "default",
        {"supervisor.engage": "auto", "supervisor.auto_arm": True, "trajectory.kind": "hover",
         "supervisor.duration_s": LOSS_S + 3.0, "loop.stale_s": 0.3},
    )  # fmt: skip
    modes: list[str] = []

    async def go():
        return await asyncio.gather(fly_mock(cfg, seed=4), fly_mock(cfg, seed=5, during=lossy(modes)))

    nominal, lost = run_simulated(go())
    assert nominal.exit_code == EXIT_OK and lost.exit_code == EXIT_OK, (nominal.messages, lost.messages)
    assert modes and set(modes) == {"OFFBOARD"}  # never an offboard-loss failsafe
    assert lost.runner.supervisor.handbacks == 1 and not lost.messages  # only the end
    assert lost.rms_pos_err_m <= 1.5 * nominal.rms_pos_err_m, (nominal.summary(), lost.summary())
