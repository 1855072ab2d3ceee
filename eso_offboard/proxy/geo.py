"""A planner's SET_POSITION_TARGET_GLOBAL_INT position in the vehicle's local NED frame, the way
the identified autopilot converts it. Pure.

Both autopilots fly a global target in their local frame, whose origin is the estimator's
origin (what GPS_GLOBAL_ORIGIN reports; the vehicle's HOME_POSITION carries the same origin
implicitly: home's lat/lon/alt and home's own local x/y/z):

- PX4 (``src/modules/mavlink/mavlink_receiver.cpp``,
  ``handle_message_set_position_target_global_int``): the position is used only when none of
  x/y/z is ignored; lat/lon projected around the local origin (``lib/geo``, azimuthal
  equidistant on a sphere of 6371 km); ``MAV_FRAME_GLOBAL_INT`` (5): ``z = origin_alt - alt``
  (AMSL); ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` (6): ``alt`` above home, needs the home
  altitude; ``MAV_FRAME_GLOBAL_TERRAIN_ALT_INT`` (11) needs a terrain estimate; any other frame
  refused. (PX4's relative-altitude line reads ``home.alt - alt - origin_alt``: the same as
  ``origin_alt - (home.alt + alt)`` when home is at the origin's altitude, as it is when the
  origin is set at home; this module uses the latter.)
- ArduPilot Copter (``ArduCopter/GCS_Mavlink.cpp``, ``SET_POSITION_TARGET_GLOBAL_INT``; the
  frame to ``Location::AltFrame`` mapping in ``GCS_MAVLink/GCS_Common.cpp``): any of x/y/z
  ignored ignores the position; ``GLOBAL_INT`` absolute, ``GLOBAL_RELATIVE_ALT_INT`` above home,
  ``GLOBAL_TERRAIN_ALT_INT`` above terrain (terrain data needed); the offset from the EKF origin
  by ``Location::get_distance_NE`` (``AP_Common/Location.cpp``: latitude and longitude
  differences scaled by ``LOCATION_SCALING_FACTOR``, longitude by the cosine of the mean
  latitude).

The proxy has no terrain data: terrain-relative targets are refused, as are targets while the
origin (or, for relative altitude, home) is unknown.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from eso_offboard.core.vec3 import Vec3
from eso_offboard.proxy.frames import FrameError

FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_TERRAIN_ALT_INT = 5, 6, 11
PX4_EARTH_RADIUS_M = 6371000.0  # lib/geo CONSTANTS_RADIUS_OF_EARTH
# AP_Common/Location.h: metres per 1e-7 degree (a sphere of 6378.1 km)
AP_LOCATION_SCALING_FACTOR = 0.011131884502145034


class GeoPoint(NamedTuple):
    """A WGS-84 point: degrees, degrees, metres AMSL."""

    lat_deg: float
    lon_deg: float
    alt_m: float


def valid_point(lat_deg: float, lon_deg: float, alt_m: float) -> bool:
    """Finite, a real latitude and longitude, an altitude within -1 km..100 km."""
    return (
        all(math.isfinite(v) for v in (lat_deg, lon_deg, alt_m))
        and -90.0 <= lat_deg <= 90.0
        and -180.0 <= lon_deg <= 180.0
        and -1000.0 <= alt_m <= 100_000.0
    )


def _px4_project(origin: GeoPoint, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(origin.lat_deg), math.radians(origin.lon_deg)
    cos_dlon = math.cos(lon - lon0)
    arg = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_dlon
    c = math.acos(max(-1.0, min(1.0, arg)))
    k = 1.0 if abs(c) < 1e-12 else c / math.sin(c)
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_dlon)
    east = k * math.cos(lat) * math.sin(lon - lon0)
    return north * PX4_EARTH_RADIUS_M, east * PX4_EARTH_RADIUS_M


def _ap_distance_ne(origin: GeoPoint, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    dlat_e7 = (lat_deg - origin.lat_deg) * 1e7
    dlon_deg = (lon_deg - origin.lon_deg + 180.0) % 360.0 - 180.0  # Location::diff_longitude
    scale = max(0.01, math.cos(math.radians((lat_deg + origin.lat_deg) / 2.0)))
    return dlat_e7 * AP_LOCATION_SCALING_FACTOR, dlon_deg * 1e7 * AP_LOCATION_SCALING_FACTOR * scale


def origin_from_home(home: GeoPoint, home_local_ned_m: Vec3) -> GeoPoint:
    """The local origin from HOME_POSITION: home's lat/lon/alt less home's own local position
    (its x/y/z; zero when home is the origin)."""
    n, e, d = home_local_ned_m
    lat = home.lat_deg - math.degrees(n / PX4_EARTH_RADIUS_M)
    scale = max(0.01, math.cos(math.radians(home.lat_deg)))
    lon = home.lon_deg - math.degrees(e / (PX4_EARTH_RADIUS_M * scale))
    return GeoPoint(lat, lon, home.alt_m + d)


def global_to_local(
    autopilot: str,
    frame: int,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    *,
    origin: GeoPoint | None,
    home_alt_m: float | None,
) -> Vec3:
    """The local NED position (m from ``origin``) ``autopilot`` (``px4`` / ``ardupilot``) would
    fly for a global target in ``frame``, or :class:`FrameError` (module docstring)."""
    who = "PX4" if autopilot == "px4" else "ArduPilot"
    if frame == FRAME_GLOBAL_TERRAIN_ALT_INT:
        raise FrameError(f"frame {frame} GLOBAL_TERRAIN_ALT_INT needs terrain data the proxy does not have")
    if frame not in (FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT):
        raise FrameError(
            f"coordinate frame {frame} unsupported for a global target ({who} takes 5 GLOBAL_INT, "
            "6 GLOBAL_RELATIVE_ALT_INT, 11 GLOBAL_TERRAIN_ALT_INT)"
        )
    if not valid_point(lat_deg, lon_deg, alt_m):
        raise FrameError(f"invalid global position lat {lat_deg}, lon {lon_deg}, alt {alt_m}")
    if origin is None:
        raise FrameError("the vehicle's local origin is unknown (no GPS_GLOBAL_ORIGIN or HOME_POSITION yet)")
    if frame == FRAME_GLOBAL_RELATIVE_ALT_INT:
        if home_alt_m is None:
            raise FrameError("the vehicle's home altitude is unknown (no HOME_POSITION yet)")
        alt_m = home_alt_m + alt_m
    if autopilot == "px4":
        north, east = _px4_project(origin, lat_deg, lon_deg)
    else:
        north, east = _ap_distance_ne(origin, lat_deg, lon_deg)
    return (north, east, origin.alt_m - alt_m)
