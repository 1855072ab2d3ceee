"""SET_POSITION_TARGET_GLOBAL_INT positions in the vehicle's local frame, as each autopilot
converts them (pure), checked against the mock's own geodesy and closed-form distances."""

from __future__ import annotations

import math

import pytest

from eso_offboard.proxy.frames import FrameError
from eso_offboard.proxy.geo import (
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT_INT,
    PX4_EARTH_RADIUS_M,
    GeoPoint,
    global_to_local,
    origin_from_home,
)
from eso_offboard_sitl.geodesy import EARTH_RADIUS_M, global_to_ned, ned_to_global

ORIGIN = GeoPoint(47.397742, 8.545594, 488.0)  # PX4 SITL's default home


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("ned", [(30.0, 40.0, -5.0), (-120.0, 15.0, -20.0), (0.0, -250.0, 3.0)])
def test_a_point_given_by_the_mocks_geodesy_comes_back_where_it_was(autopilot: str, ned: tuple) -> None:
    lat, lon, alt = ned_to_global(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m, ned)
    got = global_to_local(autopilot, FRAME_GLOBAL_INT, lat, lon, alt, origin=ORIGIN, home_alt_m=None)
    # the mock's sphere is WGS-84's 6378.137 km; ArduPilot's scaling factor is of 6378.1 km (equal
    # to 1e-5), PX4's lib/geo sphere 6371 km (0.11 % short)
    tol = 1e-5 if autopilot == "ardupilot" else 1.0 - PX4_EARTH_RADIUS_M / EARTH_RADIUS_M
    dist = math.hypot(ned[0], ned[1])
    assert math.hypot(got[0] - ned[0], got[1] - ned[1]) <= tol * dist * 1.05 + 1e-6, got
    assert got[2] == pytest.approx(ned[2], abs=1e-6)
    # and the mock reads the target back in its own frame the same way
    back = global_to_ned(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m, lat, lon, alt)
    assert math.dist(back, ned) < 1e-6


def test_px4_projects_a_meridian_step_to_its_arc_length_on_its_sphere() -> None:
    lat = ORIGIN.lat_deg + math.degrees(100.0 / PX4_EARTH_RADIUS_M)
    n, e, _ = global_to_local(
        "px4", FRAME_GLOBAL_INT, lat, ORIGIN.lon_deg, 488.0, origin=ORIGIN, home_alt_m=None
    )
    assert n == pytest.approx(100.0, abs=1e-6) and e == pytest.approx(0.0, abs=1e-6)


def test_ardupilot_scales_longitude_by_the_mean_latitude() -> None:
    lon = ORIGIN.lon_deg + 1e-3
    _, e, _ = global_to_local(
        "ardupilot", FRAME_GLOBAL_INT, ORIGIN.lat_deg, lon, 488.0, origin=ORIGIN, home_alt_m=None
    )
    assert e == pytest.approx(1e4 * 0.011131884502145034 * math.cos(math.radians(ORIGIN.lat_deg)), rel=1e-9)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_altitudes_amsl_and_above_home(autopilot: str) -> None:
    here = (ORIGIN.lat_deg, ORIGIN.lon_deg)
    amsl = global_to_local(autopilot, FRAME_GLOBAL_INT, *here, 491.0, origin=ORIGIN, home_alt_m=490.0)
    assert amsl[2] == pytest.approx(-3.0)  # 3 m above the origin's 488 m
    rel = global_to_local(
        autopilot, FRAME_GLOBAL_RELATIVE_ALT_INT, *here, 3.0, origin=ORIGIN, home_alt_m=490.0
    )
    assert rel[2] == pytest.approx(-5.0)  # 3 m above a home 2 m above the origin


def test_the_origin_from_home_position_undoes_homes_local_offset() -> None:
    home_ned = (10.0, -4.0, -2.0)  # home 10 m north, 4 m west, 2 m above the origin
    lat, lon, alt = ned_to_global(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m, home_ned)
    origin = origin_from_home(GeoPoint(lat, lon, alt), home_ned)
    assert origin.alt_m == pytest.approx(ORIGIN.alt_m)
    assert math.dist(global_to_ned(*ORIGIN, origin.lat_deg, origin.lon_deg, origin.alt_m), (0, 0, 0)) < 0.02
    assert origin_from_home(ORIGIN, (0.0, 0.0, 0.0)) == ORIGIN


@pytest.mark.parametrize(
    ("frame", "point", "origin", "home_alt", "why"),
    [
        (FRAME_GLOBAL_INT, (47.4, 8.5, 500.0), None, None, "local origin is unknown"),
        (FRAME_GLOBAL_RELATIVE_ALT_INT, (47.4, 8.5, 3.0), ORIGIN, None, "home altitude is unknown"),
        (FRAME_GLOBAL_TERRAIN_ALT_INT, (47.4, 8.5, 3.0), ORIGIN, 488.0, "terrain data"),
        (1, (47.4, 8.5, 3.0), ORIGIN, 488.0, "coordinate frame 1 unsupported"),
        (FRAME_GLOBAL_INT, (95.0, 8.5, 3.0), ORIGIN, 488.0, "invalid global position"),
        (FRAME_GLOBAL_INT, (47.4, math.nan, 3.0), ORIGIN, 488.0, "invalid global position"),
    ],
)
def test_refusals_say_why(
    frame: int, point: tuple, origin: GeoPoint | None, home_alt: float | None, why: str
) -> None:
    for autopilot in ("px4", "ardupilot"):
        with pytest.raises(FrameError, match=why):
            global_to_local(autopilot, frame, *point, origin=origin, home_alt_m=home_alt)
