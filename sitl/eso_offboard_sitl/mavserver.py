"""MAVLink side of the mock: decodes what peers send, encodes telemetry, answers commands.

System 1, component 1 (autopilot), MAVLink 2 framing (pymavlink's v2.0 ``ardupilotmega`` dialect,
a superset of ``common``). Every COMMAND_LONG / COMMAND_INT addressed to us (target 0 or 1) gets
a COMMAND_ACK addressed to the sender's system and component, whatever it carries: a command the
mock does not know is answered MAV_RESULT_UNSUPPORTED, as both autopilots do (PX4
``src/modules/commander/Commander.cpp`` ``Commander::handle_command``, the ``default:`` case
"Warn about unsupported commands"; ArduPilot ``libraries/GCS_MAVLink/GCS_Common.cpp``
``handle_command_int_packet``, whose default is MAV_RESULT_UNSUPPORTED), and a handler that fails
on the parameters (NaN, inf, out of range) answers MAV_RESULT_FAILED instead of raising.
MAV_CMD_REQUEST_MESSAGE of a message the mock does not send is answered as the autopilot does:
PX4 DENIED (``src/modules/mavlink/mavlink_receiver.cpp``, ``handle_request_message_command``:
``message_sent ? ACCEPTED : DENIED``), ArduPilot FAILED (``GCS_Common.cpp``,
``handle_command_request_message``: an id without an ``ap_message`` is MAV_RESULT_FAILED).
PROTOCOL_VERSION is sent only where the installed dialect defines it (pymavlink's generated
``ardupilotmega`` may lack it); otherwise MAV_CMD_REQUEST_PROTOCOL_VERSION is UNSUPPORTED.

Parameters of the personality are served with the PARAM protocol (PX4: int parameters byte-wise
in the float field; ArduPilot: cast), matching the capability bit in AUTOPILOT_VERSION.

MAVLink 2 signing: a SETUP_SIGNING message sets the key and initial timestamp (an all-zero key
and timestamp turn signing off). With a key, every frame we send is signed and a frame that is
unsigned or badly signed is dropped (``stats["rx_rejected_signature"]``) unless the personality
accepts it unsigned: PX4 (``src/modules/mavlink/mavlink_sign_control.cpp``,
``MavlinkSignControl::accept_unsigned``) always lets RADIO_STATUS, ADSB_VEHICLE and COLLISION
through and otherwise follows ``MAV_SIGN_CFG`` (0: signing optional, everything accepted; 1:
required except on USB; 2: always required; the mock's links are network links, never USB);
ArduPilot (``libraries/GCS_MAVLink/GCS_Signing.cpp``, ``accept_unsigned_callback``) lets only
RADIO_STATUS and RADIO through (its channel 0, USB, is trusted; the mock's links are not it).
"""

from __future__ import annotations

import logging
import math
import struct
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import ftp
from . import rotation as rot
from .autopilot import (
    MAV_AUTOPILOT_PX4,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_UNSUPPORTED,
    MAV_TYPE_QUADROTOR,
    PARAM_REAL32,
    Autopilot,
    as_int,
)
from .geodesy import ned_to_global
from .mission import MissionProtocol
from .view import Snapshot, VehicleView

log = logging.getLogger(__name__)

MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_PROTOCOL_VERSION = 519
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
MAV_CMD_GET_HOME_POSITION = 410
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAVLINK_MSG_ID_PROTOCOL_VERSION = 300
# PROTOCOL_VERSION can be sent only if the dialect pymavlink generated defines it
HAS_PROTOCOL_VERSION = hasattr(mavlink.MAVLink, "protocol_version_encode")

# SYS_STATUS sensor bits reported present, enabled and healthy (MAVSDK's health reads them).
SENSORS_OK = (
    1
    | 2
    | 4
    | 8
    | 32  # gyro, accel, mag, baro, GPS
    | 1024
    | 2048
    | 4096
    | 8192
    | 16384
    | 32768  # rate/attitude/yaw/z/xy control, motor outputs
    | (1 << 21)
    | (1 << 25)
    | (1 << 28)  # AHRS, battery, pre-arm check
)
GEOFENCE = 1 << 20  # MAV_SYS_STATUS_GEOFENCE
CAP_MAVLINK2 = 8192
CAPABILITIES_COMMON = 4 | 8 | 128 | 256 | CAP_MAVLINK2  # mission int, command int, att/pos targets
CAP_PARAM_BYTEWISE, CAP_PARAM_C_CAST = 16, 1 << 17
SW_VERSION = {"px4": (1, 15, 0), "ardupilot": (4, 5, 0)}

