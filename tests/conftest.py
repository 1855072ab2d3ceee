"""Tests fly in simulated time (:mod:`eso_offboard.clock`) unless marked ``wallclock``.

``sim_loop``: a fresh simulated-time event loop for a test that drives the mock synchronously
(``MockVehicle.start(sim_loop)``, ``MiniClient(loop=sim_loop)``); async flights use
``run_simulated(coro)``.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from eso_offboard.clock import SimulatedEventLoop


@pytest.fixture
def sim_loop() -> Iterator[SimulatedEventLoop]:
    loop = SimulatedEventLoop()
    yield loop
    loop.close()
