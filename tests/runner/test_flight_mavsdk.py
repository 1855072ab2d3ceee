"""``--backend mavsdk``: the same runner and supervisor fly the paper helix through MAVSDK's
Offboard/Telemetry/Action plugins against the mock's PX4 personality (~20 s). On the wall clock
(``wallclock``): MAVSDK's C++ core (mavsdk_server) runs in threads of its own that a simulated-time
loop cannot step."""

from __future__ import annotations

import asyncio

import pytest

pytest.importorskip("mavsdk")

from eso_offboard.config import load_config  # noqa: E402
from eso_offboard.link.mavsdk_backend import euler_deg_from_q  # noqa: E402
from eso_offboard.runner.assemble import build_link  # noqa: E402
from eso_offboard.runner.mockflight import fly_mock  # noqa: E402

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def test_euler_conversion_matches_known_attitudes() -> None:
    assert euler_deg_from_q((1.0, 0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    r, p, y = euler_deg_from_q((0.9659258, 0.0, 0.0, 0.2588190))  # yaw 30 deg
    assert abs(y - 30.0) < 1e-4 and abs(r) < 1e-9 and abs(p) < 1e-9
    r, p, y = euler_deg_from_q((0.9914449, 0.1305262, 0.0, 0.0))  # roll 15 deg
    assert abs(r - 15.0) < 1e-4


@pytest.mark.wallclock
@pytest.mark.timeout(90)
def test_mavsdk_backend_flies_the_helix_through_the_same_supervisor() -> None:
    over = {"supervisor.engage": "auto", "supervisor.auto_arm": True, "supervisor.duration_s": 14.0}
    cfg = load_config("default", over)
    r = asyncio.run(fly_mock(cfg, link_factory=lambda c, url: build_link(c, url, backend="mavsdk")))
    assert r.exit_code == 0, r.messages
    assert r.rms_pos_err_m < 0.15, r.summary()  # measured ~0.07 m: arrival-stamped samples
    assert r.mock.snapshot().mode == "AUTO.LOITER"  # handed back (Hold) at the end
