"""Link layer: connection strings, robust bounded parsing (R1), the setpoint guard (R3), and a
loopback exchange with a pymavlink peer (heartbeat, identification, params, commands)."""

from __future__ import annotations

import asyncio
import math
import os
import random
import socket

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from eso_offboard.clock import run_simulated  # noqa: E402
from eso_offboard.link.codec import MAX_RX_BUFFER_BYTES, Codec  # noqa: E402
from eso_offboard.link.endpoint import Endpoint, parse_endpoint  # noqa: E402
from eso_offboard.link.guard import SetpointGuard, tilt_rad  # noqa: E402
from eso_offboard.link.mavlink import COUNTED_ONLY, VehicleLink  # noqa: E402


def test_endpoints_parse_as_mavsdk_writes_them() -> None:
    assert parse_endpoint("udpin://0.0.0.0:14540") == Endpoint("udpin", "0.0.0.0", 14540)
    assert parse_endpoint("udpout://10.0.0.2:14550") == Endpoint("udpout", "10.0.0.2", 14550)
    assert parse_endpoint("tcpout://127.0.0.1:5760") == Endpoint("tcpout", "127.0.0.1", 5760)
    assert parse_endpoint("serial:///dev/ttyAMA0:921600") == Endpoint(
        "serial", device="/dev/ttyAMA0", baud=921600
    )
    for bad, why in [
        ("udp://x:1", "unknown scheme"),
        ("udpin:/x", "expected SCHEME"),
        ("udpout://h:0", "non-zero"),
        ("tcpin://h:99999", "outside"),
        ("serial:///dev/x:fast", "not an integer"),
    ]:
        with pytest.raises(ValueError, match=why):
            parse_endpoint(bad)


def _frame(seq: int) -> bytes:
    m = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    m.seq = seq % 256
    return m.local_position_ned_encode(seq, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3).pack(m)


def test_r1_random_bytes_and_mutated_frames_never_raise_and_stay_bounded() -> None:
    """The whole receive path (fast position path, pymavlink's parser, dispatch) on seeded random
    bytes and mutated frames: 60 s under CI (docs/quality.md R1), 20 000 datagrams otherwise. The
    link stamps arrivals with the running loop's clock: fed on a simulated-time loop; the stall
    bound is this process's own processing time (``time.monotonic``)."""
    run_simulated(_r1())


async def _r1() -> None:
    import time

    rng = random.Random(1)
    link = VehicleLink("udpin://127.0.0.1:0", guard=SetpointGuard(), identify_window_s=0.0)
    samples: list[object] = []
    link.on_position = lambda s, t: samples.append(s)
    hb = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    vehicle = ("udp", "127.0.0.1", 14580)
    link._on_bytes(hb.heartbeat_encode(2, 12, 0, 0, 0).pack(hb), vehicle)  # identify the vehicle
    assert link.target_system == 1 and link.vehicle_source == vehicle
    budget_s = 60.0 if os.environ.get("CI") else None
    t_end = time.monotonic() + (budget_s or 0.0)
    good = sent_good = i = 0
    worst_s = 0.0
    while (time.monotonic() < t_end) if budget_s else i < 20000:
        i += 1
        kind = rng.random()
        if kind < 0.4:
            data = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
        else:
            data = bytearray(_frame(i))
            if kind < 0.8:  # mutate a few bytes (header, length, payload, crc)
                for _ in range(rng.randint(1, 3)):
                    data[rng.randrange(len(data))] = rng.getrandbits(8)
            else:
                sent_good += 1
            data = bytes(data)
        n = len(samples)
        t0 = time.monotonic()
        link._on_bytes(data, vehicle)
        worst_s = max(worst_s, time.monotonic() - t0)
        good += len(samples) - n
        assert link.parser(vehicle).mav.buf_len() <= MAX_RX_BUFFER_BYTES
    assert link.parser(vehicle).bad_frames > 1000 and link.stats.bad_frames > 1000
    assert good >= 0.5 * sent_good  # garbage before a frame can swallow it, but most survive
    assert worst_s < 0.5  # no stall: every datagram is handled at once, whatever it holds


