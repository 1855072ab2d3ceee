"""A MAVLink-speaking mock multirotor with PX4 and ArduPilot behaviour.

Independent of :mod:`eso_offboard`'s math and conversions on purpose: a frame or sign error on
either side must show up as a failed flight.

    from sitl import MockVehicle
    with MockVehicle(autopilot="px4", targets=[("127.0.0.1", port)]) as mv:
        print(mv.address, mv.snapshot())
"""

from sitl.faults import Fault, FaultError, parse_fault
from sitl.profile import DisturbanceProfile, Profile, ProfileError, SensorProfile, load_profile
from sitl.vehicle import MockVehicle, Snapshot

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
