"""A planner's SET_POSITION_TARGET_GLOBAL_INT position in the vehicle's local NED frame, the way
the identified autopilot converts it. Pure.

Both autopilots fly a global target in their local frame, whose origin is the estimator's
origin (what GPS_GLOBAL_ORIGIN reports; the vehicle's HOME_POSITION carries the same origin
implicitly: home's lat/lon/alt and home's own local x/y/z). What they share is here:

- the frames (PX4 ``src/modules/mavlink/mavlink_receiver.cpp``,
  ``handle_message_set_position_target_global_int``; ArduCopter ``ArduCopter/GCS_Mavlink.cpp``,
  ``SET_POSITION_TARGET_GLOBAL_INT``, the frame to ``Location::AltFrame`` mapping in
  ``GCS_MAVLink/GCS_Common.cpp``): ``MAV_FRAME_GLOBAL_INT`` (5): ``z = origin_alt - alt``
  (AMSL); ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` (6): ``alt`` above home, needs the home
  altitude; ``MAV_FRAME_GLOBAL_TERRAIN_ALT_INT`` (11) needs a terrain estimate; any other frame
  refused. (PX4's relative-altitude line reads ``home.alt - alt - origin_alt``: the same as
  ``origin_alt - (home.alt + alt)`` when home is at the origin's altitude, as it is when the
  origin is set at home; this module uses the latter.) Both use the position only when none of
  x/y/z is ignored (the proxy's rule).
- What differs, the horizontal placement of lat/lon around the origin, is the autopilot
  module's ``local_ne`` (PX4: ``lib/geo``'s azimuthal equidistant projection on a sphere of
  6371 km; ArduPilot: ``Location::get_distance_NE``).

The proxy has no terrain data: terrain-relative targets are refused, as are targets while the
origin (or, for relative altitude, home) is unknown.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from eso_offboard.autopilot import Autopilot, autopilot_for
from eso_offboard.autopilot.frames import (
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_GLOBAL_TERRAIN_ALT_INT,
    FrameError,
)
from eso_offboard.autopilot.px4 import EARTH_RADIUS_M as PX4_EARTH_RADIUS_M
from eso_offboard.core.vec3 import Vec3

__all__ = ["FRAME_GLOBAL_INT", "FRAME_GLOBAL_RELATIVE_ALT_INT", "FRAME_GLOBAL_TERRAIN_ALT_INT",
           "PX4_EARTH_RADIUS_M", "FrameError", "GeoPoint", "global_to_local", "origin_from_home",
           "valid_point"]  # fmt: skip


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


def origin_from_home(home: GeoPoint, home_local_ned_m: Vec3) -> GeoPoint:
    """The local origin from HOME_POSITION: home's lat/lon/alt less home's own local position
    (its x/y/z; zero when home is the origin), by the local inverse of a sphere's projection
    (PX4's radius; home is metres from the origin, where the autopilots' placements agree)."""
    n, e, d = home_local_ned_m
    lat = home.lat_deg - math.degrees(n / PX4_EARTH_RADIUS_M)
    scale = max(0.01, math.cos(math.radians(home.lat_deg)))
    lon = home.lon_deg - math.degrees(e / (PX4_EARTH_RADIUS_M * scale))
    return GeoPoint(lat, lon, home.alt_m + d)


def global_to_local(
    autopilot: Autopilot | str,
    frame: int,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    *,
    origin: GeoPoint | None,
    home_alt_m: float | None,
) -> Vec3:
    """The local NED position (m from ``origin``) ``autopilot`` (its module, or its name) would
    fly for a global target in ``frame``, or :class:`FrameError` (module docstring); an
    autopilot that is not registered raises :class:`~eso_offboard.autopilot.UnsupportedAutopilot`."""
    ap = autopilot_for(autopilot) if isinstance(autopilot, str) else autopilot
    who = ap.display_name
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
    north, east = ap.local_ne(origin.lat_deg, origin.lon_deg, lat_deg, lon_deg)
    return (north, east, origin.alt_m - alt_m)
