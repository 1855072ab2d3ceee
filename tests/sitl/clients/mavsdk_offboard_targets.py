"""MAVSDK-Python (gRPC): the offboard_position_ned pattern (take off, one setpoint, start, a
sequence of position/yaw targets each held a while, stop, land), marking each target as it is
sent. Pointed at the mock (the cascade flies it) or at ``eso-offboard proxy`` (the ESO does)."""

from __future__ import annotations

import asyncio

from _common import args, connected, fail, mark
from mavsdk.offboard import OffboardError, PositionNedYaw

TARGETS = ((0.0, 0.0, -3.0, 0.0), (3.0, 0.0, -3.0, 90.0), (3.0, 2.0, -4.0, 0.0))
HOLD_S = 7.0


async def main() -> None:
    a = args()
    drone = await connected(a)
    await drone.action.set_takeoff_altitude(3.0)
    await drone.action.arm()
    await drone.action.takeoff()
    async for pv in drone.telemetry.position_velocity_ned():
        if pv.position.down_m < -2.5:
            break
    await asyncio.sleep(2.0)
    await drone.offboard.set_position_ned(PositionNedYaw(*TARGETS[0]))
    try:
        await drone.offboard.start()
    except OffboardError as exc:
        fail(f"offboard start refused: {exc._result.result}")
    for i, t in enumerate(TARGETS):
        await drone.offboard.set_position_ned(PositionNedYaw(*t))
        mark("target", i=i, target=list(t))
        await asyncio.sleep(HOLD_S)
    await drone.offboard.stop()
    await drone.action.land()
    mark("done")


if __name__ == "__main__":
    asyncio.run(asyncio.wait_for(main(), timeout=100))
