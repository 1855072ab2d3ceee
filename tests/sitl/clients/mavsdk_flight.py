"""MAVSDK-Python (gRPC): telemetry (health, gps_info, position, battery), action.takeoff, land."""

from __future__ import annotations

import asyncio

from _common import args, connected, fail, mark


async def first(stream):
    async for item in stream:
        return item


async def main() -> None:
    a = args()
    drone = await connected(a, "global")
    gps = await asyncio.wait_for(first(drone.telemetry.gps_info()), 10)
    if gps.num_satellites < 6 or "FIX_3D" not in str(gps.fix_type):
        fail(f"gps_info: {gps}")
    bat = await asyncio.wait_for(first(drone.telemetry.battery()), 10)
    home = await asyncio.wait_for(first(drone.telemetry.home()), 10)
    mark("telemetry", sats=gps.num_satellites, fix=str(gps.fix_type), battery=bat.remaining_percent,
         home=[home.latitude_deg, home.longitude_deg, home.absolute_altitude_m])  # fmt: skip
    await drone.action.set_takeoff_altitude(5.0)
    await drone.action.arm()
    await drone.action.takeoff()
    mark("takeoff")
    async for pos in drone.telemetry.position():
        if pos.relative_altitude_m > 4.7:
            break
    await asyncio.sleep(2.0)
    pos = await first(drone.telemetry.position())
    mark("hover", lat=pos.latitude_deg, lon=pos.longitude_deg, rel_alt=pos.relative_altitude_m,
         abs_alt=pos.absolute_altitude_m)  # fmt: skip
    await drone.action.land()
    mark("land")
    async for in_air in drone.telemetry.in_air():
        if not in_air:
            break
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    mark("done")


if __name__ == "__main__":
    asyncio.run(asyncio.wait_for(main(), timeout=80))
