"""MAVSDK-Python (gRPC): take off, action.goto_location to a point 10 m north, 5 m east, 6 m up."""

from __future__ import annotations

import asyncio
import math

from _common import args, connected, mark

R_EARTH_M = 6378137.0


async def main() -> None:
    a = args()
    lat0, lon0, alt0 = a.home
    drone = await connected(a, "global")
    await drone.action.set_takeoff_altitude(4.0)
    await drone.action.arm()
    await drone.action.takeoff()
    async for pos in drone.telemetry.position():
        if pos.relative_altitude_m > 3.7:
            break
    await asyncio.sleep(1.0)
    lat = lat0 + math.degrees(10.0 / R_EARTH_M)
    lon = lon0 + math.degrees(5.0 / (R_EARTH_M * math.cos(math.radians(lat0))))
    mark("goto", lat=lat, lon=lon)
    await drone.action.goto_location(lat, lon, alt0 + 6.0, 0.0)
    async for pos in drone.telemetry.position():
        d_n = math.radians(pos.latitude_deg - lat) * R_EARTH_M
        d_e = math.radians(pos.longitude_deg - lon) * R_EARTH_M * math.cos(math.radians(lat0))
        if math.hypot(d_n, d_e) < 0.4 and abs(pos.relative_altitude_m - 6.0) < 0.3:
            break
    mark("arrived")
    await asyncio.sleep(2.0)
    mark("land")
    await drone.action.land()
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    mark("done")


if __name__ == "__main__":
    asyncio.run(asyncio.wait_for(main(), timeout=80))