# Default stream intervals (s); LOCAL_POSITION_NED follows the sensor unless set explicitly.
DEFAULT_INTERVALS: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.02,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.02,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 0.1,
}
# What the autopilots' default streams carry that MAVSDK and DroneKit read. PX4 normal mode
# (mavlink/mavlink_main.cpp configure_streams_to_default): GPS_RAW_INT 1 Hz, VFR_HUD 4 Hz,
# BATTERY_STATUS 0.5 Hz; MISSION_CURRENT from mavlink_mission.cpp. ArduPilot streams groups
# (GCS_MAVLink/GCS_Common.cpp, ArduCopter/GCS_MAVLink_Copter.cpp STREAM_*_msgs) at the SRx_ rates a GCS
# sets with REQUEST_DATA_STREAM: EXTENDED_STATUS (SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT),
# POSITION (GLOBAL_POSITION_INT), EXTRA1 (ATTITUDE), EXTRA2 (VFR_HUD), EXTRA3 (BATTERY_STATUS,
# EKF_STATUS_REPORT). The mock starts the ArduPilot streams at these same rates.
MSG = mavlink
DEFAULT_INTERVALS.update(
    {
        MSG.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
        MSG.MAVLINK_MSG_ID_VFR_HUD: 0.25,
        MSG.MAVLINK_MSG_ID_BATTERY_STATUS: 2.0,
        MSG.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    }
)
ARDUPILOT_INTERVALS = {MSG.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 1.0}
# ArduCopter's stream groups carry no EXTENDED_SYS_STATE (STREAM_*_msgs in
# ArduCopter/GCS_MAVLink_Copter.cpp; none in the recorded SITL's tlogs): sent only when asked for
# (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE: GCS_Common.cpp send_extended_sys_state)
ARDUPILOT_NOT_STREAMED = (MSG.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,)
DATA_STREAMS = {  # MAV_DATA_STREAM id -> messages (ArduPilot's groups, as far as the mock has them)
    2: (MSG.MAVLINK_MSG_ID_SYS_STATUS, MSG.MAVLINK_MSG_ID_GPS_RAW_INT, MSG.MAVLINK_MSG_ID_MISSION_CURRENT),
    6: (MSG.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    10: (MSG.MAVLINK_MSG_ID_ATTITUDE,),
    11: (MSG.MAVLINK_MSG_ID_VFR_HUD,),
    12: (MSG.MAVLINK_MSG_ID_BATTERY_STATUS, MSG.MAVLINK_MSG_ID_EKF_STATUS_REPORT),
}
GPS_FIX_TYPE_3D, GPS_SATELLITES = 3, 12
# EKF_STATUS_REPORT flags: attitude, velocity horiz/vert, position horiz rel/abs, vert abs,
# predicted horiz rel/abs (AP_NavEKF3 send_status_report); DroneKit's is_armable reads them
EKF_FLAGS_OK = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512
BATTERY_CELLS_MV = (4050, 4050, 4050, 4050)
GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)
INT32_MAX = 2**31 - 1
LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MAV_LANDED_STATE_ON_GROUND, MAV_LANDED_STATE_IN_AIR = 1, 2
MAX_PARSERS = 32  # peers with a parser at once (the link forgets idle ones; this bounds a burst)
_SAT = mavlink.MAVLink_set_attitude_target_message
_SPT = mavlink.MAVLink_set_position_target_local_ned_message
# the offboard setpoints, decoded without pymavlink: message id -> (payload layout, crc extra)
_SETPOINTS = {m.id: (struct.Struct(m.unpacker.format), bytes((m.crc_extra,))) for m in (_SAT, _SPT)}
_SPT_VALUES = ("x", "y", "z", "vx", "vy", "vz", "afx", "afy", "afz", "yaw")
_V2_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, msgid 24 bit
_MCRF4XX = mavlink.mcrf4xx  # X.25 (CRC-16/MCRF4XX) in C (pymavlink's fastcrc); None without it
_LAYOUTS: dict[type, tuple[tuple[tuple[str, bool], ...], bytes]] = {}  # message class -> fields, crc extra


