"""MAVLink 2 over a :mod:`transport <eso_offboard.link.transport>`: the vehicle link.

This package (:mod:`eso_offboard.link`) is the only place that imports pymavlink. Parsing is
robust (bad bytes are skipped and counted, never raised) and the receive buffer is bounded.
Every received message is stamped at arrival with the running event loop's clock
(:mod:`eso_offboard.clock`); samples carry the vehicle's own ``time_boot_ms``.

:class:`VehicleLink` is the facade the runner and the proxy use; each concern is a small class of
its own module:

- identification (:mod:`eso_offboard.link.identify`): the vehicle is pinned once identified (an
  autopilot's HEARTBEAT from component 1, after an identification window in which no other
  appears; two: refused, naming both, unless ``sysid`` picks one): its system and component ids
  and the transport source it speaks from (UDP address and port, TCP connection). Every source
  has its own parser, so bytes from one cannot corrupt another's frames; the table of parsers
  is bounded. Only the pinned source with the pinned ids reaches the callbacks and answers our
  requests (:mod:`eso_offboard.link.requests`). With signing, the vehicle's signed frames from a
  new source (a NAT rebinding, a TCP reconnect) re-pin it there (:meth:`VehicleLink._may_repin`);
  without, the pin holds for the life of the link;
- everything else (:mod:`eso_offboard.link.foreign`) is counted, logged (rate-limited) and,
  when it is an offboard setpoint for the vehicle, reported as a :class:`ForeignSetpoint`;
- TIMESYNC with the pinned vehicle (:mod:`eso_offboard.link.timesync`);
- sending (:mod:`eso_offboard.link.sender`): our heartbeat (an onboard controller,
  ``MAV_TYPE_ONBOARD_CONTROLLER``, component 191, at 1 Hz), setpoints, ground-station messages;
- signing (:mod:`eso_offboard.link.signing`): with a key every outgoing frame is signed and
  every incoming frame that is unsigned or badly signed is dropped and counted before it is
  decoded; the replay rule holds per stream across all sources (one
  :class:`~eso_offboard.link.signing.StreamTable` for every parser, our own stream included),
  so a signed frame replayed from another port is rejected too; the proxy's hooks follow:
  ``on_raw`` gets only the vehicle's frames whose signature held, and
  :meth:`VehicleLink.send_raw` signs what it forwards.

The receive fast path (:meth:`VehicleLink._on_bytes`, :meth:`VehicleLink._fast`, the codec's
``fast_frame``) and :meth:`Sender.send_attitude_target <eso_offboard.link.sender.Sender.send_attitude_target>`
(bound onto the link as its own attribute) take no detour through these parts per message.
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

from eso_offboard.autopilot import Autopilot, CommandResult, lookup  # noqa: E402
from eso_offboard.autopilot.base import RcState  # noqa: E402
from eso_offboard.autopilot.identity import Heartbeat, is_autopilot  # noqa: E402
from eso_offboard.clock import now_s  # noqa: E402
from eso_offboard.core.vec3 import Quat, Vec3  # noqa: E402
from eso_offboard.link.codec import Codec, TlogWriter, discard  # noqa: E402
from eso_offboard.link.endpoint import Endpoint, parse_endpoint  # noqa: E402
from eso_offboard.link.foreign import (  # noqa: E402
    MAX_SOURCES,
    OFFBOARD_SETPOINTS,
    ForeignSetpoint,
    ForeignTraffic,
)
from eso_offboard.link.guard import SetpointGuard  # noqa: E402
from eso_offboard.link.identify import IDENTIFY_WINDOW_S, MAX_CANDIDATES, Candidate, Identification  # noqa: E402
from eso_offboard.link.requests import Requests  # noqa: E402
from eso_offboard.link.sender import ATTITUDE_TYPE_MASK, Sender  # noqa: E402
from eso_offboard.link.signing import LinkSigning, StreamTable  # noqa: E402
from eso_offboard.link.timesync import Timesync  # noqa: E402
from eso_offboard.link.transport import Source, Transport, UdpTransport, describe, open_transport  # noqa: E402
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample  # noqa: E402
from eso_offboard.timesync import ClockSync  # noqa: E402

log = logging.getLogger(__name__)

__all__ = ["ATTITUDE_TYPE_MASK", "COUNTED_ONLY", "IDENTIFY_WINDOW_S", "MAX_CANDIDATES", "MAX_SOURCES",
           "OFFBOARD_SETPOINTS", "ForeignSetpoint", "LinkStats", "VehicleLink"]  # fmt: skip

MSG_ID_LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_ID_ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
# What autopilots stream by default that the vehicle's dispatch only counts (liveness): checked and
# counted on the fast path, never decoded
COUNTED_ONLY = frozenset(
    getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")
    for name in (
        "ATTITUDE", "GLOBAL_POSITION_INT", "ATTITUDE_TARGET", "VFR_HUD", "GPS_RAW_INT",
        "BATTERY_STATUS", "MISSION_CURRENT", "EKF_STATUS_REPORT",
    )
)  # fmt: skip
CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
# With signing, a signed frame of the pinned ids from another source re-pins the vehicle: a
# HEARTBEAT at once, any other message once the pinned source has been silent this long (so a
# NAT rebinding re-pins on the next position sample, not up to a heartbeat period later, and a
# vehicle heard over two routes does not flap between them at the stream's rate)
REPIN_QUIET_S = 0.1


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
    repins: int = 0  # the vehicle moved to a new source (signed; see VehicleLink._may_repin)
    counts: dict[str, int] = field(default_factory=dict)  # vehicle messages by type
    foreign_by_source: dict[str, int] = field(default_factory=dict)  # bounded like the parsers


def _geo_point(lat_e7: int, lon_e7: int, alt_mm: int) -> tuple[float, float, float] | None:
    """A MAVLink position (degE7, degE7, mm AMSL) in degrees and metres, or None if it is not a
    place on Earth (0, 0 is what an autopilot without a fix may send)."""
    lat, lon, alt = lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat_e7 == 0 and lon_e7 == 0):
        return None
    return lat, lon, alt


class VehicleLink:
    """One autopilot over one transport, pymavlink backend (the module docstring lists its parts).

    Callbacks (set by the runner, all called from the event loop with the arrival time
    ``t_s`` on the loop's clock), for the pinned vehicle only: ``on_heartbeat(ModeSample,
    t_s)``, ``on_position(PositionSample, t_s)``, ``on_attitude(AttitudeSample, t_s)``,
    ``on_statustext(text, t_s)``, ``on_alive(t_s)`` for every message of any type,
    ``on_param_value(name, value, t_s)`` for every PARAM_VALUE (whoever set the parameter); and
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
    # the sender's, bound onto the link (the hot path: no call through the facade)
    send_attitude_target: Callable[[Quat, float], bool]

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
        self._tlog = TlogWriter(tlog_path, self._unix_s) if tlog_path else None
        self._sender = Sender(source_system, source_component, signing_key, guard, self.stats, self._tlog)
        self.codec: Codec = self._sender.codec
        self.send_attitude_target = self._sender.send_attitude_target
        # one replay table for every source (signing): a stream's frame replayed from another
        # port is as old as it was on the first; our own stream is at our outgoing counter
        self.streams = StreamTable()
        if signing_key is not None:
            self.streams.set_own(self.codec.mav.signing, source_system, source_component)
        self.signing = LinkSigning(signing_key, self.codec.mav.signing, self.streams)
        self._parsers: OrderedDict[Source, Codec] = OrderedDict()
        self._vehicle_codec: Codec = self.codec  # the pinned source's parser, once pinned
        self.identity = Identification(self.endpoint, sysid, identify_window_s, signing_key is not None)
        self.vehicle_source: Source | None = None
        self.target_system: int | None = None
        self.target_component = 1
        self.autopilot: int | None = None
        self.autopilot_module: Autopilot | None = None  # the registry's module for it, if any
        self.last_heartbeat: ModeSample | None = None
        self.last_heartbeat_s: float | None = None
        self.last_rx_s: float | None = None
        self.last_time_boot_ms = 0
        # EXTENDED_SYS_STATE.landed_state of the pinned vehicle (MAV_LANDED_STATE; None: never sent)
        self.landed_state: int | None = None
        self.rc = RcState()  # the vehicle's RC link (SYS_STATUS, RC_CHANNELS): the hand-back's choice
        # the pinned vehicle's GPS_GLOBAL_ORIGIN (lat deg, lon deg, alt m AMSL) and HOME_POSITION
        # (lat deg, lon deg, alt m AMSL, then home's local x, y, z in m); None: not (validly) sent
        self.gps_origin: tuple[float, float, float] | None = None
        self.home_position: tuple[float, float, float, float, float, float] | None = None
        self.vehicle_signs = False  # its heartbeat was signed and we have no key (see _pin)
        self.foreign = ForeignTraffic(
            self.stats, self._sender.is_own_echo, lambda fs, t_s: self.on_other_sender(fs.who, t_s)
        )
        self._unix_t0 = 0.0  # the wall clock at open(): the tlog's stamps are _unix_t0 + (clock - t0)
        self.requests = Requests(
            self.codec.mav,
            self._sender.send,
            lambda: (self.target_system or 1, self.target_component),
            lambda: self.autopilot_module,
        )
        self.timesync = Timesync(self.codec.mav, self._sender.send)
        self.clock_sync: ClockSync = self.timesync.sync  # the vehicle's clock (pinned vehicle only)
        self._hb_task: asyncio.Task[None] | None = None
        self._sync_task: asyncio.Task[None] | None = None
        self.on_heartbeat: Callable[[ModeSample, float], None] = lambda m, t: None
        self.on_position: Callable[[PositionSample, float], None] = lambda s, t: None
        self.on_attitude: Callable[[AttitudeSample, float], None] = lambda s, t: None
        self.on_statustext: Callable[[str, float], None] = lambda s, t: None
        self.on_alive: Callable[[float], None] = lambda t: None
        self.on_other_sender: Callable[[str, float], None] = lambda who, t: None
        # every PARAM_VALUE of the vehicle, decoded (name, value, t_s): asked for or not
        self.on_param_value: Callable[[str, float, float], None] = lambda name, v, t: None
        self.on_raw: Callable[[bytes], None] | None = None  # the vehicle's datagrams (proxy; see above)

    # -- lifecycle -------------------------------------------------------------------------
    async def open(self) -> None:
        if self.transport is not None:
            return
        self.clock = asyncio.get_running_loop().time  # now_s, bound to the loop it runs on
        self._sender.clock, self._sender.t0, self._unix_t0 = self.clock, self.clock(), time.time()
        self.transport = await open_transport(self.endpoint, self._on_bytes)
        self._sender.transport = self.transport
        if isinstance(self.transport, UdpTransport):  # other addresses, once pinned: the cheap path
            self.transport.on_foreign = self._on_foreign
        # with the key only a signed heartbeat identifies the vehicle; until then an udpin link
        # sends nothing, rather than to whoever sent the latest datagram
        self.transport.reply_to_latest = not self.signing.enabled
        loop = asyncio.get_running_loop()
        self._hb_task = loop.create_task(self._sender.heartbeat_loop())
        self._sync_task = loop.create_task(
            self.timesync.run(self.clock, lambda: self.target_system is not None)
        )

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

    # -- identification (link/identify.py decides, the link pins) ---------------------------
    @property
    def sysid(self) -> int | None:
        return self.identity.sysid

    @property
    def identify_window_s(self) -> float:
        return self.identity.window_s

    @property
    def identify_error(self) -> str | None:
        """Why identification was refused (two autopilots; none of system ``sysid``), or None."""
        return self.identity.error

    async def wait_vehicle(self, timeout_s: float) -> bool:
        """True once the vehicle is pinned; False after ``timeout_s`` or when identification is
        refused (:attr:`identify_error` says why)."""
        return await self.identity.wait(timeout_s, self.clock, self._decide)

    def _identify(self, msg: Any, t_s: float, source: Source) -> None:
        if self.identity.offer(msg, t_s, source):
            self._decide(t_s)

    def _decide(self, t_s: float) -> None:
        """Pin the vehicle if identification has decided on one."""
        winner = self.identity.decide()
        if winner is not None:
            self._pin(winner)

    def _pin(self, c: Candidate) -> None:
        hb = c.heartbeat
        self.vehicle_source, self.target_system, self.target_component = c.source, c.system, c.component
        self._sender.target = (c.system, c.component)
        self._vehicle_codec = self.parser(c.source)
        self.autopilot, self.autopilot_module = hb.autopilot, lookup(hb.autopilot)
        self.last_rx_s = self.last_heartbeat_s = c.last_s
        self.last_heartbeat = ModeSample(0, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status)
        self.vehicle_signs = self.signing.unkeyed_signer(bytes(hb.get_msgbuf()))
        if self.vehicle_signs:
            log.warning(
                "the vehicle signs its frames (MAVLink 2 signing) and we have no key: unless it accepts "
                "unsigned frames it ignores everything we send (give the signing key)"
            )
        if self.transport is not None:
            self.transport.pin(c.source)
        others = self.identity.others()
        log.info(
            "vehicle: %s, type %d%s",
            c.describe(),
            hb.type,
            f" (ignoring {', '.join(others)})" if others else "",
        )

    def _may_repin(self, msg: Any, t_s: float) -> bool:
        """Whether ``msg`` (the pinned ids, from another source) moves the vehicle there: only
        with signing, where it is signed with the key and the newest frame of its stream from
        any source (:class:`~eso_offboard.link.signing.StreamTable`), so neither a spoofed
        source nor a replay can move it; a HEARTBEAT of an autopilot at once, anything else
        once the pinned source has been silent for :data:`REPIN_QUIET_S`. Without signing the
        pin holds for the life of the link."""
        if not self.signing.enabled or not msg._signed:
            return False
        if msg.get_type() == "HEARTBEAT":
            hb = Heartbeat(msg.get_srcSystem(), msg.get_srcComponent(), msg.autopilot, msg.type)
            return is_autopilot(hb)
        return self.last_rx_s is None or t_s - self.last_rx_s >= REPIN_QUIET_S

    def _repin(self, source: Source, why: str) -> None:
        old = self.vehicle_source
        self.vehicle_source = source
        self._vehicle_codec = self.parser(source)
        if self.transport is not None:
            self.transport.pin(source)
        self.stats.repins += 1
        log.warning(
            "vehicle re-pinned to %s (was %s): its signed %s came from there (a NAT rebinding or a "
            "reconnect); everything we send goes there now",
            describe(source),
            "nothing" if old is None else describe(old),
            why,
        )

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
        codec = Codec(0, 0, discard, self.signing_key, self.streams)
        self._parsers[source] = codec
        return codec

    @property
    def foreign_setpoint(self) -> ForeignSetpoint | None:
        """The latest offboard setpoint someone else sent the vehicle (see :mod:`.foreign`)."""
        return self.foreign.latest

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
            self.signing.follow(codec.mav.signing)  # sign on from the vehicle's timestamp if ahead
        if pinned and self.on_raw is not None and self.signing_key is not None and msgs:
            # signing on: only the frames whose signature held, as they came (signature kept)
            self.on_raw(b"".join(bytes(m.get_msgbuf()) for m in msgs))
        for msg in msgs:
            self.stats.rx_msgs += 1
            if pinned and self._tlog is not None:
                self._tlog.write(msg.get_msgbuf())
            self._dispatch(msg, t_s, source)

    def _on_foreign(self, data: bytes, source: Source) -> None:
        """A UDP datagram from another address than the pinned vehicle's (the transport tells
        them apart): :meth:`ForeignTraffic.datagram <eso_offboard.link.foreign.ForeignTraffic.datagram>`
        walks it and hands back to :meth:`_on_bytes` only the frames that can matter."""
        check = self._signature_holds if self.signing.enabled else None
        self.foreign.datagram(data, source, self.clock(), self._on_bytes, check)

    def _signature_holds(self, frame: bytes, system: int, component: int) -> bool:
        """``frame`` (signed) is signed with our key and new on its stream (nothing recorded)."""
        key = self.signing_key
        assert key is not None
        floor = self.signing.ours.timestamp
        return self.streams.check(frame, system, component, key, floor, record=False) is not None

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
            self.foreign.count(source, t_s, name)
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
        if msg.get_srcSystem() != self.target_system or msg.get_srcComponent() != self.target_component:
            self.foreign.message(msg, t_s, source, self.target_system)
            return
        if source != self.vehicle_source:
            if not self._may_repin(msg, t_s):
                self.foreign.message(msg, t_s, source, self.target_system)
                return
            self._repin(source, msg.get_type())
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
            param = self.requests.on_param_value(msg)
            if param is not None:
                self.on_param_value(param[0], param[1], t_s)
        elif mtype == "STATUSTEXT":
            self.on_statustext(str(msg.text), t_s)
        elif mtype == "TIMESYNC":
            self.timesync.on_timesync(msg, t_s)
        elif mtype == "EXTENDED_SYS_STATE":
            self.landed_state = int(msg.landed_state)
        elif mtype == "SYS_STATUS":
            self.rc = self.rc.with_status(
                msg.onboard_control_sensors_present, msg.onboard_control_sensors_health, t_s
            )
        elif mtype == "RC_CHANNELS":
            chans = [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]
            self.rc = self.rc.with_channels(msg.chancount, msg.rssi, chans, t_s)
        elif mtype == "GPS_GLOBAL_ORIGIN":
            point = _geo_point(msg.latitude, msg.longitude, msg.altitude)
            if point is not None:
                self.gps_origin = point
        elif mtype == "HOME_POSITION":
            point = _geo_point(msg.latitude, msg.longitude, msg.altitude)
            local = (float(msg.x), float(msg.y), float(msg.z))
            if point is not None and all(math.isfinite(v) and abs(v) < 1e6 for v in local):
                self.home_position = (*point, *local)

    def _position(self, sample: PositionSample, t_s: float) -> None:
        self.last_time_boot_ms = sample.time_boot_ms
        self.on_position(sample, t_s)

    # -- send (link/sender.py) ---------------------------------------------------------------
    def send_raw(self, frame: bytes) -> None:
        """One frame to the vehicle (the proxy forwarding a planner's message): as it is, or with
        signing on signed with our key, its ids and sequence kept
        (:func:`~eso_offboard.link.signing.sign_frame`; ``ValueError`` if it cannot be, e.g.
        MAVLink 1)."""
        self._sender.send_bytes(self.signing.sign(frame))

    def time_boot_ms(self) -> int:
        """Our own boot time for outgoing messages (the clock since :meth:`open`)."""
        return self._sender.time_boot_ms()

    def _unix_s(self) -> float:
        """Wall time for the tlog's stamps, on the loop's clock since :meth:`open`."""
        return self._unix_t0 + (self.clock() - self._sender.t0)

    @property
    def clock_offset_s(self) -> float | None:
        """Our clock minus the vehicle's boot clock (None until measured)."""
        return self.timesync.offset_s

    @property
    def clock_offset_error_s(self) -> float | None:
        """How far :attr:`clock_offset_s` may be off: half the round trip it was measured over."""
        return self.timesync.offset_error_s

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_rad: float
    ) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED (see :meth:`Sender.send_position_target
        <eso_offboard.link.sender.Sender.send_position_target>`)."""
        return self._sender.send_position_target(pos_ned_m, vel_ned_m_s, acc_ned_m_s2, yaw_rad)

    def send_debug_vect(self, name: str, v: Vec3) -> None:
        """DEBUG_VECT (graphable in QGroundControl / MAVProxy); ``name`` at most 10 chars."""
        self._sender.send_debug_vect(name, v)

    def send_named_float(self, name: str, value: float) -> None:
        self._sender.send_named_float(name, value)

    def send_statustext(
        self, text: str | bytes, severity: int = 6, chunk_id: int = 0, chunk_seq: int = 0
    ) -> None:
        """One STATUSTEXT chunk (:meth:`~eso_offboard.link.sender.Sender.send_statustext`)."""
        self._sender.send_statustext(text, severity, chunk_id, chunk_seq)

    async def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 3) -> float | None:
        return await self.requests.read_param(name, timeout_s, retries)

    async def set_message_interval(self, msg_id: int, rate_hz: float) -> CommandResult:
        """MAV_CMD_SET_MESSAGE_INTERVAL on this link; ``rate_hz <= 0`` stops the stream (interval
        -1, which both autopilots take as "stop sending")."""
        interval_us = -1.0 if rate_hz <= 0.0 else 1e6 / rate_hz
        return await self.requests.command(CMD_SET_MESSAGE_INTERVAL, (float(msg_id), interval_us))

    # -- autopilot actions (the sequences come from the autopilot module) ---------------------
    async def engage(self, autopilot: Autopilot) -> CommandResult:
        """Request OFFBOARD / GUIDED."""
        cmd, params = autopilot.engage_command()
        return await self.requests.command(cmd, params, timeout_s=1.0, retries=2)

    async def handback(self, autopilot: Autopilot, kind: str) -> CommandResult:
        """Request hold / land once (re-sent only without an answer, within ~0.6 s); the hold mode
        as the vehicle's RC state allows (:meth:`Autopilot.handback_command`)."""
        cmd, params = autopilot.handback_command(kind, self.rc, self.clock())
        return await self.requests.command(cmd, params, timeout_s=0.3, retries=2)

    async def takeoff(self, autopilot: Autopilot, altitude_m: float) -> tuple[CommandResult, str]:
        """Arm and take off: the first result that is not ACCEPTED and its command."""
        for cmd, params in autopilot.takeoff_commands(altitude_m):
            result = await self.requests.command(cmd, params, timeout_s=1.0, retries=3)
            if not result.accepted:
                return result, f"command {cmd}: {result.name}"
            await asyncio.sleep(0.2)
        return CommandResult.ACCEPTED, ""
