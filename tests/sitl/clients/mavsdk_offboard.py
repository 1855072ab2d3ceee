"""MAVSDK-Python (gRPC): one set-point, then offboard.start(), for attitude, position NED, velocity
NED and velocity body (as a MAVSDK user writes it: no pre-streaming), then land."""

from __future__ import annotations

import asyncio

from _common import args, connected, fail, mark
from mavsdk.offboard import Attitude, OffboardError, PositionNedYaw, VelocityBodyYawspeed, VelocityNedYaw


async def main() -> None:
    a = args()
    drone = await connected(a)
    await drone.action.arm()
    await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.62))
    try:
        await drone.offboard.start()
    except OffboardError as exc:
        fail(f"offboard start refused: {exc._result.result}")
    mark("attitude")
    await asyncio.sleep(2.5)
    mark("position")
    await drone.offboard.set_position_ned(PositionNedYaw(4.0, -3.0, -4.0, 90.0))
    await asyncio.sleep(9.0)
    mark("velocity_ned")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(-1.0, 0.0, 0.0, 90.0))
    await asyncio.sleep(4.0)
    mark("velocity_body")  # heading east: body forward is east
    await drone.offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))
    await asyncio.sleep(4.0)
    mark("land")
    await drone.offboard.stop()
    await drone.action.land()
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    mark("done")


if __name__ == "__main__":
    asyncio.run(asyncio.wait_for(main(), timeout=80))
