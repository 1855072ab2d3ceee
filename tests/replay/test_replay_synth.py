"""Synthetic tlogs for the replay tests: a simulated plant with a known disturbance, written with
pymavlink exactly as a ground station records a link (8-byte big-endian microsecond timestamp +
raw frame), plus helpers to damage them. The plant and its attitude formula are this file's own
(not the project's conversions), so a sign or frame error in the replay shows up as a failure.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass, field

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

G = 9.8
PX4, ARDUPILOT = 12, 3
OFFBOARD = 6 << 16


@dataclass
class Pos:
    t_ms: int
    pos: tuple[float, float, float]
    vel: tuple[float, float, float]


@dataclass
class Flight:
    """What the synthetic vehicle did: its position samples and the extra streams."""

    positions: list[Pos]
    attitudes: list[tuple[int, tuple[float, float, float, float]]]
    thrusts: list[tuple[int, float]]
    sigma: tuple[float, float, float]
    period_ms: int = 20
    extra: list[tuple[int, object]] = field(default_factory=list)  # (t_ms, pymavlink message)


def _quat_from_thrust_dir(d: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """Shortest rotation taking body -z (0, 0, -1) onto the unit thrust direction ``d`` (NED)."""
    # axis = (0,0,-1) x d = (d_y, -d_x, 0); angle = acos(-d_z)
    ax, ay = d[1], -d[0]
    s = math.hypot(ax, ay)
    angle = math.acos(max(-1.0, min(1.0, -d[2])))
    if s < 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    h = 0.5 * angle
    return (math.cos(h), math.sin(h) * ax / s, math.sin(h) * ay / s, 0.0)


def simulate(
    duration_s: float = 20.0,
    rate_hz: float = 50.0,
    sigma: tuple[float, float, float] = (1.0, -0.6, 0.4),
    hover_thrust: float = 0.5,
    mass_kg: float = 2.0,
    t0_ms: int = 10_000,
    kp: float = 2.0,
    kd: float = 2.5,
    wobble_m: float = 1.0,
) -> Flight:
    """A point-mass multirotor tracking a slow circle of ``wobble_m`` with a PD force law that does
    not know the constant disturbance ``sigma`` (m/s^2). Thrust along body -z, attitude exact,
    thrust logged as ``|F| / F_full`` with ``F_full = M g / hover_thrust``."""
    dt = 0.001
    steps_per_sample = round(1.0 / (rate_hz * dt))
    p = [0.0, 0.0, -2.0]
    v = [0.0, 0.0, 0.0]
    flight = Flight([], [], [], sigma, round(1000 / rate_hz))
    f_full = mass_kg * G / hover_thrust
    n = round(duration_s / dt)
    for k in range(n + 1):
        t = k * dt
        ref = (wobble_m * math.cos(0.5 * t), wobble_m * math.sin(0.5 * t), -2.0)
        a_des = [-kp * (p[i] - ref[i]) - kd * v[i] for i in range(3)]
        f = (mass_kg * a_des[0], mass_kg * a_des[1], mass_kg * (a_des[2] - G))
        fn = math.sqrt(f[0] ** 2 + f[1] ** 2 + f[2] ** 2)
        d = (f[0] / fn, f[1] / fn, f[2] / fn)
        if k % steps_per_sample == 0:
            t_ms = t0_ms + round(t * 1000)
            flight.positions.append(Pos(t_ms, (p[0], p[1], p[2]), (v[0], v[1], v[2])))
            flight.attitudes.append((t_ms, _quat_from_thrust_dir(d)))
            flight.thrusts.append((t_ms, fn / f_full))
        acc = [f[i] / mass_kg + sigma[i] for i in range(3)]
        acc[2] += G
        for i in range(3):
            p[i] += v[i] * dt + 0.5 * acc[i] * dt * dt
            v[i] += acc[i] * dt
    return flight


class TlogWriter:
    """Encodes messages as tlog records (MAVLink 2 unless ``mavlink1``)."""

    def __init__(self, mavlink1: bool = False) -> None:
        self.mavlink1 = mavlink1
        self._mavs: dict[tuple[int, int], mavlink.MAVLink] = {}
        self.buf = bytearray()
        self.offsets: list[int] = []  # record start of every message written

    def add(
        self, msg: object, t_host_us: int, sysid: int = 1, compid: int = 1, signed_key: bytes | None = None
    ) -> None:
        mav = self._mavs.get((sysid, compid))
        if mav is None:
            mav = self._mavs[(sysid, compid)] = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            if signed_key is not None:
                mav.signing.secret_key = signed_key
                mav.signing.sign_outgoing = True
                mav.signing.link_id = 1
                mav.signing.timestamp = 1
        self.offsets.append(len(self.buf))
        self.buf += struct.pack(">Q", t_host_us) + msg.pack(mav, force_mavlink1=self.mavlink1)  # type: ignore[attr-defined]


def write_flight(
    flight: Flight,
    *,
    autopilot: int = PX4,
    custom_mode: int = OFFBOARD,
    with_thrust: bool = True,
    with_attitude: bool = True,
    mavlink1: bool = False,
    host_t0_us: int = 1_700_000_000_000_000,
    other_sources: bool = False,
    base_mode: int = 1 | 128 | 16 | 8 | 4,
) -> bytes:
    """The flight as a tlog: HEARTBEAT 1 Hz, LOCAL_POSITION_NED, ATTITUDE_QUATERNION and
    ATTITUDE_TARGET (thrust) at the sample rate; ``other_sources`` adds a GCS heartbeat (255:190),
    a camera (1:100) and an onboard computer (1:194) that also sends LOCAL_POSITION_NED."""
    w = TlogWriter(mavlink1)
    m = mavlink.MAVLink(None)
    # (stream time ms, order, msg, sysid, compid); position sample i goes to slot i of the stream
    # whatever its own time_boot_ms (so a test's duplicates / reordering stay where it put them)
    events: list[tuple[int, int, object, int, int]] = []
    if not flight.positions:
        return b""
    t_first = flight.attitudes[0][0] if flight.attitudes else flight.positions[0].t_ms
    t_last = t_first + flight.period_ms * (len(flight.positions) - 1)
    for t in range(t_first, t_last + 1, 1000):
        events.append((t, 0, m.heartbeat_encode(2, autopilot, base_mode, custom_mode, 4, 3), 1, 1))
        if other_sources:
            events.append((t, 0, m.heartbeat_encode(6, 8, 0, 0, 0, 3), 255, 190))
            events.append((t, 0, m.heartbeat_encode(30, 8, 0, 0, 0, 3), 1, 100))
            events.append((t, 0, m.heartbeat_encode(18, 8, 0, 0, 0, 3), 1, 194))
    for i, s in enumerate(flight.positions):
        slot = t_first + i * flight.period_ms
        events.append((slot, 3, m.local_position_ned_encode(s.t_ms, *s.pos, *s.vel), 1, 1))
        if other_sources:
            off = [c + 50.0 for c in s.pos]
            events.append((slot, 4, m.local_position_ned_encode(s.t_ms, *off, *s.vel), 1, 194))
    if with_attitude:
        for t, q in flight.attitudes:
            events.append((t, 1, m.attitude_quaternion_encode(t, *q, 0.0, 0.0, 0.0), 1, 1))
    if with_thrust:
        for (t, thr), (_, q) in zip(flight.thrusts, flight.attitudes, strict=True):
            events.append((t, 2, m.attitude_target_encode(t, 7, list(q), 0.0, 0.0, 0.0, thr), 1, 1))
    for t, msg in flight.extra:
        events.append((t, 5, msg, 1, 1))
    events.sort(key=lambda e: (e[0], e[1]))
    for t, _, msg, sysid, compid in events:
        w.add(msg, host_t0_us + (t - t_first) * 1000, sysid, compid)
    return bytes(w.buf)


def mutate_positions(flight: Flight, fn: Callable[[list[Pos]], list[Pos]]) -> Flight:
    return Flight(
        fn(list(flight.positions)),
        flight.attitudes,
        flight.thrusts,
        flight.sigma,
        flight.period_ms,
        flight.extra,
    )


# ---- tests of the helpers themselves -----------------------------------------------------------


def test_synthetic_tlog_parses_with_mavutil(tmp_path) -> None:
    from pymavlink import mavutil

    flight = simulate(duration_s=3.0)
    path = tmp_path / "s.tlog"
    path.write_bytes(write_flight(flight))
    conn = mavutil.mavlink_connection(str(path))
    types: dict[str, int] = {}
    while (msg := conn.recv_msg()) is not None:
        types[msg.get_type()] = types.get(msg.get_type(), 0) + 1
    assert types["LOCAL_POSITION_NED"] == len(flight.positions) == 151
    assert types["ATTITUDE_TARGET"] == types["ATTITUDE_QUATERNION"] == 151
    assert "BAD_DATA" not in types


def test_synthetic_plant_attitude_points_thrust_along_body_minus_z() -> None:
    # independent check of the helper's quaternion: rotate body -z by q and compare with d
    d = (0.3, -0.2, -math.sqrt(1 - 0.13))
    w, x, y, z = _quat_from_thrust_dir(d)
    bz = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))  # R(q) e_z
    assert all(abs(-bz[i] - d[i]) < 1e-12 for i in range(3))
