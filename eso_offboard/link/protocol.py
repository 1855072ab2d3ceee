"""What the runner needs of a link to the vehicle. The pymavlink link
(:class:`~eso_offboard.link.mavlink.VehicleLink`) and the MAVSDK backend
(:class:`~eso_offboard.link.mavsdk_backend.MavsdkLink`) both implement it.

Callbacks are called on the event loop with the arrival time ``t_s`` of the link's monotonic
clock, and only for the identified (pinned) vehicle.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from eso_offboard.autopilot import Autopilot, CommandResult
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample


class Link(Protocol):
    backend: str
    endpoint: Any
    local_url: str  # the endpoint as opened (the bound port of udpin://...:0)
    autopilot: int | None  # HEARTBEAT.autopilot of the identified vehicle
    last_heartbeat: ModeSample | None
    last_heartbeat_s: float | None
    clock_offset_s: float | None  # our clock minus the vehicle's boot clock (TIMESYNC), None if unknown
    clock_offset_error_s: float | None  # how far off clock_offset_s may be (half its round trip)

    on_heartbeat: Callable[[ModeSample, float], None]
    on_position: Callable[[PositionSample, float], None]
    on_attitude: Callable[[AttitudeSample, float], None]
    on_statustext: Callable[[str, float], None]
    on_alive: Callable[[float], None]  # any message from the vehicle
    on_other_sender: Callable[[str, float], None]  # someone else sends the vehicle offboard setpoints

    async def open(self) -> None: ...

    def close(self) -> None: ...

    async def wait_vehicle(self, timeout_s: float) -> bool: ...

    async def set_message_interval(self, msg_id: int, rate_hz: float) -> CommandResult:
        """Ask for message ``msg_id`` at ``rate_hz`` on this link; ``rate_hz <= 0``: stop it."""
        ...

    async def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float | None: ...

    async def engage(self, autopilot: Autopilot) -> CommandResult: ...

    async def handback(self, autopilot: Autopilot, kind: str) -> CommandResult: ...

    async def takeoff(self, autopilot: Autopilot, altitude_m: float) -> tuple[CommandResult, str]:
        """Arm and take off; the first result that is not ACCEPTED (or ACCEPTED) and what it was."""
        ...

    def send_attitude_target(self, q_wxyz: Quat, thrust: float) -> bool:
        """Through the guard; False if it was blocked."""
        ...

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_rad: float
    ) -> bool: ...

    def send_debug_vect(self, name: str, v: Vec3) -> None: ...

    def send_named_float(self, name: str, value: float) -> None: ...

    def send_statustext(
        self, text: str | bytes, severity: int, chunk_id: int = 0, chunk_seq: int = 0
    ) -> None:
        """One STATUSTEXT: ``text`` cut to 50 bytes; ``chunk_id`` / ``chunk_seq`` as
        :func:`statustext_chunks` numbers them (0 / 0: a text of one chunk)."""
        ...


STATUSTEXT_BYTES = 50  # STATUSTEXT.text


def statustext_chunks(text: str, max_chunks: int = 4) -> list[bytes]:
    """``text`` as the STATUSTEXT chunks MAVLink defines (common.xml STATUSTEXT ``id``,
    ``chunk_seq``): 50 bytes each, numbered from 0 under one non-zero id when there is more than
    one; a receiver takes a chunk shorter than 50 bytes (its text null-terminated) as the last,
    so a text whose length is a multiple of 50 gets an empty last chunk. At most ``max_chunks``
    chunks: a longer text is cut, ending in ``...``."""
    data = text.encode()
    limit = max_chunks * STATUSTEXT_BYTES - 1  # room for the terminating short chunk
    if len(data) > limit:
        data = data[: limit - 3] + b"..."
    chunks = [data[k : k + STATUSTEXT_BYTES] for k in range(0, len(data), STATUSTEXT_BYTES)] or [b""]
    if len(chunks) > 1 and len(chunks[-1]) == STATUSTEXT_BYTES:
        chunks.append(b"")
    return chunks


class ProxyLink(Link, Protocol):
    """What the proxy (:mod:`eso_offboard.proxy.server`) needs of the vehicle link on top of
    :class:`Link`: the vehicle's raw frames both ways (it forwards them as a router would), its
    ids, its reported origin, home and landed state, and our clock and boot time for the
    messages it sends the planners. :class:`~eso_offboard.link.mavlink.VehicleLink` implements it;
    the MAVSDK backend, which hides MAVLink, does not."""

    clock: Callable[[], float]  # the link's clock (the running loop's, once open)
    on_raw: Callable[[bytes], None] | None  # the pinned vehicle's frames, as they came
    target_system: int | None  # the pinned vehicle's system id (None: not identified yet)
    landed_state: int | None  # EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE), None if never sent
    gps_origin: tuple[float, float, float] | None  # GPS_GLOBAL_ORIGIN: lat deg, lon deg, alt m AMSL
    # HOME_POSITION: lat deg, lon deg, alt m AMSL, then home's local x, y, z (m)
    home_position: tuple[float, float, float, float, float, float] | None

    def send_raw(self, frame: bytes) -> None:
        """One frame to the vehicle, signed with the link's key when signing is on."""
        ...

    def time_boot_ms(self) -> int:
        """Our own boot time for outgoing messages."""
        ...