def test_guard_blocks_non_finite_and_out_of_limit_setpoints() -> None:
    g = SetpointGuard(thrust_min=0.05, thrust_max=1.0, max_tilt_rad=math.radians(35))
    assert g.check((1.0, 0.0, 0.0, 0.0), 0.5) == ((1.0, 0.0, 0.0, 0.0), 0.5)
    assert g.check((math.nan, 0.0, 0.0, 0.0), 0.5) is None
    assert g.check((1.0, 0.0, 0.0, 0.0), math.inf) is None
    assert g.check((0.9, 0.0, 0.0, 0.0), 0.5) is None  # not a unit quaternion
    tilted = (math.cos(math.radians(20)), math.sin(math.radians(20)), 0.0, 0.0)  # 40 deg roll
    assert g.check(tilted, 0.5) is None
    assert g.check((1.0, 0.0, 0.0, 0.0), 1.5) is None
    assert g.check((1.0, 0.0, 0.0, 0.0), 1.0005)[1] == 1.0  # rounding is clamped
    assert g.rejected == 5


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=5, max_size=5))
def test_r3_nothing_that_passes_the_guard_is_invalid(v: list[float]) -> None:
    g = SetpointGuard(thrust_min=0.05, thrust_max=1.0, max_tilt_rad=math.radians(35))
    out = g.check(tuple(v[:4]), v[4])  # type: ignore[arg-type]
    if out is not None:
        q, thr = out
        assert all(math.isfinite(x) for x in (*q, thr))
        assert abs(math.sqrt(sum(x * x for x in q)) - 1.0) < 1e-6
        assert 0.05 <= thr <= 1.0 and tilt_rad(q) <= math.radians(35.5)


def _udp_peer() -> tuple[socket.socket, int]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    return s, s.getsockname()[1]


def test_loopback_identifies_vehicle_reads_params_and_guards_setpoints() -> None:
    async def go() -> None:
        peer, port = _udp_peer()
        ap = mav2.MAVLink(None, srcSystem=7, srcComponent=1)
        parser = mav2.MAVLink(None)
        parser.robust_parsing = True
        link = VehicleLink(f"udpout://127.0.0.1:{port}", guard=SetpointGuard())
        await link.open()
        loop = asyncio.get_running_loop()

        def vehicle() -> list:
            got = []
            data, addr = peer.recvfrom(2048)  # our heartbeat first
            got += parser.parse_buffer(data) or []
            peer.sendto(ap.heartbeat_encode(2, 12, 157, 6 << 16, 4).pack(ap), addr)
            while True:
                try:
                    data, addr = peer.recvfrom(2048)
                except TimeoutError:
                    return got
                for m in parser.parse_buffer(data) or []:
                    got.append(m)
                    if m.get_type() == "PARAM_REQUEST_READ":
                        pv = ap.param_value_encode(m.param_id.encode(), 1.0, 9, 1, 0)
                        peer.sendto(pv.pack(ap), addr)
                    if m.get_type() == "COMMAND_LONG":
                        ack = ap.command_ack_encode(
                            m.command, 0, 0, 0, m.get_srcSystem(), m.get_srcComponent()
                        )
                        peer.sendto(ack.pack(ap), addr)

        fut = loop.run_in_executor(None, vehicle)
        assert await link.wait_vehicle(2.0) and link.target_system == 7 and link.autopilot == 12
        assert await link.read_param("COM_OF_LOSS_T") == 1.0
        assert (await link.requests.command(176, (1.0, 6.0, 0.0))).accepted
        assert link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        assert not link.send_attitude_target((1.0, 0.0, 0.0, 0.0), math.nan)
        link.close()
        got = await fut
        peer.close()
        hb = [m for m in got if m.get_type() == "HEARTBEAT"]
        assert hb and hb[0].type == mav2.MAV_TYPE_ONBOARD_CONTROLLER and hb[0].get_srcComponent() == 191
        sat = [m for m in got if m.get_type() == "SET_ATTITUDE_TARGET"]
        assert len(sat) == 1 and sat[0].target_system == 7 and sat[0].thrust == 0.5

    asyncio.run(go())


