"""MAVLink 2 over a :mod:`transport <eso_offboard.link.transport>`: framing, our heartbeat,
message rates, parameter reads, commands, samples.

This module (with :mod:`eso_offboard.link.mavsdk_backend`) is the only place that imports
pymavlink. Parsing is robust (bad bytes are skipped and counted, never raised) and the receive
buffer is bounded. Every received message is stamped at arrival with the running event loop's
clock (:mod:`eso_offboard.clock`); samples carry the vehicle's own ``time_boot_ms``.

We present ourselves as an onboard controller (``MAV_TYPE_ONBOARD_CONTROLLER``, component 191)
sending HEARTBEAT at 1 Hz.

The vehicle is pinned once identified (see :class:`VehicleLink`): an autopilot is a component 1
sending HEARTBEAT with a real ``autopilot`` field that is not a ground station; the first one
heard, after an identification window in which no other appears (two: refused, naming both,
unless ``sysid`` picks one), is the vehicle: its system and component ids and the transport
source it speaks from (UDP address and port, TCP connection). Every source has its own parser, so
bytes from one cannot corrupt another's frames; the table of parsers is bounded. Only the pinned
source with the pinned ids reaches the callbacks and answers our requests; everything else is
counted, logged (rate-limited) and, when it is an offboard setpoint for the vehicle, reported as
a :class:`ForeignSetpoint`.

With a signing key (:mod:`eso_offboard.link.signing`) every outgoing frame is signed and every
incoming frame that is unsigned or badly signed is dropped and counted before it is decoded;
the proxy's hooks follow: ``on_raw`` gets only the vehicle's frames whose signature held, and
:meth:`VehicleLink.send_raw` signs what it forwards.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from eso_offboard.autopilot import Autopilot, CommandResult  # noqa: E402
from eso_offboard.clock import now_s  # noqa: E402
from eso_offboard.core.vec3 import Quat, Vec3  # noqa: E402
from eso_offboard.link.codec import Codec, TlogWriter, discard  # noqa: E402
from eso_offboard.link.endpoint import Endpoint, parse_endpoint  # noqa: E402
from eso_offboard.link.guard import SetpointGuard  # noqa: E402
from eso_offboard.link.requests import Requests  # noqa: E402
from eso_offboard.link.signing import carries_signature, sign_frame  # noqa: E402
from eso_offboard.link.transport import Source, Transport, describe, open_transport  # noqa: E402
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample  # noqa: E402
from eso_offboard.timesync import ClockSync  # noqa: E402

log = logging.getLogger(__name__)

MAX_SOURCES = 32  # parsers kept for sources other than the vehicle (least recently heard evicted)
MAX_CANDIDATES = 16  # autopilots remembered during identification
IDENTIFY_WINDOW_S = 1.2  # > one heartbeat period (1 Hz): a second autopilot shows up within it
FOREIGN_LOG_INTERVAL_S = 5.0
MAV_AUTOPILOT_INVALID = mavlink2.MAV_AUTOPILOT_INVALID
MAV_TYPE_GCS = mavlink2.MAV_TYPE_GCS
OFFBOARD_SETPOINTS = frozenset(
    {"SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"}
)
MSG_ID_LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_ID_ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
# What autopilots stream by default that the vehicle's dispatch only counts (liveness): checked and
# counted on the fast path, never decoded
COUNTED_ONLY = frozenset(
    getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")
    for name in (
        "ATTITUDE", "GLOBAL_POSITION_INT", "ATTITUDE_TARGET", "VFR_HUD", "GPS_RAW_INT",
        "BATTERY_STATUS", "SYS_STATUS", "MISSION_CURRENT", "EKF_STATUS_REPORT",
    )
)  # fmt: skip
CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
# SET_ATTITUDE_TARGET.type_mask: ignore body roll/pitch/yaw rates, use attitude and thrust.
ATTITUDE_TYPE_MASK = 0b0000_0111


@dataclass(slots=True)
class LinkStats:
    rx_msgs: int = 0  # decoded messages, all sources
    tx_msgs: int = 0
    setpoints_sent: int = 0
    setpoints_blocked: int = 0
    foreign_msgs: int = 0  # decoded messages not from the pinned vehicle (ignored)
    foreign_setpoints: int = 0  # of which offboard setpoints for the vehicle (see ForeignSetpoint)
    bad_frames: int = 0  # undecodable bytes, all sources
    signature_rejects: int = 0  # unsigned or badly signed frames dropped (signing on)
    sources_evicted: int = 0  # parsers dropped from the bounded table
    counts: dict[str, int] = field(default_factory=dict)  # vehicle messages by type
    foreign_by_source: dict[str, int] = field(default_factory=dict)  # bounded like the parsers


@dataclass(slots=True)
class ForeignSetpoint:
    """Someone other than us sending offboard setpoints to the vehicle, as seen on our link."""

    source: str  # transport source, e.g. "udp 127.0.0.1:14551"
    system: int
    component: int
    msg_type: str
    count: int
    first_s: float
    last_s: float

    @property
    def who(self) -> str:
        return f"system {self.system} component {self.component} at {self.source} ({self.msg_type})"


@dataclass(slots=True)
class _Candidate:
    source: Source
    system: int
    component: int
    heartbeat: Any
    first_s: float
    last_s: float

    def describe(self) -> str:
        names = {mavlink2.MAV_AUTOPILOT_PX4: "PX4", mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot"}
        ap = names.get(self.heartbeat.autopilot, f"autopilot {self.heartbeat.autopilot}")
        return f"system {self.system} component {self.component} ({ap}) at {describe(self.source)}"


def _geo_point(lat_e7: int, lon_e7: int, alt_mm: int) -> tuple[float, float, float] | None:
    """A MAVLink position (degE7, degE7, mm AMSL) in degrees and metres, or None if it is not a
    place on Earth (0, 0 is what an autopilot without a fix may send)."""
    lat, lon, alt = lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat_e7 == 0 and lon_e7 == 0):
        return None
    return lat, lon, alt


class VehicleLink:
    """One autopilot over one transport, pymavlink backend.

    Callbacks (set by the runner, all called from the event loop with the arrival time
    ``t_s`` on the loop's clock), for the pinned vehicle only: ``on_heartbeat(ModeSample,
    t_s)``, ``on_position(PositionSample, t_s)``, ``on_attitude(AttitudeSample, t_s)``,
    ``on_statustext(text, t_s)``, ``on_alive(t_s)`` for every message of any type; and
    ``on_other_sender(who, t_s)`` when another system or component sends offboard setpoints to
    the vehicle (:attr:`foreign_setpoint` holds the details of the latest one).

    Identification: ``wait_vehicle`` returns once an autopilot has been heard and
    ``identify_window_s`` has passed since without a second one (``sysid``: only that system
    id counts). Two candidates: it returns False with :attr:`identify_error` naming both. The
    winner is pinned: :attr:`vehicle_source`, :attr:`target_system`, :attr:`target_component`;
    the transport then sends to it only. :attr:`last_rx_s` is the arrival time of the latest
    message of any type from the pinned vehicle (liveness); the mode still comes from
    heartbeats (:attr:`last_heartbeat_s`).
    """

    backend = "pymavlink"

    def __init__(
        self,
        endpoint: Endpoint | str,
        *,
        source_system: int = 1,
        source_component: int = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER,
        guard: SetpointGuard,
        tlog_path: Path | None = None,
        sysid: int | None = None,
        identify_window_s: float = IDENTIFY_WINDOW_S,
        signing_key: bytes | None = None,
    ) -> None:
        self.endpoint = parse_endpoint(endpoint) if isinstance(endpoint, str) else endpoint
        self.clock: Callable[[], float] = now_s
        self.guard = guard
        self.stats = LinkStats()
        self.transport: Transport | None = None
        self.signing_key = signing_key
        self.codec = Codec(source_system, source_component, self._send_bytes, signing_key)
        self._parsers: OrderedDict[Source, Codec] = OrderedDict()
        self._vehicle_codec: Codec = self.codec  # the pinned source's parser, once pinned
        self._tlog = TlogWriter(tlog_path, self._unix_s) if tlog_path else None
        self.sysid = sysid
        self.identify_window_s = identify_window_s
        self.identify_error: str | None = None
        self.vehicle_source: Source | None = None
        self.target_system: int | None = None
        self.target_component = 1
        self.autopilot: int | None = None
        self.last_heartbeat: ModeSample | None = None
        self.last_heartbeat_s: float | None = None
        self.last_rx_s: float | None = None
        self.last_time_boot_ms = 0
        # EXTENDED_SYS_STATE.landed_state of the pinned vehicle (MAV_LANDED_STATE; None: never sent)
        self.landed_state: int | None = None
        # the pinned vehicle's GPS_GLOBAL_ORIGIN (lat deg, lon deg, alt m AMSL) and HOME_POSITION
        # (lat deg, lon deg, alt m AMSL, then home's local x, y, z in m); None: not (validly) sent
        self.gps_origin: tuple[float, float, float] | None = None
        self.home_position: tuple[float, float, float, float, float, float] | None = None
        self.foreign_setpoint: ForeignSetpoint | None = None  # the latest one seen
        self.vehicle_signs = False  # its heartbeat was signed and we have no key (see _decide)
        self._foreign_setpoints: dict[tuple[Source, int, int], ForeignSetpoint] = {}
        self._candidates: dict[tuple[Source, int, int], _Candidate] = {}
        self._first_candidate_s: float | None = None
        self._foreign_log_s: dict[Source, float] = {}
        self._sent_times_ms: OrderedDict[int, None] = OrderedDict()  # our recent setpoint stamps
        self._t0 = 0.0  # the clock at open(): our time_boot_ms counts from it
        self._unix_t0 = 0.0  # the wall clock then: the tlog's stamps are _unix_t0 + (clock - _t0)
        self.requests = Requests(
            self.codec.mav,
            self._send,
            lambda: (self.target_system or 1, self.target_component),
            lambda: self.autopilot == mavlink2.MAV_AUTOPILOT_PX4,
        )
        self._identified = asyncio.Event()
        self._heard = asyncio.Event()
        self._hb_task: asyncio.Task[None] | None = None
        self._sync_task: asyncio.Task[None] | None = None
        self.clock_sync = ClockSync()  # the vehicle's clock from TIMESYNC (pinned vehicle only)
        self.on_heartbeat: Callable[[ModeSample, float], None] = lambda m, t: None
        self.on_position: Callable[[PositionSample, float], None] = lambda s, t: None
        self.on_attitude: Callable[[AttitudeSample, float], None] = lambda s, t: None
        self.on_statustext: Callable[[str, float], None] = lambda s, t: None
        self.on_alive: Callable[[float], None] = lambda t: None
        self.on_other_sender: Callable[[str, float], None] = lambda who, t: None
        self.on_raw: Callable[[bytes], None] | None = None  # the vehicle's datagrams (proxy; see above)

    # -- lifecycle -------------------------------------------------------------------------
    async def open(self) -> None:
        if self.transport is not None:
            return
        self.clock = asyncio.get_running_loop().time  # now_s, bound to the loop it runs on
        self._t0, self._unix_t0 = self.clock(), time.time()
        self.transport = await open_transport(self.endpoint, self._on_bytes)
        # with the key only a signed heartbeat identifies the vehicle; until then an udpin link
        # sends nothing, rather than to whoever sent the latest datagram
        self.transport.reply_to_latest = self.signing_key is None
        loop = asyncio.get_running_loop()
        self._hb_task = loop.create_task(self._heartbeat_loop())
        self._sync_task = loop.create_task(self._timesync_loop())

    def close(self) -> None:
        for task in (self._hb_task, self._sync_task):
            if task is not None:
                task.cancel()
        if self.transport is not None:
            self.transport.close()
        if self._tlog is not None:
            self._tlog.close()

    @property
    def local_url(self) -> str:
        """The endpoint as opened (with the port actually bound for ``...:0``)."""
        t, ep = self.transport, self.endpoint
        if t is None or ep.scheme == "serial" or not getattr(t, "local_address", None):
            return str(ep)
        host, port = t.local_address[:2]
        return f"{ep.scheme}://{host}:{port}" if ep.scheme.endswith("in") else f"{ep} (from {host}:{port})"

    async def wait_vehicle(self, timeout_s: float) -> bool:
        """True once the vehicle is pinned; False after ``timeout_s`` or when identification is
        refused (:attr:`identify_error` says why)."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while not self._identified.is_set():
            remaining = deadline - loop.time()
            if remaining <= 0:
                break
            try:
                await asyncio.wait_for(self._heard.wait(), remaining)
            except TimeoutError:
                break
            assert self._first_candidate_s is not None
            wait_s = self._first_candidate_s + self.identify_window_s - self.clock()
            await asyncio.sleep(max(0.0, min(wait_s, deadline - loop.time())))
            self._decide(self.clock())
            if self.identify_error is not None:
                log.error("%s", self.identify_error)
                return False
            if not self._identified.is_set():  # only other system ids so far: keep listening
                self._heard.clear()
        if not self._identified.is_set() and self.sysid is not None and self._candidates:
            seen = "; ".join(c.describe() for c in self._candidates.values())
            self.identify_error = f"no autopilot with system id {self.sysid} on {self.endpoint}; heard {seen}"
        return self._identified.is_set()

    def parser(self, source: Source) -> Codec:
        """The parser for ``source`` (created on first use; the table is bounded)."""
        codec = self._parsers.get(source)
        if codec is not None:
            self._parsers.move_to_end(source)
            return codec
        if len(self._parsers) >= MAX_SOURCES:
            for old in self._parsers:
                if old != self.vehicle_source:
                    del self._parsers[old]
                    self.stats.sources_evicted += 1
                    break
        codec = Codec(0, 0, discard, self.signing_key)
        self._parsers[source] = codec
        return codec

    # -- receive ---------------------------------------------------------------------------
    def _on_bytes(self, data: bytes, source: Source = ("udp", "?", 0)) -> None:
        t_s = self.clock()
        pinned = source == self.vehicle_source
        if pinned and self.on_raw is not None and self.signing_key is None:
            self.on_raw(data)  # the vehicle's own datagrams only, as they came (the proxy)
        if pinned:
            codec = self._vehicle_codec
            fast = codec.fast_frame(data, COUNTED_ONLY)
            if fast is not None:
                self._fast(fast, data, t_s, source)
                return
        else:
            codec = self.parser(source)
        bad, rejects = codec.bad_frames, codec.signature_rejects
        msgs = codec.feed(data)
        self.stats.bad_frames += codec.bad_frames - bad
        self.stats.signature_rejects += codec.signature_rejects - rejects
        if pinned and codec.signed:
            # Sign on from the vehicle's latest good timestamp if it is ahead of ours (a companion
            # computer without a set clock): a receiver rejects a new stream more than a minute
            # behind its own, as the C library's shared signing state avoids.
            ours, theirs = self.codec.mav.signing, codec.mav.signing
            if theirs.timestamp > ours.timestamp:
                ours.timestamp = theirs.timestamp
        if pinned and self.on_raw is not None and self.signing_key is not None and msgs:
            # signing on: only the frames whose signature held, as they came (signature kept)
            self.on_raw(b"".join(bytes(m.get_msgbuf()) for m in msgs))
        for msg in msgs:
            self.stats.rx_msgs += 1
            if pinned and self._tlog is not None:
                self._tlog.write(msg.get_msgbuf())
            self._dispatch(msg, t_s, source)

    def _fast(
        self, fast: tuple[int, tuple[Any, ...] | None], data: bytes, t_s: float, source: Source
    ) -> None:
        """A frame of the pinned source taken by :meth:`Codec.fast_frame`, as :meth:`_dispatch`
        would take the same message from pymavlink."""
        msg_id, fields = fast
        name = mavlink2.mavlink_map[msg_id].msgname
        self.stats.rx_msgs += 1
        if self._tlog is not None:
            self._tlog.write(data)
        if data[5] != self.target_system or data[6] != self.target_component:
            self.stats.foreign_msgs += 1
            self._count_foreign(source, t_s, name)
            return
        self.last_rx_s = t_s
        counts = self.stats.counts
        counts[name] = counts.get(name, 0) + 1
        self.on_alive(t_s)
        if fields is None:  # counted only
            return
        if msg_id == MSG_ID_LOCAL_POSITION_NED:
            t_ms, x, y, z, vx, vy, vz = fields
            self._position(PositionSample(t_ms, (x, y, z), (vx, vy, vz)), t_s)
        else:
            self.on_attitude(AttitudeSample(fields[0], fields[1:5]), t_s)

    def _dispatch(self, msg: Any, t_s: float, source: Source = ("udp", "?", 0)) -> None:
        if self.vehicle_source is None:
            self._identify(msg, t_s, source)
            return
        if (
            source != self.vehicle_source
            or msg.get_srcSystem() != self.target_system
            or msg.get_srcComponent() != self.target_component
        ):
            self._foreign(msg, t_s, source)
            return
        self.last_rx_s = t_s
        mtype = msg.get_type()
        self.stats.counts[mtype] = self.stats.counts.get(mtype, 0) + 1
        self.on_alive(t_s)
        if mtype == "LOCAL_POSITION_NED":
            pos, vel = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
            self._position(PositionSample(msg.time_boot_ms, pos, vel), t_s)
        elif mtype == "ATTITUDE_QUATERNION":
            self.on_attitude(AttitudeSample(msg.time_boot_ms, (msg.q1, msg.q2, msg.q3, msg.q4)), t_s)
        elif mtype == "HEARTBEAT":
            mode = ModeSample(
                self.last_time_boot_ms, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status
            )
            self.last_heartbeat, self.last_heartbeat_s = mode, t_s
            self.on_heartbeat(mode, t_s)
        elif mtype == "COMMAND_ACK":
            self.requests.on_ack(msg)
        elif mtype == "PARAM_VALUE":
            self.requests.on_param_value(msg)
        elif mtype == "STATUSTEXT":
            self.on_statustext(str(msg.text), t_s)
        elif mtype == "TIMESYNC" and msg.tc1 != 0:  # a reply (tc1 = 0: the vehicle's own request)
            self.clock_sync.on_reply(msg.tc1, msg.ts1, t_s)
        elif mtype == "EXTENDED_SYS_STATE":
            self.landed_state = int(msg.landed_state)
        elif mtype == "GPS_GLOBAL_ORIGIN":
            point = _geo_point(msg.latitude, msg.longitude, msg.altitude)
            if point is not None:
                self.gps_origin = point
        elif mtype == "HOME_POSITION":
            point = _geo_point(msg.latitude, msg.longitude, msg.altitude)
            local = (float(msg.x), float(msg.y), float(msg.z))
            if point is not None and all(math.isfinite(v) and abs(v) < 1e6 for v in local):
                self.home_position = (*point, *local)

    # -- identification --------------------------------------------------------------------
    @staticmethod
    def _is_autopilot(msg: Any) -> bool:
        return (
            msg.get_type() == "HEARTBEAT"
            and msg.get_srcComponent() == 1
            and msg.autopilot != MAV_AUTOPILOT_INVALID
            and msg.type != MAV_TYPE_GCS
        )

    def _identify(self, msg: Any, t_s: float, source: Source) -> None:
        if not self._is_autopilot(msg):
            return
        key = (source, msg.get_srcSystem(), msg.get_srcComponent())
        cand = self._candidates.get(key)
        if cand is None:
            if len(self._candidates) >= MAX_CANDIDATES:
                return
            cand = self._candidates[key] = _Candidate(source, key[1], key[2], msg, t_s, t_s)
            log.info("heard an autopilot: %s", cand.describe())
        cand.heartbeat, cand.last_s = msg, t_s
        if self.sysid is not None and key[1] != self.sysid:
            return
        if self._first_candidate_s is None:
            self._first_candidate_s = t_s
        self._heard.set()
        if t_s - self._first_candidate_s >= self.identify_window_s:
            self._decide(t_s)

    def _decide(self, t_s: float) -> None:
        """Pin the vehicle if exactly one autopilot (with ``sysid``, if given) was heard."""
        if self.vehicle_source is not None or self.identify_error is not None:
            return
        matches = [c for c in self._candidates.values() if self.sysid is None or c.system == self.sysid]
        if not matches:
            return
        if len(matches) > 1:
            names = " and ".join(c.describe() for c in matches)
            fix = (
                f"both claim system {self.sysid}: check the network"
                if self.sysid is not None
                else "pick one with --sysid N"
            )
            self.identify_error = f"two autopilots on {self.endpoint}: {names}; {fix}"
            return
        (c,) = matches
        hb = c.heartbeat
        self.vehicle_source, self.target_system, self.target_component = c.source, c.system, c.component
        self._vehicle_codec = self.parser(c.source)
        self.autopilot = hb.autopilot
        self.last_rx_s = self.last_heartbeat_s = c.last_s
        self.last_heartbeat = ModeSample(0, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status)
        self.vehicle_signs = self.signing_key is None and carries_signature(bytes(hb.get_msgbuf()))
        if self.vehicle_signs:
            log.warning(
                "the vehicle signs its frames (MAVLink 2 signing) and we have no key: unless it accepts "
                "unsigned frames it ignores everything we send (give the signing key)"
            )
        if self.transport is not None:
            self.transport.pin(c.source)
        others = [o.describe() for o in self._candidates.values() if o is not c]
        log.info(
            "vehicle: %s, type %d%s",
            c.describe(),
            hb.type,
            f" (ignoring {', '.join(others)})" if others else "",
        )
        self._identified.set()

    # -- everything that is not the vehicle -------------------------------------------------
    def _foreign(self, msg: Any, t_s: float, source: Source) -> None:
        self.stats.foreign_msgs += 1
        mtype = msg.get_type()
        self._count_foreign(source, t_s, mtype)
        if mtype not in OFFBOARD_SETPOINTS:
            return
        system, component = msg.get_srcSystem(), msg.get_srcComponent()
        if getattr(msg, "target_system", -1) not in (0, self.target_system):
            return
        mine = self.codec.mav
        if (system, component) == (mine.srcSystem, mine.srcComponent) and (
            getattr(msg, "time_boot_ms", -1) in self._sent_times_ms
        ):
            return  # our own setpoint echoed back by a router
        key = (source, system, component)
        fs = self._foreign_setpoints.get(key)
        if fs is None:
            if len(self._foreign_setpoints) >= MAX_SOURCES:
                self._foreign_setpoints.pop(next(iter(self._foreign_setpoints)))
            fs = self._foreign_setpoints[key] = ForeignSetpoint(
                describe(source), system, component, mtype, 0, t_s, t_s
            )
            log.warning("another sender of offboard setpoints to the vehicle: %s", fs.who)
        fs.count += 1
        fs.last_s, fs.msg_type = t_s, mtype
        self.foreign_setpoint = fs
        self.stats.foreign_setpoints += 1
        self.on_other_sender(fs.who, t_s)

    def _count_foreign(self, source: Source, t_s: float, mtype: str) -> None:
        name = describe(source)
        by = self.stats.foreign_by_source
        if name not in by and len(by) >= MAX_SOURCES:
            by.pop(next(iter(by)))
        by[name] = by.get(name, 0) + 1
        last = self._foreign_log_s.get(source)
        if last is None or t_s - last >= FOREIGN_LOG_INTERVAL_S:
            if len(self._foreign_log_s) >= MAX_SOURCES:
                self._foreign_log_s.pop(next(iter(self._foreign_log_s)))
            self._foreign_log_s[source] = t_s
            log.warning(
                "ignoring traffic that is not the vehicle's: %s from %s (%d so far from there)",
                mtype,
                name,
                by[name],
            )

    def _position(self, sample: PositionSample, t_s: float) -> None:
        self.last_time_boot_ms = sample.time_boot_ms
        self.on_position(sample, t_s)

    # -- send ------------------------------------------------------------------------------
    def _send_bytes(self, data: bytes) -> None:
        if self.transport is not None:
            self.transport.send(data)
        if self._tlog is not None:
            self._tlog.write(data)

    def send_raw(self, frame: bytes) -> None:
        """One frame to the vehicle (the proxy forwarding a planner's message): as it is, or with
        signing on signed with our key, its ids and sequence kept
        (:func:`~eso_offboard.link.signing.sign_frame`; ``ValueError`` if it cannot be, e.g.
        MAVLink 1)."""
        if self.signing_key is not None:
            frame = sign_frame(frame, self.codec.mav.signing)
        self._send_bytes(frame)

    def _send(self, msg: Any) -> None:
        self.stats.tx_msgs += 1
        self.codec.send(msg)

    def time_boot_ms(self) -> int:
        """Our own boot time for outgoing messages (the clock since :meth:`open`)."""
        return int((self.clock() - self._t0) * 1000) & 0xFFFFFFFF

    def _unix_s(self) -> float:
        """Wall time for the tlog's stamps, on the loop's clock since :meth:`open`."""
        return self._unix_t0 + (self.clock() - self._t0)

    def _stamp_setpoint(self) -> int:
        """``time_boot_ms`` for an outgoing setpoint, remembered (bounded) so that our own
        setpoint echoed back by a router is not taken for another sender's."""
        t_ms = self.time_boot_ms()
        sent = self._sent_times_ms
        sent[t_ms] = None
        if len(sent) > 256:
            sent.popitem(last=False)
        return t_ms

    async def _heartbeat_loop(self) -> None:
        mav = self.codec.mav
        while True:
            self._send(
                mav.heartbeat_encode(
                    mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                    mavlink2.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink2.MAV_STATE_ACTIVE,
                )
            )
            await asyncio.sleep(1.0)

    async def _timesync_loop(self) -> None:
        """TIMESYNC requests to the pinned vehicle: five 0.2 s apart to measure its clock
        quickly, then one a second to follow it (:mod:`eso_offboard.timesync`)."""
        mav, sent = self.codec.mav, 0
        while True:
            if self.target_system is not None:
                self._send(mav.timesync_encode(0, self.clock_sync.request(self.clock())))
                sent += 1
            await asyncio.sleep(0.2 if sent < 5 else 1.0)

    @property
    def clock_offset_s(self) -> float | None:
        """Our clock minus the vehicle's boot clock (None until measured)."""
        return self.clock_sync.offset_s

    @property
    def clock_offset_error_s(self) -> float | None:
        """How far :attr:`clock_offset_s` may be off: half the round trip it was measured over."""
        best = self.clock_sync.best
        return None if best is None else 0.5 * best[0]

    def send_attitude_target(self, q_wxyz: Quat, thrust: float) -> bool:
        """SET_ATTITUDE_TARGET through the guard; False if the guard blocked it."""
        checked = self.guard.check(q_wxyz, thrust)
        if checked is None or self.target_system is None:
            self.stats.setpoints_blocked += 1
            return False
        q, thr = checked
        self.stats.tx_msgs += 1
        t_ms = self._stamp_setpoint()
        self.codec.send_attitude_target(
            t_ms, (self.target_system, self.target_component), ATTITUDE_TYPE_MASK, q, thr
        )
        self.stats.setpoints_sent += 1
        return True

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_rad: float
    ) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED with position, velocity, acceleration feed-forward and yaw
        (the autopilot's own cascade flies it; used as the comparison baseline)."""
        values = (*pos_ned_m, *vel_ned_m_s, *acc_ned_m_s2, yaw_rad)
        if self.target_system is None or not all(math.isfinite(v) for v in values):
            self.stats.setpoints_blocked += 1
            return False
        mask = 0b0000_1000_0000_0000  # ignore yaw rate only (bit 11)
        self.stats.tx_msgs += 1
        self.codec.send_position_target(
            self._stamp_setpoint(),
            (self.target_system, self.target_component),
            mavlink2.MAV_FRAME_LOCAL_NED,
            mask,
            (*values, 0.0),
        )
        self.stats.setpoints_sent += 1
        return True

    def send_debug_vect(self, name: str, v: Vec3) -> None:
        """DEBUG_VECT (graphable in QGroundControl / MAVProxy); ``name`` at most 10 chars."""
        if all(math.isfinite(x) for x in v):
            self._send(self.codec.mav.debug_vect_encode(name.encode()[:10], int(self.clock() * 1e6), *v))

    def send_named_float(self, name: str, value: float) -> None:
        if math.isfinite(value):
            msg = self.codec.mav.named_value_float_encode(self.time_boot_ms(), name.encode()[:10], value)
            self._send(msg)

    def send_statustext(self, text: str, severity: int = 6) -> None:
        """STATUSTEXT (severity: MAV_SEVERITY, 6 = INFO); at most 50 characters."""
        self._send(self.codec.mav.statustext_encode(severity, text.encode()[:50]))

    async def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float | None:
        return await self.requests.read_param(name, timeout_s, retries)

    async def set_message_interval(self, msg_id: int, rate_hz: float) -> CommandResult:
        return await self.requests.command(CMD_SET_MESSAGE_INTERVAL, (float(msg_id), 1e6 / rate_hz))

    # -- autopilot actions (the sequences come from the autopilot module) ---------------------
    async def engage(self, autopilot: Autopilot) -> CommandResult:
        """Request OFFBOARD / GUIDED."""
        cmd, params = autopilot.engage_command()
        return await self.requests.command(cmd, params, timeout_s=1.0, retries=2)

    async def handback(self, autopilot: Autopilot, kind: str) -> CommandResult:
        """Request hold / land once (re-sent only without an answer, within ~0.6 s)."""
        cmd, params = autopilot.handback_command(kind)
        return await self.requests.command(cmd, params, timeout_s=0.3, retries=2)

    async def takeoff(self, autopilot: Autopilot, altitude_m: float) -> tuple[CommandResult, str]:
        """Arm and take off: the first result that is not ACCEPTED and its command."""
        for cmd, params in autopilot.takeoff_commands(altitude_m):
            result = await self.requests.command(cmd, params, timeout_s=1.0, retries=3)
            if not result.accepted:
                return result, f"command {cmd}: {result.name}"
            await asyncio.sleep(0.2)
        return CommandResult.ACCEPTED, ""
