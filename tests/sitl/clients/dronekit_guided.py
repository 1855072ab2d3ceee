"""DroneKit-Python 2.9.2: connect(wait_ready=True), home from the mission download, arm in GUIDED,
simple_takeoff, simple_goto (with groundspeed), LAND."""

from __future__ import annotations

import math
import time

from _common import args, fail, mark
from dronekit import LocationGlobalRelative, VehicleMode, connect

R_EARTH_M = 6378137.0


def wait(cond, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > end:
            fail(f"timed out: {what}")
        time.sleep(0.1)


def main() -> None:
    a = args()
    vehicle = connect(f"udp:127.0.0.1:{a.port}", wait_ready=True, timeout=30, heartbeat_timeout=30)
    mark("connected", gps_fix=vehicle.gps_0.fix_type, sats=vehicle.gps_0.satellites_visible)
    cmds = vehicle.commands
    cmds.download()
    cmds.wait_ready()
    home = vehicle.home_location
    mark("home", lat=home.lat, lon=home.lon, alt=home.alt)
    wait(lambda: vehicle.is_armable, 15, "is_armable")
    vehicle.mode = VehicleMode("GUIDED")
    wait(lambda: vehicle.mode.name == "GUIDED", 5, "GUIDED")
    vehicle.armed = True
    wait(lambda: vehicle.armed, 5, "armed")
    vehicle.simple_takeoff(5.0)
    mark("takeoff")
    wait(lambda: vehicle.location.global_relative_frame.alt >= 4.75, 15, "take-off altitude")
    lat0, lon0 = home.lat, home.lon
    target = LocationGlobalRelative(lat0 + math.degrees(10.0 / R_EARTH_M), lon0, 5.0)
    mark("goto")
    vehicle.simple_goto(target, groundspeed=3.0)

    def dist() -> float:
        loc = vehicle.location.global_relative_frame
        d_n = math.radians(loc.lat - target.lat) * R_EARTH_M
        d_e = math.radians(loc.lon - target.lon) * R_EARTH_M * math.cos(math.radians(lat0))
        return math.hypot(d_n, d_e)

    wait(lambda: dist() < 0.5, 20, "goto target")
    mark("arrived")
    time.sleep(1.0)
    vehicle.mode = VehicleMode("LAND")
    mark("land")
    wait(lambda: not vehicle.armed, 30, "disarmed after landing")
    mark("done")
    vehicle.close()


if __name__ == "__main__":
    main()
