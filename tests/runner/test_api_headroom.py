"""The disturbance headroom the ground station reports, and its warning before saturation."""

from __future__ import annotations

import math

import pytest

from eso_offboard.core.loop import Setpoint
from eso_offboard.core.saturation import ForceLimits
from eso_offboard.core.trajectories import TrajectorySample
from eso_offboard.runner.telemetry import GroundStation, disturbance_share

LIM = ForceLimits(max_thrust_n=39.2, min_thrust_n=0.98, max_tilt_rad=math.radians(35.0))


class Recorder:
    """The three ground-station sends, recorded."""

    def __init__(self) -> None:
        self.texts: list[tuple[str, int]] = []
        self.floats: dict[str, float] = {}

    def send_statustext(self, text: bytes, severity: int, chunk_id: int = 0, chunk_seq: int = 0) -> None:
        self.texts.append((text.decode(), severity))

    def send_named_float(self, name: str, value: float) -> None:
        self.floats[name] = value

    def send_debug_vect(self, name: str, v: tuple[float, float, float]) -> None:
        pass


def sp(t_s: float, sigma: tuple[float, float, float]) -> Setpoint:
    ref = TrajectorySample((0.0, 0.0, -2.0), (0.0,) * 3, (0.0,) * 3, 0.0)
    z = (0.0, 0.0, 0.0)
    return Setpoint(True, "", t_s, (1.0, 0.0, 0.0, 0.0), 0.5, z, z, sigma, ref, (0.0, 0.0, -2.0), z)


def test_no_disturbance_takes_no_tilt_and_the_hover_share_of_thrust() -> None:
    tilt, thrust = disturbance_share((0.0, 0.0, 0.0), LIM, 2.0, 9.8)
    assert tilt == 0.0
    assert thrust == pytest.approx(19.6 / 39.2)


def test_a_side_push_at_the_tilt_limit_uses_the_whole_tilt_budget() -> None:
    a = 9.8 * math.tan(math.radians(35.0))  # the push the full 35 degrees just holds
    tilt, thrust = disturbance_share((-a, 0.0, 0.0), LIM, 2.0, 9.8)
    assert tilt == pytest.approx(1.0)
    assert thrust == pytest.approx(2.0 * math.hypot(a, 9.8) / 39.2)


def test_the_warning_comes_once_before_saturation_and_again_after_recovery() -> None:
    rec = Recorder()
    gcs = GroundStation(rec, 10.0, LIM, 2.0, 9.8)
    t = 0.0
    for share in (0.2, 0.5, 0.85, 0.9, 0.95, 0.4, 0.9):
        t += 0.2
        ax = 9.8 * math.tan(share * math.radians(35.0))
        gcs.tick(t, sp(t, (ax, 0.0, 0.0)))
        assert rec.floats["dist_share"] == pytest.approx(max(share, 2.0 * math.hypot(ax, 9.8) / 39.2))
    warnings = [text for text, sev in rec.texts if sev == 4 and text.startswith("eso: ")]
    assert len(warnings) == 2 and gcs.headroom_warnings == 2
    assert "tilt budget" in warnings[0] and "85%" in warnings[0]
    assert gcs.headroom is not None and gcs.headroom["headroom"] == pytest.approx(0.1)
