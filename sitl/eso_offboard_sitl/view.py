"""What the MAVLink server may see of the vehicle: a state snapshot, the parameters, the clock.

:class:`VehicleView` is the narrow interface :class:`~.mavserver.MavServer` is written against;
:class:`~.vehicle.MockVehicle` implements it. The server never imports the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

from . import rotation as rot
from .autopilot import Autopilot

Vec3 = tuple[float, float, float]


class Snapshot(NamedTuple):
    """A consistent copy of the true state (NED, SI). A named tuple: the server takes one per
    batch of telemetry, hundreds a second, and a frozen dataclass costs 9 us to build."""

    t_s: float  # seconds since start() (the physics step the state belongs to)
    clock_s: float  # the same instant on the clock the vehicle runs on (see MockVehicle.start)
    time_boot_ms: int
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3
    q_wxyz: rot.Quat
    thrust_n: float
    armed: bool
    mode: str
    custom_mode: int
    landed: bool
    sigma_m_s2: Vec3  # true sigma = (tau_d - C mu) / M, see the truth recorder
    dist_force_n: Vec3  # true tau_d
    dist_t_s: float  # disturbance time (since arming)
    rates_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Home:
    """Where local NED (0, 0, 0) is on the earth."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


class VehicleView(Protocol):
    """The members of the vehicle the server reads or calls (from the vehicle's loop thread)."""

    @property
    def ap(self) -> Autopilot: ...  # the personality: modes, commands, setpoints, parameters

    @property
    def home(self) -> Home: ...

    @property
    def last_published(self) -> tuple[int, Vec3, Vec3] | None: ...  # latest LOCAL_POSITION_NED sent

    def state(self) -> Snapshot: ...  # the current physics step, not advanced

    def sim_time(self) -> float: ...  # seconds since start (wall clock)

    def apply_param(self, name: str, value: float) -> None: ...  # PARAM_SET, with side effects

    def heartbeat_suppressed(self, now_s: float) -> bool: ...