def _layout(cls: type) -> tuple[tuple[tuple[str, bool], ...], bytes]:
    """A message class's fields in wire order, each as the attribute that holds its wire value
    (pymavlink keeps a char array's bytes in ``_<name>_raw``) and whether it is an array to
    spread, and the class's CRC extra byte."""
    found = _LAYOUTS.get(cls)
    if found is None:
        types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))  # type: ignore[attr-defined]
        fields = tuple(
            (f"_{name}_raw", False) if types[name] == "char" else (name, n > 0)
            for name, n in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True)  # type: ignore[attr-defined]
        )
        found = _LAYOUTS[cls] = (fields, bytes((cls.crc_extra,)))  # type: ignore[attr-defined]
    return found


def x25(body: bytes, crc_extra: bytes) -> int:
    """MAVLink's X.25 checksum (CRC-16/MCRF4XX) of a frame's bytes after the magic byte and the
    message's CRC extra byte, as pymavlink's ``x25crc`` computes it."""
    if _MCRF4XX is None:
        c = mavlink.x25crc(body)
        c.accumulate(crc_extra)
        return int(c.crc)
    return int(_MCRF4XX(crc_extra, _MCRF4XX(body, 0xFFFF)))


def frame_v2(msg: Any, seq: int, system: int, component: int) -> bytes:
    """``msg`` as an unsigned MAVLink 2 frame: the bytes of pymavlink's ``msg.pack(mav)`` (a test
    compares them), without the header object and the bookkeeping pack() also does (the mock
    sends hundreds of messages a second)."""
    cls = type(msg)
    fields, crc_extra = _layout(cls)
    values: list[Any] = []
    for name, spread in fields:
        if spread:
            values.extend(getattr(msg, name))
        else:
            values.append(getattr(msg, name))
    payload = cls.unpacker.pack(*values)  # type: ignore[attr-defined]
    n = len(payload)
    while n > 1 and payload[n - 1] == 0:  # MAVLink 2 drops trailing zero bytes
        n -= 1
    msg_id = cls.id  # type: ignore[attr-defined]
    head = _V2_HEADER.pack(0xFD, n, 0, 0, seq, system, component, msg_id & 0xFFFF, msg_id >> 16)
    body = head[1:] + payload[:n]
    return b"\xfd" + body + struct.pack("<H", x25(body, crc_extra))


