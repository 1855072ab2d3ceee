"""A MAVLink-speaking mock multirotor with PX4 and ArduPilot behaviour.

Independent of :mod:`eso_offboard`'s math and conversions on purpose: a frame or sign error on
either side must show up as a failed flight.

    from eso_offboard_sitl import MockVehicle
    with MockVehicle(autopilot="px4", targets=[("127.0.0.1", port)]) as mv:
        print(mv.address, mv.snapshot())
"""

from typing import TYPE_CHECKING, Any

from .faults import Fault, FaultError, parse_fault
from .profile import DisturbanceProfile, Profile, ProfileError, SensorProfile, load_profile

if TYPE_CHECKING:
    from .vehicle import MockVehicle, Snapshot


def __getattr__(name: str) -> Any:
    # MockVehicle pulls in pymavlink: import it on first use so `eso-offboard --help` stays fast.
    if name in ("MockVehicle", "Snapshot"):
        from . import vehicle

        return getattr(vehicle, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "DisturbanceProfile",
    "Fault",
    "FaultError",
    "MockVehicle",
    "Profile",
    "ProfileError",
    "SensorProfile",
    "Snapshot",
    "load_profile",
    "parse_fault",
]
