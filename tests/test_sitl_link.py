"""The mock's transport: learned peers are bounded and expire (in simulated time: the mock and the
client step together on one event loop)."""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import ardupilotmega as mavlink

import eso_offboard_sitl.link as link_mod
from eso_offboard_sitl import MockVehicle, mavserver
from eso_offboard_sitl.client import MiniClient

BURST = 50  # datagrams sent between two steps of the loop: the mock reads them in one wake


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