class MavServer:
    """Encoding/decoding for one vehicle; called from the vehicle loop thread only."""

    def __init__(self, vehicle: VehicleView, send: Callable[[bytes], None]) -> None:
        self.v = vehicle
        self._send = send
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        # one parser per peer (a TCP read may end mid-frame), least recently used first
        self._parsers: OrderedDict[tuple[str, int], mavlink.MAVLink] = OrderedDict()
        self.defaults: dict[int, float] = dict(DEFAULT_INTERVALS)
        if vehicle.ap.autopilot_id != MAV_AUTOPILOT_PX4:
            self.defaults.update(ARDUPILOT_INTERVALS)
            for msg_id in ARDUPILOT_NOT_STREAMED:  # settable, off by default
                self.defaults[msg_id] = -1.0
        self.intervals: dict[int, float] = dict(self.defaults)
        self.mission = MissionProtocol(
            vehicle.ap.nav, self.mav, self.send, vehicle.home, vehicle.ap.autopilot_id != MAV_AUTOPILOT_PX4
        )
        self.position_interval_s: float | None = None  # None = every sensor sample
        self.next_due: dict[int, float] = dict.fromkeys(self.intervals, 0.0)
        self._streams_at = 0.0  # no stream is due before this (streams_due's last answer)
        self.stats = {"rx_msgs": 0, "rx_bad": 0, "rx_rejected_signature": 0}
        self.signing_key: bytes | None = None
        self._signing_timestamp = 0

    @property
    def ap(self) -> Autopilot:
        return self.v.ap

    # ---- sending -----------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        mav = self.mav
        if mav.signing.sign_outgoing:
            frame = msg.pack(mav)
        else:
            frame = frame_v2(msg, mav.seq, mav.srcSystem, mav.srcComponent)
        mav.seq = (mav.seq + 1) % 256  # pack() alone does not advance the sequence
        self._send(frame)

    def statustext(self, severity: int, text: str) -> None:
        self.send(self.mav.statustext_encode(severity, text[:50].encode("ascii", "replace")))

    def send_stream(self, msg_id: int, s: Snapshot | None = None) -> None:
        """Send one stream's message, from ``s`` (the vehicle's state now, taken if not given)."""
        v, ap, m = self.v, self.ap, self.mav
        if s is None:
            s = v.state()
        tb = s.time_boot_ms
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self.send(
                m.heartbeat_encode(
                    MAV_TYPE_QUADROTOR, ap.autopilot_id, ap.base_mode, ap.custom_mode, ap.system_status
                )
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            # ArduPilot reports the geofence healthy whenever it is not breached, even with no
            # fence (GCS_MAVLINK::update_sensor_status_flags); MAVProxy says "fence breach" otherwise
            health = SENSORS_OK | (GEOFENCE if ap.autopilot_id != MAV_AUTOPILOT_PX4 else 0)
            self.send(
                m.sys_status_encode(SENSORS_OK, SENSORS_OK, health, 250, 16200, 1000, 90, 0, 0, 0, 0, 0, 0)
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            roll, pitch, yaw = rot.to_euler(s.q_wxyz)
            w = s.rates_frd_rad_s
            self.send(m.attitude_encode(tb, roll, pitch, yaw, w[0], w[1], w[2]))
        elif msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            q, w = s.q_wxyz, s.rates_frd_rad_s
            self.send(m.attitude_quaternion_encode(tb, q[0], q[1], q[2], q[3], w[0], w[1], w[2]))
        elif msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            h = v.home
            lat, lon, alt = ned_to_global(h.lat_deg, h.lon_deg, h.alt_amsl_m, s.pos_ned_m)
            vel = s.vel_ned_m_s
            hdg = int(round(math.degrees(rot.yaw_of(s.q_wxyz)) % 360.0 * 100)) % 36000
            self.send(
                m.global_position_int_encode(
                    tb,
                    int(lat * 1e7),
                    int(lon * 1e7),
                    int(alt * 1000),
                    int(-s.pos_ned_m[2] * 1000),
                    int(vel[0] * 100),
                    int(vel[1] * 100),
                    int(vel[2] * 100),
                    hdg,
                )
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            h = v.home
            self.send(
                m.home_position_encode(
                    int(h.lat_deg * 1e7),
                    int(h.lon_deg * 1e7),
                    int(h.alt_amsl_m * 1000),
                    0.0,
                    0.0,
                    0.0,
                    [1.0, 0.0, 0.0, 0.0],
                    0.0,
                    0.0,
                    0.0,
                    int(v.sim_time() * 1e6),
                )
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            self.send(
                m.extended_sys_state_encode(
                    0, MAV_LANDED_STATE_ON_GROUND if s.landed else MAV_LANDED_STATE_IN_AIR
                )
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET:
            q = ap.q_sp or s.q_wxyz
            r = ap.rates_sp or (0.0, 0.0, 0.0)
            self.send(m.attitude_target_encode(tb, 0, list(q), r[0], r[1], r[2], float(ap.thrust)))
        elif msg_id == mavlink.MAVLINK_MSG_ID_GPS_RAW_INT:
            h = v.home
            lat, lon, alt = ned_to_global(h.lat_deg, h.lon_deg, h.alt_amsl_m, s.pos_ned_m)
            vel = s.vel_ned_m_s
            cog = math.degrees(math.atan2(vel[1], vel[0])) % 360.0
            self.send(
                m.gps_raw_int_encode(
                    int(v.sim_time() * 1e6), GPS_FIX_TYPE_3D, int(lat * 1e7), int(lon * 1e7),
                    int(alt * 1000), 80, 120, int(math.hypot(vel[0], vel[1]) * 100),
                    int(cog * 100) % 36000, GPS_SATELLITES,
                )
            )  # fmt: skip
        elif msg_id == mavlink.MAVLINK_MSG_ID_VFR_HUD:
            h = v.home
            vel = s.vel_ned_m_s
            hdg = int(round(math.degrees(rot.yaw_of(s.q_wxyz)))) % 360
            gs = math.hypot(vel[0], vel[1])
            self.send(
                m.vfr_hud_encode(
                    gs, gs, hdg, int(round(100 * ap.thrust)), h.alt_amsl_m - s.pos_ned_m[2], -vel[2]
                )
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
            # a constant healthy 4S pack (the mock has no battery model), as SYS_STATUS says
            cells = [*BATTERY_CELLS_MV, *([65535] * 6)]
            self.send(m.battery_status_encode(0, 1, 1, 2500, cells, 1000, 500, -1, 90))
        elif msg_id == mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT:
            self.send(m.ekf_status_report_encode(EKF_FLAGS_OK, 0.02, 0.02, 0.02, 0.02, 0.0))
        elif msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
            self.mission.send_current()
        elif msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.send_autopilot_version()
        elif msg_id == LOCAL_POSITION_NED:
            sample = v.last_published
            if sample is not None:
                self.send_local_position(*sample)

    def send_local_position(self, time_boot_ms: int, pos: tuple[float, ...], vel: tuple[float, ...]) -> None:
        self.send(
            self.mav.local_position_ned_encode(time_boot_ms, pos[0], pos[1], pos[2], vel[0], vel[1], vel[2])
        )

    def send_autopilot_version(self) -> None:
        major, minor, patch = SW_VERSION[self.ap.name]
        cap = CAPABILITIES_COMMON | (
            CAP_PARAM_BYTEWISE if self.ap.autopilot_id == MAV_AUTOPILOT_PX4 else CAP_PARAM_C_CAST
        )
        sw = (major << 24) | (minor << 16) | (patch << 8) | 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
        self.send(
            self.mav.autopilot_version_encode(
                cap, sw, sw, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x4D4F434B, [0] * 18
            )
        )

    def _stream_changed(self, msg_id: int, now_s: float) -> None:
        """A stream's interval was set: it is due now, at its new rate."""
        self.next_due[msg_id] = now_s
        self._streams_at = min(self._streams_at, now_s)

    def streams_due(self, now_s: float) -> float:
        """Send every stream that is due; return the next due time."""
        if now_s >= self._streams_at:
            self._streams_at = self._send_due(now_s)
        while self.ap.statustext:
            self.statustext(*self.ap.statustext.pop(0))
        self.mission.send_events()
        return self._streams_at

    def _send_due(self, now_s: float) -> float:
        nxt = math.inf
        state: Snapshot | None = None  # one for every message sent now
        next_due = self.next_due
        for msg_id, interval in self.intervals.items():
            if interval <= 0:
                continue
            due = next_due.get(msg_id, 0.0)
            if now_s >= due:
                if not (msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and self.v.heartbeat_suppressed(now_s)):
                    if state is None:
                        state = self.v.state()
                    self.send_stream(msg_id, state)
                due = due + interval if 0.0 < due and now_s - due < interval else now_s + interval
                next_due[msg_id] = due
            if due < nxt:
                nxt = due
        return nxt

    # ---- parameters --------------------------------------------------------------------
    def _param_value(self, name: str) -> None:
        names = list(self.ap.params)
        p = self.ap.params[name]
        if p.ptype == PARAM_REAL32 or self.ap.autopilot_id != MAV_AUTOPILOT_PX4:
            value = float(p.value)
        else:  # PX4 byte-wise: the int32's bytes in the float field
            value = struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
        self.send(self.mav.param_value_encode(name.encode(), value, p.ptype, len(names), names.index(name)))

    def _param_decode(self, name: str, value: float, ptype: int) -> float:
        p = self.ap.params[name]
        if p.ptype != PARAM_REAL32 and self.ap.autopilot_id == MAV_AUTOPILOT_PX4:
            return float(struct.unpack("<i", struct.pack("<f", value))[0])
        return float(value)

    # ---- receiving ---------------------------------------------------------------------
    def forget_peer(self, addr: tuple[str, int]) -> None:
        """The link dropped a peer: drop its parser (and any partial frame) too."""
        self._parsers.pop(addr, None)

    def handle_datagram(self, data: bytes, addr: tuple[str, int], now_s: float) -> bool:
        """Take one datagram from ``addr``. False if it was only an attitude setpoint (which
        changes nothing the vehicle's timers and streams depend on), True otherwise."""
        parser = self._parsers.get(addr)
        if parser is None:
            parser = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
            parser.robust_parsing = True
            self._parsers[addr] = parser
            if self.signing_key is not None:
                self._apply_signing(parser)
            while len(self._parsers) > MAX_PARSERS:
                self._parsers.popitem(last=False)
        else:
            self._parsers.move_to_end(addr)
        fast = self._setpoint(data, parser)
        if fast is not None:
            self.stats["rx_msgs"] += 1
            msg_id, fields = fast
            if msg_id == _SAT.id:
                _, q0, q1, q2, q3, rr, pr, yr, thrust, ts, tc, mask = fields
                if ts in (0, 1) and tc in (0, 1):
                    self.ap.on_attitude_target((q0, q1, q2, q3), (rr, pr, yr), thrust, mask, now_s)
            else:
                mask, ts, tc, frame = fields[12:]
                if ts in (0, 1) and tc in (0, 1):
                    values = dict(zip(_SPT_VALUES, fields[1:11], strict=True))
                    self.ap.on_position_target(values, mask, frame, now_s)
            return bool(self.ap.statustext)
        rejects = parser.signing.reject_count
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception as exc:  # noqa: BLE001 - a hostile datagram must not kill the mock
            self.stats["rx_bad"] += 1
            log.debug("bad datagram from %s: %s", addr, exc)
            return True
        self.stats["rx_rejected_signature"] += parser.signing.reject_count - rejects
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.stats["rx_bad"] += 1
                continue
            self.stats["rx_msgs"] += 1
            try:
                self.handle(msg, now_s)
            except Exception:  # noqa: BLE001
                log.exception("error handling %s", msg.get_type())
        return True

    def _setpoint(self, data: bytes, parser: Any) -> tuple[int, tuple[Any, ...]] | None:
        """``(message id, fields)`` if ``data`` is exactly one unsigned MAVLink 2
        SET_ATTITUDE_TARGET or SET_POSITION_TARGET_LOCAL_NED frame with a valid CRC, signing is
        off and the peer's parser holds no partial frame; else None (pymavlink parses it). The
        setpoint stream is most of what the mock decodes; a test checks this against pymavlink."""
        n = len(data)
        if self.signing_key is not None or n < 12 or data[0] != 0xFD or data[2] != 0 or data[8] or data[9]:
            return None
        layout = _SETPOINTS.get(data[7])
        if layout is None:
            return None
        payload_struct, crc_extra = layout
        plen = data[1]
        if n != plen + 12 or plen > payload_struct.size or parser.buf_len():
            return None
        if x25(data[1 : 10 + plen], crc_extra) != data[10 + plen] | data[11 + plen] << 8:
            return None
        payload = data[10 : 10 + plen] + bytes(payload_struct.size - plen)  # MAVLink 2 zero truncation
        return data[7], payload_struct.unpack(payload)

    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, 1) and tc in (0, 1)

    def handle(self, msg: Any, now_s: float) -> None:
        t = msg.get_type()
        ap = self.ap
        if t == "SET_ATTITUDE_TARGET":
            if self._for_us(msg):
                ap.on_attitude_target(
                    msg.q,
                    (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate),
                    msg.thrust,
                    msg.type_mask,
                    now_s,
                )
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            if self._for_us(msg):
                vals = {k: getattr(msg, k) for k in _SPT_VALUES}
                ap.on_position_target(vals, msg.type_mask, msg.coordinate_frame, now_s)
        elif t == "SET_POSITION_TARGET_GLOBAL_INT":
            if self._for_us(msg):
                vals = {k: getattr(msg, k) for k in ("vx", "vy", "vz", "afx", "afy", "afz", "yaw")}
                vals.update(lat=msg.lat_int * 1e-7, lon=msg.lon_int * 1e-7, alt=msg.alt)
                ap.on_global_target(vals, msg.type_mask, msg.coordinate_frame, now_s)
        elif t.startswith("MISSION_"):
            if self._for_us(msg) and not self._guided_item(msg):
                self.mission.handle(msg)
        elif t == "REQUEST_DATA_STREAM":
            if self._for_us(msg) and ap.autopilot_id != MAV_AUTOPILOT_PX4:
                self._request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop, now_s)
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            if not self._for_us(msg):
                return
            frame = 0
            if t == "COMMAND_LONG":
                p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            else:
                frame = msg.frame
                x, y = (math.nan if v == INT32_MAX else float(v) for v in (msg.x, msg.y))
                if frame in GLOBAL_FRAMES:
                    x, y = x * 1e-7, y * 1e-7
                p = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
            try:
                result, text = self._command(msg.command, p, now_s, frame)
            except Exception as exc:  # noqa: BLE001 - a hostile command must not kill the mock
                log.warning(
                    "command %d with params %s failed: %s: %s", msg.command, p, type(exc).__name__, exc
                )
                result, text = MAV_RESULT_FAILED, ""
            self.send(
                self.mav.command_ack_encode(
                    msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
                )
            )
            if text:
                self.statustext(4, text)
        elif t == "SET_MODE":
            if msg.target_system in (0, 1):
                result, text = ap.set_mode_message(msg.base_mode, msg.custom_mode, now_s)
                if text:
                    self.statustext(4, text)
        elif t == "PARAM_REQUEST_LIST":
            if self._for_us(msg):
                for name in ap.params:
                    self._param_value(name)
        elif t == "PARAM_REQUEST_READ":
            if self._for_us(msg):
                names = list(ap.params)
                name = (
                    msg.param_id
                    if msg.param_index < 0
                    else (names[msg.param_index] if msg.param_index < len(names) else "")
                )
                if name in ap.params:
                    self._param_value(name)
        elif t == "PARAM_SET":
            if self._for_us(msg) and msg.param_id in ap.params:
                try:
                    self.v.apply_param(
                        msg.param_id, self._param_decode(msg.param_id, msg.param_value, msg.param_type)
                    )
                except ValueError as exc:
                    self.statustext(4, str(exc))
                self._param_value(msg.param_id)
        elif t == "FILE_TRANSFER_PROTOCOL":
            if self._for_us(msg):
                answer = ftp.reply(bytes(msg.payload))
                if answer is not None:
                    self.send(
                        self.mav.file_transfer_protocol_encode(
                            0, msg.get_srcSystem(), msg.get_srcComponent(), list(answer)
                        )
                    )
        elif t == "SETUP_SIGNING":
            if msg.target_system in (0, 1):
                self._setup_signing(bytes(msg.secret_key), int(msg.initial_timestamp))
        elif t == "TIMESYNC":
            # A request (tc1 = 0) is answered at once with the receive time on the boot clock
            # time_boot_ms counts, in ns: PX4 src/modules/mavlink/mavlink_timesync.cpp
            # (tc1 = hrt_absolute_time() * 1000), ArduPilot libraries/GCS_MAVLink/GCS_Common.cpp
            # (timesync_receive_timestamp_ns()). Replies (tc1 != 0) are not used.
            if msg.tc1 == 0:
                self.send(self.mav.timesync_encode(self.v.time_boot_ns(), msg.ts1))

    def _guided_item(self, msg: Any) -> bool:
        """ArduPilot's guided goto: a MISSION_ITEM(_INT) with current = 2 is a destination, not
        part of an upload (GCS_Common.cpp handle_mission_item -> handle_guided_request)."""
        t = msg.get_type()
        if t not in ("MISSION_ITEM", "MISSION_ITEM_INT") or msg.current != 2:
            return False
        if self.ap.autopilot_id == MAV_AUTOPILOT_PX4:
            return False
        item = MissionProtocol.item_from(msg, t == "MISSION_ITEM_INT")
        ok = self.ap.guided_goto(item.frame, item.x, item.y, item.z)
        self.send(
            self.mav.mission_ack_encode(
                msg.get_srcSystem(), msg.get_srcComponent(), 0 if ok else 1, getattr(msg, "mission_type", 0)
            )
        )
        return True

    def _request_data_stream(self, stream_id: int, rate_hz: int, start: int, now_s: float) -> None:
        """ArduPilot GCS_Common.cpp handle_request_data_stream: set the group's rate (0 = stop)."""
        groups = DATA_STREAMS.values() if stream_id == 0 else [DATA_STREAMS.get(stream_id, ())]
        for ids in groups:
            for msg_id in ids:
                if msg_id in self.intervals:
                    self.intervals[msg_id] = 1.0 / rate_hz if start and rate_hz > 0 else -1.0
                    self._stream_changed(msg_id, now_s)

    # ---- signing -----------------------------------------------------------------------
    def _setup_signing(self, key: bytes, initial_timestamp: int) -> None:
        """PX4 ``MavlinkSignControl::check_for_signing`` / ArduPilot ``handle_setup_signing``:
        the new key and timestamp take effect at once on every link."""
        if initial_timestamp == 0 and not any(key):
            self.signing_key = None
            for m in (self.mav, *self._parsers.values()):
                m.signing.secret_key, m.signing.sign_outgoing = None, False
                m.signing.allow_unsigned_callback = None
            log.info("signing disabled")
            return
        self.signing_key, self._signing_timestamp = key, initial_timestamp
        for m in (self.mav, *self._parsers.values()):
            self._apply_signing(m)
        log.info("signing enabled")

    def _apply_signing(self, m: Any) -> None:
        s = m.signing
        s.secret_key, s.sign_outgoing, s.link_id = self.signing_key, m is self.mav, 0
        s.allow_unsigned_callback = self._accept_unsigned
        s.timestamp = max(s.timestamp, self._signing_timestamp)

    def _accept_unsigned(self, _mav: Any, msg_id: int) -> bool:
        if self.ap.autopilot_id == MAV_AUTOPILOT_PX4:
            if msg_id in (
                mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
                mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE,
                mavlink.MAVLINK_MSG_ID_COLLISION,
            ):
                return True
            cfg = self.ap.params.get("MAV_SIGN_CFG")
            return cfg is None or int(cfg.value) == 0
        return msg_id in (mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO)

    def _command(self, cmd: int, p: tuple[float, ...], now_s: float, frame: int = 0) -> tuple[int, str]:
        if cmd == MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = as_int(p[0], -1), p[1] if math.isfinite(p[1]) else 0.0
            if msg_id == LOCAL_POSITION_NED:
                self.position_interval_s = (
                    None
                    if interval_us == 0
                    else (math.inf if interval_us < 0 else max(interval_us / 1e6, 0.001))
                )
                return MAV_RESULT_ACCEPTED, ""
            if msg_id not in self.defaults:
                return MAV_RESULT_DENIED, ""
            if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and self.ap.autopilot_id == MAV_AUTOPILOT_PX4:
                # PX4 mavlink_receiver.cpp MavlinkReceiver::set_message_interval: the heartbeat's
                # rate is not settable (PX4_ERROR, answered MAV_RESULT_FAILED)
                return MAV_RESULT_FAILED, ""
            # 0: the default rate; a negative interval stops the stream on this link (PX4
            # mavlink_receiver.cpp MavlinkReceiver::set_message_interval: rate 0, "stop the
            # stream", and mavlink_main.cpp configure_stream removes it; ArduPilot GCS_Common.cpp
            # GCS_MAVLINK::set_message_interval: -1 is "stop sending", interval 0 ms)
            if interval_us == 0:
                self.intervals[msg_id] = self.defaults[msg_id]
            else:
                self.intervals[msg_id] = -1.0 if interval_us < 0 else max(interval_us / 1e6, 0.001)
            self._stream_changed(msg_id, now_s)
            return MAV_RESULT_ACCEPTED, ""
        if cmd == MAV_CMD_REQUEST_MESSAGE:
            msg_id = as_int(p[0], -1)
            if msg_id in self.defaults or msg_id in (
                LOCAL_POSITION_NED,
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            ):
                self.send_stream(msg_id)
                return MAV_RESULT_ACCEPTED, ""
            if msg_id == MAVLINK_MSG_ID_PROTOCOL_VERSION and HAS_PROTOCOL_VERSION:
                self._protocol_version()
                return MAV_RESULT_ACCEPTED, ""
            # not a message the mock sends: as the autopilot answers one it cannot send
            return (MAV_RESULT_DENIED if self.ap.autopilot_id == MAV_AUTOPILOT_PX4 else MAV_RESULT_FAILED), ""
        if cmd == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.send_autopilot_version()
            return MAV_RESULT_ACCEPTED, ""
        if cmd == MAV_CMD_REQUEST_PROTOCOL_VERSION:
            if not HAS_PROTOCOL_VERSION:
                return MAV_RESULT_UNSUPPORTED, ""
            self._protocol_version()
            return MAV_RESULT_ACCEPTED, ""
        if cmd == MAV_CMD_GET_HOME_POSITION:
            self.send_stream(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            return MAV_RESULT_ACCEPTED, ""
        if cmd == MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = self.mission.set_current(as_int(p[0], -1))
            return (MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED), ""
        try:
            result = self.ap.command(cmd, p, now_s, frame)
        except (ValueError, KeyError, OverflowError) as exc:
            log.warning("command %d with params %s failed: %s", cmd, p, exc)
            return MAV_RESULT_FAILED, ""
        if result[0] != MAV_RESULT_UNSUPPORTED:
            log.info("command %d -> result %d %s", cmd, *result)
        return result

    def _protocol_version(self) -> None:
        """PROTOCOL_VERSION: MAVLink 2.0, from 1.0 to 2.0 (only where the dialect defines it)."""
        self.send(self.mav.protocol_version_encode(200, 100, 200, [0] * 8, [0] * 8))
