"""The mock's own flat-earth geodesy around home: local NED metres <-> WGS-84 degrees.

An equirectangular projection on a sphere of the WGS-84 equatorial radius, good to centimetres
over the few hundred metres a test flies. PX4 (``lib/geo/geo.cpp``, azimuthal equidistant) and
ArduPilot (``AP_Common/Location.cpp``, scaled longitude) use other projections; the difference is
below a millimetre at these distances.
"""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6378137.0  # WGS-84 semi-major axis

Vec3 = tuple[float, float, float]


def ned_to_global(home_lat_deg: float, home_lon_deg: float, home_alt_m: float, pos_ned_m: Vec3) -> Vec3:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED position relative to home."""
    lat = home_lat_deg + math.degrees(pos_ned_m[0] / EARTH_RADIUS_M)
    lon = home_lon_deg + math.degrees(pos_ned_m[1] / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))))
    return lat, lon, home_alt_m - pos_ned_m[2]


def global_to_ned(
    home_lat_deg: float,
    home_lon_deg: float,
    home_alt_m: float,
    lat_deg: float,
    lon_deg: float,
    alt_amsl_m: float,
) -> Vec3:
    """Local NED position (m) of a WGS-84 point relative to home (the inverse of :func:`ned_to_global`)."""
    north = math.radians(lat_deg - home_lat_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - home_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))
    return north, east, home_alt_m - alt_amsl_m
