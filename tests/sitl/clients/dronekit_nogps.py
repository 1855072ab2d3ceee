"""DroneKit-Python 2.9.2: attitude targets in GUIDED_NOGPS (SET_ATTITUDE_TARGET with a thrust that
ArduPilot reads as a climb-rate demand around 0.5)."""

from __future__ import annotations

import math
import time

from _common import args, fail, mark
from dronekit import VehicleMode, connect


def quaternion(roll_deg: float, pitch_deg: float, yaw_deg: float) -> list[float]:
    r, p, y = (math.radians(v) / 2.0 for v in (roll_deg, pitch_deg, yaw_deg))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]  # fmt: skip


def hold(vehicle, seconds: float, roll: float, pitch: float, thrust: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = vehicle.message_factory.set_attitude_target_encode(
            0, 1, 1, 0b00000111, quaternion(roll, pitch, 0.0), 0, 0, 0, thrust
        )
        vehicle.send_mavlink(msg)
        time.sleep(0.05)


def main() -> None:
    a = args()
    vehicle = connect(f"udp:127.0.0.1:{a.port}", wait_ready=True, timeout=30, heartbeat_timeout=30)
    vehicle.mode = VehicleMode("GUIDED_NOGPS")
    end = time.monotonic() + 5
    while vehicle.mode.name != "GUIDED_NOGPS":
        if time.monotonic() > end:
            fail("no GUIDED_NOGPS")
        time.sleep(0.1)
    vehicle.armed = True
    while not vehicle.armed:
        time.sleep(0.1)
    mark("climb")
    hold(vehicle, 3.0, 0.0, 0.0, 0.75)
    mark("pitch")  # nose down 10 deg, altitude held (thrust 0.5 = zero climb rate)
    hold(vehicle, 2.5, 0.0, -10.0, 0.5)
    mark("level")
    hold(vehicle, 1.5, 0.0, 0.0, 0.5)
    mark("descend")
    hold(vehicle, 2.0, 0.0, 0.0, 0.3)
    mark("done")
    vehicle.close()


if __name__ == "__main__":
    main()
