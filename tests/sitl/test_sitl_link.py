"""The mock's transport: learned peers are bounded and expire (in simulated time: the mock and the
client step together on one event loop)."""

from __future__ import annotations

import socket

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import eso_offboard_sitl.link as link_mod
from eso_offboard_sitl import MockVehicle, mavserver
from eso_offboard_sitl.client import MiniClient

BURST = 50  # datagrams sent between two steps of the loop: the mock reads them in one wake

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def test_one_shot_peers_are_bounded_and_expire(monkeypatch, sim_loop) -> None:
    monkeypatch.setattr(link_mod, "PEER_IDLE_S", 1.0)
    hb = mavlink.MAVLink(None, srcSystem=200, srcComponent=1).heartbeat_encode(6, 8, 0, 0, 0)
    frame = hb.pack(mavlink.MAVLink(None, srcSystem=200, srcComponent=1))
    with MiniClient(loop=sim_loop) as cli:
        mv = MockVehicle("px4", targets=[cli.address], profile="ideal").start(sim_loop)
        try:
            cli.wait_for("HEARTBEAT")
            for k in range(500):  # one datagram each from distinct source ports
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("127.0.0.1", 0))
                s.sendto(frame, mv.address)
                s.close()
                if k % BURST == BURST - 1:
                    cli.pump(0.0)  # the mock drains its socket (a burst fits in its buffer)
            deadline = cli.now() + 5.0
            while mv.server.stats["rx_msgs"] < 500 and cli.now() < deadline:
                cli.pump(0.05)
            # every one was heard: in lockstep the mock reads each burst before the next is sent,
            # so none overflows its socket buffer (on the wall clock loopback dropped a few)
            assert mv.server.stats["rx_msgs"] >= 500
            assert len(mv.link.learned) <= link_mod.MAX_PEERS
            assert len(mv.server._parsers) <= mavserver.MAX_PARSERS
            assert mv.link.peers[0] == cli.address  # the configured target stays first
            cli.pump(1.6)
            assert len(mv.link.learned) == 0 and len(mv.server._parsers) == 0
            assert cli.wait_for("HEARTBEAT", 2.0) is not None  # the target is still served
        finally:
            mv.stop()
        assert mv.error is None


@given(
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.floats(-1e4, 1e4, allow_nan=False, width=32)] * 11),
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 255),
)
def test_the_setpoint_fast_path_decodes_what_pymavlink_decodes(t_ms, v, ts, tc, mask) -> None:
    """The server's path for SET_ATTITUDE_TARGET and SET_POSITION_TARGET_LOCAL_NED against
    pymavlink's parser; anything else (a bad CRC, two frames, another message, MAVLink 1, a signed
    frame, a partial frame buffered) is left to pymavlink."""
    server = mavserver.MavServer(MockVehicle("px4"), lambda frame: None)
    tx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    att = tx.set_attitude_target_encode(t_ms, ts, tc, mask, list(v[:4]), *v[4:8]).pack(tx)
    pos = tx.set_position_target_local_ned_encode(t_ms, ts, tc, 1, mask, *v).pack(tx)
    parser = mavlink.MAVLink(None)
    (msg,) = mavlink.MAVLink(None).parse_buffer(att)
    assert server._setpoint(att, parser) == (82, (
        msg.time_boot_ms, *msg.q, msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate, msg.thrust,
        msg.target_system, msg.target_component, msg.type_mask))  # fmt: skip
    (msg,) = mavlink.MAVLink(None).parse_buffer(pos)
    names = ("time_boot_ms", *mavserver._SPT_VALUES, "yaw_rate", "type_mask", "target_system",
             "target_component", "coordinate_frame")  # fmt: skip
    assert server._setpoint(pos, parser) == (84, tuple(getattr(msg, k) for k in names))
    for frame in (att, pos):
        bad = frame[:-1] + bytes([frame[-1] ^ 1])
        assert server._setpoint(bad, parser) is None
        assert server._setpoint(frame + frame, parser) is None
    assert server._setpoint(tx.heartbeat_encode(6, 8, 0, 0, 0).pack(tx), parser) is None
    v1 = tx.set_attitude_target_encode(t_ms, ts, tc, mask, list(v[:4]), *v[4:8]).pack(tx, force_mavlink1=True)
    assert server._setpoint(v1, parser) is None
    parser.parse_buffer(att[:5])  # a partial frame waits in the peer's parser
    assert server._setpoint(att, parser) is None
    server.signing_key = bytes(32)
    assert server._setpoint(att, mavlink.MAVLink(None)) is None


def test_what_the_mock_sends_is_what_pymavlink_packs(sim_loop) -> None:
    """Every frame of a short session (streams, acks, parameters, texts, TIMESYNC, mission) repacked
    by pymavlink from its decoded message gives the same bytes as the mock's own framing."""
    with MiniClient(loop=sim_loop) as cli:
        mv = MockVehicle("px4", targets=[cli.address], profile="ideal").start(sim_loop)
        frames: list[bytes] = []
        assert mv.link is not None
        mv.link.on_sent = frames.append
        try:
            cli.wait_for("LOCAL_POSITION_NED")
            cli.command(400, 1.0)
            cli.command(176, 1.0, 6.0)  # refused: a STATUSTEXT follows the ack
            cli.send(cli.mav.param_request_list_encode(1, 1))
            cli.send(cli.mav.timesync_encode(0, 123))
            cli.send(cli.mav.mission_request_list_encode(1, 1, 0))
            cli.command(512, 148.0)  # AUTOPILOT_VERSION
            cli.pump(1.0)
        finally:
            mv.stop()
    ref = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    kinds = set()
    for frame in frames:
        (msg,) = mavlink.MAVLink(None).parse_buffer(frame)
        ref.seq = frame[4]
        assert msg.pack(ref) == frame, msg.get_type()
        kinds.add(msg.get_type())
    assert {"HEARTBEAT", "STATUSTEXT", "PARAM_VALUE", "TIMESYNC", "COMMAND_ACK", "AUTOPILOT_VERSION"} <= kinds
