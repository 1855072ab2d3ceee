"""Fly your own references with the ESO controller: a step, then waypoints.

Start a vehicle first, PX4 SITL (it sends to 127.0.0.1:14540) or the bundled mock with a wind::

    python -m sitl --disturbance paper        # or PX4 SITL: make px4_sitl gz_x500

then::

    python examples/fly_waypoints.py udpin://127.0.0.1:14540

It takes off (SITL / the mock only), engages OFFBOARD through the supervisor, sends a 2 m step
(the reference shaper eases it in), flies a square of waypoints, prints the ESO's estimate and
the tracking error, and hands back (hold) when the ``async with`` block ends.
"""

from __future__ import annotations

import asyncio
import logging
import sys

import eso_offboard
from eso_offboard.core.trajectories import Waypoints

log = logging.getLogger("fly_waypoints")


async def main(url: str, config: object = "default", side_m: float = 3.0) -> dict:
    async with eso_offboard.connect(url, config) as vehicle:
        await vehicle.takeoff(2.0)
        await vehicle.engage()
        x, y, z = vehicle.pos_ned_m
        # a step of 2 m north: never flown as a step, the shaper eases it in within the limits
        vehicle.set_reference(pos_ned_m=(x + 2.0, y, z), yaw_rad=0.0)
        await vehicle.hold(4.0)
        # a square, at rest at each corner, then back to the start
        square = Waypoints(
            points_ned_m=((2.0, 0.0, 0.0), (2.0, side_m, 0.0), (2.0 - side_m, side_m, 0.0), (0.0, 0.0, 0.0)),
            origin_ned_m=(x, y, z),
            max_speed_m_s=1.5,
            max_accel_m_s2=1.5,
            hold_s=1.0,
        )
        await vehicle.fly(square, settle_s=2.0)
        status = vehicle.status()
        sx, sy, sz = vehicle.sigma_m_s2
        log.warning(
            "done: error %.2f m, disturbance estimate (%.2f %.2f %.2f) m/s2",
            status["err_m"],
            sx,
            sy,
            sz,
        )
        return status


if __name__ == "__main__":
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    asyncio.run(main(sys.argv[1] if len(sys.argv) > 1 else "udpin://127.0.0.1:14540"))
