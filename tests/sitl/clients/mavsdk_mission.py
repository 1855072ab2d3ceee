"""MAVSDK-Python (gRPC): upload a three-waypoint mission, download it back, fly it, return home."""

from __future__ import annotations

import asyncio
import math

from _common import args, connected, fail, mark
from mavsdk.mission import MissionItem, MissionPlan

R_EARTH_M = 6378137.0
WAYPOINTS_NE = [(0.0, 0.0), (8.0, 0.0), (8.0, 8.0)]


def item(lat: float, lon: float) -> MissionItem:
    return MissionItem(
        lat, lon, 4.0, 3.0, True, float("nan"), float("nan"), MissionItem.CameraAction.NONE,
        float("nan"), float("nan"), 1.0, float("nan"), float("nan"), MissionItem.VehicleAction.NONE,
    )  # fmt: skip


async def main() -> None:
    a = args()
    lat0, lon0, _ = a.home
    drone = await connected(a, "global")
    items = []
    for n, e in WAYPOINTS_NE:
        lat = lat0 + math.degrees(n / R_EARTH_M)
        lon = lon0 + math.degrees(e / (R_EARTH_M * math.cos(math.radians(lat0))))
        items.append(item(lat, lon))
    await drone.mission.set_return_to_launch_after_mission(True)
    await drone.mission.upload_mission(MissionPlan(items))
    back = await drone.mission.download_mission()
    if len(back.mission_items) != len(items):
        fail(f"downloaded {len(back.mission_items)} items, uploaded {len(items)}")
    await drone.param.set_param_float("RTL_RETURN_ALT", 6.0)
    await drone.action.arm()
    await drone.mission.start_mission()
    mark("mission")
    async for progress in drone.mission.mission_progress():
        mark("progress", current=progress.current, total=progress.total)
        if progress.current == progress.total:
            break
    mark("finished")
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    mark("done")


if __name__ == "__main__":
    asyncio.run(asyncio.wait_for(main(), timeout=85))