@given(
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.floats(-1e4, 1e4, allow_nan=False, width=32)] * 11),
    st.integers(1, 255),
)
def test_fast_paths_decode_what_pymavlink_decodes(t_ms, v, sysid):
    tx = mav2.MAVLink(None, srcSystem=sysid, srcComponent=1)
    codec = Codec(1, 191, lambda b: None)
    lpn = tx.local_position_ned_encode(t_ms, *v[:6]).pack(tx)
    (msg,) = codec.feed(lpn)
    assert codec.fast_frame(lpn) == (32, (msg.time_boot_ms, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
    assert lpn[5] == sysid
    aq = tx.attitude_quaternion_encode(t_ms, *v[:7], list(v[7:11])).pack(tx)
    (msg,) = codec.feed(aq)
    fields = (msg.time_boot_ms, msg.q1, msg.q2, msg.q3, msg.q4, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    assert codec.fast_frame(aq) == (31, (*fields, *msg.repr_offset_q))
    # a message the link only counts is checked, not decoded
    att = tx.attitude_encode(t_ms, *v[:6]).pack(tx)
    assert codec.fast_frame(att, COUNTED_ONLY) == (30, None) and codec.fast_frame(att) is None
    # anything else takes pymavlink's path: a bad CRC, two frames, another message, a MAVLink 1 frame
    for frame in (lpn, aq, att):
        bad = frame[:-1] + bytes([frame[-1] ^ 1])
        assert codec.fast_frame(bad, COUNTED_ONLY) is None and codec.fast_frame(frame + frame) is None
    assert codec.fast_frame(tx.heartbeat_encode(2, 12, 0, 0, 0).pack(tx), COUNTED_ONLY) is None
    assert codec.fast_frame(tx.local_position_ned_encode(t_ms, *v[:6]).pack(tx, force_mavlink1=True)) is None


def test_landed_state_origin_and_home_come_from_the_pinned_vehicle_only() -> None:
    run_simulated(_landed_state_origin_and_home())


async def _landed_state_origin_and_home() -> None:
    link = VehicleLink("udpin://127.0.0.1:0", guard=SetpointGuard(), identify_window_s=0.0)
    vehicle, other = ("udp", "127.0.0.1", 14580), ("udp", "127.0.0.1", 14999)
    ours = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    link._on_bytes(ours.heartbeat_encode(2, 3, 0, 0, 0).pack(ours), vehicle)
    assert link.vehicle_source == vehicle
    for source in (vehicle, other):  # then a second source with the vehicle's ids: ignored
        lat = 473977420 if source == vehicle else 10
        link._on_bytes(ours.gps_global_origin_encode(lat, 85455940, 488000).pack(ours), source)
        link._on_bytes(ours.extended_sys_state_encode(0, 2 if source == vehicle else 1).pack(ours), source)
        home = ours.home_position_encode(lat, 85455940, 490000, 1.0, 2.0, -2.0, [1, 0, 0, 0], 0, 0, 0)
        link._on_bytes(home.pack(ours), source)
    assert link.gps_origin == pytest.approx((47.397742, 8.545594, 488.0))
    assert link.home_position == pytest.approx((47.397742, 8.545594, 490.0, 1.0, 2.0, -2.0))
    assert link.landed_state == 2
    link._on_bytes(ours.gps_global_origin_encode(0, 0, 0).pack(ours), vehicle)  # no fix: not an origin
    link._on_bytes(ours.gps_global_origin_encode(95 * 10**7, 0, 0).pack(ours), vehicle)
    assert link.gps_origin == pytest.approx((47.397742, 8.545594, 488.0))


@given(
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.floats(-1e4, 1e4, allow_nan=False, width=32)] * 12),
    st.integers(0, 255),
    st.integers(0, 255),
)
def test_the_setpoints_are_framed_as_pymavlink_frames_them(t_ms, v, mask, seq) -> None:
    """SET_ATTITUDE_TARGET and SET_POSITION_TARGET_LOCAL_NED framed by the codec itself are the bytes
    of pymavlink's encode().pack(), sequence number included."""
    out: list[bytes] = []
    codec = Codec(1, 191, out.append)
    ref = mav2.MAVLink(None, srcSystem=1, srcComponent=191)
    codec.mav.seq = ref.seq = seq
    codec.send_attitude_target(t_ms, (7, 1), mask, v[:4], v[4])
    assert out.pop() == ref.set_attitude_target_encode(t_ms, 7, 1, mask, list(v[:4]), 0, 0, 0, v[4]).pack(ref)
    ref.seq = codec.mav.seq
    codec.send_position_target(t_ms, (7, 1), 1, mask, v[:11])
    assert out.pop() == ref.set_position_target_local_ned_encode(t_ms, 7, 1, 1, mask, *v[:11]).pack(ref)
    assert codec.mav.seq == (seq + 2) % 256
