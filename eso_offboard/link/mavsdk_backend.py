"""``--backend mavsdk``: the same runner and supervisor flying through MAVSDK (native binding,
``mavsdk >= 4``, ``from mavsdk.asyncio import Mavsdk``) instead of our own MAVLink link.

:class:`MavsdkLink` has the surface of :class:`eso_offboard.link.mavlink.VehicleLink` (callbacks
``on_position``/``on_attitude``/``on_heartbeat``, ``send_attitude_target``, ``read_param``,
``engage``/``handback``/``takeoff``), so :class:`eso_offboard.runner.runner.Runner` does not know
which one it drives. What MAVSDK cannot do, and what that costs:

- **PX4 only.** Its Offboard plugin is PX4's OFFBOARD mode; ArduPilot is refused.
- **Euler angles in degrees.** ``Offboard.set_attitude`` takes roll/pitch/yaw in degrees and a
  thrust, not our quaternion; we convert (ZYX, NED -> FRD) and MAVSDK converts back.
- **Its own 20 Hz resend.** MAVSDK repeats the last setpoint at 20 Hz by itself; our stream is on
  top. When we stop streaming (R5/R6) MAVSDK keeps resending the last setpoint until
  ``Offboard.stop()``/a mode change, so on a stale estimate the hand-back (Hold) is what ends it,
  not silence.
- **No time_boot_ms.** Telemetry arrives without the vehicle's timestamp; samples are stamped on
  arrival (MAVSDK's callback thread, then the event loop): the jitter lands in the ESO's dt.
- **No heartbeat.** MAVSDK hides HEARTBEAT; mode and armed state come from its telemetry, and
  liveness from its connection state (it drops a system after 3 s of silence), so the runner's
  heartbeat-lost rule (R7) fires after up to 3 s + ``heartbeat_lost_s``.
- **No DEBUG_VECT / NAMED_VALUE_FLOAT** to the ground station, no tlog of our traffic.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from typing import Any

from eso_offboard.autopilot import Autopilot, CommandResult, autopilot_for
from eso_offboard.clock import now_s
from eso_offboard.core.attitude import euler_from_quat
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.link.guard import SetpointGuard
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample

log = logging.getLogger(__name__)

# the one autopilot MAVSDK's Offboard plugin flies (its OFFBOARD mode), by the registry's name
SUPPORTED_AUTOPILOT = "px4"
# MAVSDK FlightMode -> the autopilot's mode name (``Autopilot.mode_number`` encodes it)
_FLIGHT_MODE_NAMES = {
    "READY": "AUTO.LOITER",
    "TAKEOFF": "AUTO.TAKEOFF",
    "HOLD": "AUTO.LOITER",
    "MISSION": "AUTO.MISSION",
    "RETURN_TO_LAUNCH": "AUTO.RTL",
    "LAND": "AUTO.LAND",
    "OFFBOARD": "OFFBOARD",
    "MANUAL": "MANUAL",
    "ALTCTL": "ALTCTL",
    "POSCTL": "POSCTL",
    "ACRO": "ACRO",
    "STABILIZED": "STABILIZED",
}


def euler_deg_from_q(q: Quat) -> tuple[float, float, float]:
    """Roll, pitch, yaw (degrees, ZYX) of a NED -> FRD quaternion (w, x, y, z)."""
    roll, pitch, yaw = euler_from_quat(q)
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


class MavsdkLink:
    backend = "mavsdk"

    def __init__(
        self,
        url: str,
        *,
        guard: SetpointGuard,
        tlog_path: Any = None,
    ) -> None:
        self.endpoint = url
        # the running loop's clock (eso_offboard.clock); MAVSDK's own core keeps the wall
        # clock, so this backend flies in real time only
        self.clock: Callable[[], float] = now_s
        self.guard = guard
        self._module = autopilot_for(SUPPORTED_AUTOPILOT)
        self._custom_modes = {k: self._module.mode_number(v) or 0 for k, v in _FLIGHT_MODE_NAMES.items()}
        self.autopilot: int | None = None
        self.last_heartbeat: ModeSample | None = None
        self.last_heartbeat_s: float | None = None
        self.clock_offset_s: float | None = None  # the binding does not expose TIMESYNC
        self.clock_offset_error_s: float | None = None
        self.setpoints_sent = 0
        self.setpoints_blocked = 0
        self._t0 = 0.0  # the clock at open()
        self._drone: Any = None
        self._system: Any = None
        self._tasks: list[asyncio.Task[None]] = []
        self._flight_mode = "UNKNOWN"
        self._armed = False
        self._connected = False
        self.on_heartbeat: Callable[[ModeSample, float], None] = lambda m, t: None
        self.on_position: Callable[[PositionSample, float], None] = lambda s, t: None
        self.on_attitude: Callable[[AttitudeSample, float], None] = lambda s, t: None
        self.on_statustext: Callable[[str, float], None] = lambda s, t: None
        self.on_alive: Callable[[float], None] = lambda t: None
        self.on_other_sender: Callable[[str, float], None] = lambda who, t: None

    def _ms(self) -> int:
        return int((self.clock() - self._t0) * 1000)

    async def open(self) -> None:
        if self._drone is not None:
            return
        self._t0 = self.clock()
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

        self._drone = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
        await self._drone.add_any_connection(self.endpoint)

    @property
    def local_url(self) -> str:
        return str(self.endpoint)

    async def wait_vehicle(self, timeout_s: float) -> bool:
        from mavsdk.asyncio import Autopilot
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        system = await self._drone.first_autopilot(timeout_s=timeout_s)
        if system is None:
            return False
        kind = await system.autopilot_type()
        if kind != Autopilot.PX4:
            log.error("the mavsdk backend flies PX4 only (vehicle reports %s); use --backend pymavlink", kind)
            return False
        self.autopilot = self._module.mav_autopilot
        self._system = system
        self.action, self.offboard = ActionAsync(system), OffboardAsync(system)
        self.telemetry, self.param = TelemetryAsync(system), ParamAsync(system)
        loop = asyncio.get_running_loop()
        self._connected = True
        for coro in (
            self._positions(),
            self._attitudes(),
            self._modes(),
            self._armed_states(),
            self._connection(),
            self._heartbeats(),
        ):
            self._tasks.append(loop.create_task(coro))
        return True

    def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        if self._drone is not None:
            self._drone.destroy()
            self._drone = None

    # -- telemetry -------------------------------------------------------------------------
    async def _positions(self) -> None:
        async for pv in self.telemetry.subscribe_position_velocity_ned():
            p, v = pv.position, pv.velocity
            self.on_position(
                PositionSample(
                    self._ms(), (p.north_m, p.east_m, p.down_m), (v.north_m_s, v.east_m_s, v.down_m_s)
                ),
                self.clock(),
            )

    async def _attitudes(self) -> None:
        async for q in self.telemetry.subscribe_attitude_quaternion():
            self.on_attitude(AttitudeSample(self._ms(), (q.w, q.x, q.y, q.z)), self.clock())

    async def _modes(self) -> None:
        async for mode in self.telemetry.subscribe_flight_mode():
            self._flight_mode = mode.name

    async def _armed_states(self) -> None:
        async for armed in self.telemetry.subscribe_armed():
            self._armed = bool(armed)

    async def _connection(self) -> None:
        async for connected in self._system.is_connected_state():
            self._connected = bool(connected)

    async def _heartbeats(self) -> None:
        """A synthetic HEARTBEAT at 4 Hz while MAVSDK says the vehicle is connected."""
        while True:
            if self._connected:
                custom = self._custom_modes.get(self._flight_mode, 0)
                armed = 1 | (128 if self._armed else 0)
                mode = ModeSample(self._ms(), self._module.mav_autopilot, armed, custom, 4)
                self.last_heartbeat, self.last_heartbeat_s = mode, self.clock()
                self.on_heartbeat(mode, self.last_heartbeat_s)
            await asyncio.sleep(0.25)

    # -- setpoints -------------------------------------------------------------------------
    def send_attitude_target(self, q_wxyz: Quat, thrust: float) -> bool:
        from mavsdk.asyncio.plugins.offboard import Attitude

        checked = self.guard.check(q_wxyz, thrust)
        if checked is None or self._system is None:
            self.setpoints_blocked += 1
            return False
        q, thr = checked
        roll, pitch, yaw = euler_deg_from_q(q)
        # the synchronous ctypes call: the asyncio wrapper would add an executor hop per setpoint
        self.offboard._plugin.set_attitude(Attitude(roll, pitch, yaw, thr))
        self.setpoints_sent += 1
        return True

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_rad: float
    ) -> bool:
        from mavsdk.asyncio.plugins.offboard import AccelerationNed, PositionNedYaw, VelocityNedYaw

        values = (*pos_ned_m, *vel_ned_m_s, *acc_ned_m_s2, yaw_rad)
        if self._system is None or not all(math.isfinite(v) for v in values):
            self.setpoints_blocked += 1
            return False
        yaw = math.degrees(yaw_rad)
        self.offboard._plugin.set_position_velocity_acceleration_ned(
            PositionNedYaw(*pos_ned_m, yaw), VelocityNedYaw(*vel_ned_m_s, yaw), AccelerationNed(*acc_ned_m_s2)
        )
        self.setpoints_sent += 1
        return True

    def send_debug_vect(self, name: str, v: Vec3) -> None:
        """Not available through MAVSDK (see the module docstring)."""

    def send_named_float(self, name: str, value: float) -> None:
        """Not available through MAVSDK (see the module docstring)."""

    def send_statustext(
        self, text: str | bytes, severity: int = 6, chunk_id: int = 0, chunk_seq: int = 0
    ) -> None:
        """Not available through MAVSDK (see the module docstring)."""

    # -- parameters, rates, actions ---------------------------------------------------------
    async def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float | None:
        for getter in (self.param.get_param_float, self.param.get_param_int):
            try:
                return float(await asyncio.wait_for(getter(name), timeout_s * retries))
            except Exception as exc:  # MAVSDK raises ParamError for a wrong type or a missing name
                log.debug("param %s via %s: %s", name, getter.__name__, exc)
        return None

    async def set_message_interval(self, msg_id: int, rate_hz: float) -> CommandResult:
        setter = {
            32: self.telemetry.set_rate_position_velocity_ned,
            31: self.telemetry.set_rate_attitude_quaternion,
        }.get(msg_id)
        if setter is None:
            return CommandResult.UNSUPPORTED
        try:
            await setter(rate_hz)
        except Exception as exc:
            log.warning("set rate of message %d: %s", msg_id, exc)
            return CommandResult.FAILED
        return CommandResult.ACCEPTED

    async def engage(self, autopilot: Autopilot) -> CommandResult:
        try:
            await self.offboard.start()
        except Exception as exc:
            log.error("offboard start refused: %s", exc)
            return CommandResult.DENIED
        # start() returns once the vehicle accepted; the telemetry flight mode catches up later
        # and must not read as "the pilot left OFFBOARD" meanwhile
        self._flight_mode = "OFFBOARD"
        return CommandResult.ACCEPTED

    async def handback(self, autopilot: Autopilot, kind: str) -> CommandResult:
        try:
            await asyncio.wait_for(self.action.hold() if kind == "hold" else self.action.land(), 0.7)
        except TimeoutError:
            return CommandResult.NO_ANSWER
        except Exception as exc:
            log.error("hand-back (%s) failed: %s", kind, exc)
            return CommandResult.FAILED
        return CommandResult.ACCEPTED

    async def takeoff(self, autopilot: Autopilot, altitude_m: float) -> tuple[CommandResult, str]:
        try:
            await self.action.set_takeoff_altitude(altitude_m)
            await self.action.arm()
            await self.action.takeoff()
        except Exception as exc:
            return CommandResult.FAILED, f"{type(exc).__name__}: {exc}"
        return CommandResult.ACCEPTED, ""
