"""The mock's transport: learned peers are bounded and expire."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

import eso_offboard_sitl.link as link_mod
from eso_offboard_sitl import MockVehicle, mavserver
from eso_offboard_sitl.client import MiniClient


def test_one_shot_peers_are_bounded_and_expire(monkeypatch) -> None:
    monkeypatch.setattr(link_mod, "PEER_IDLE_S", 1.0)
    hb = mavlink.MAVLink(None, srcSystem=200, srcComponent=1).heartbeat_encode(6, 8, 0, 0, 0)
    frame = hb.pack(mavlink.MAVLink(None, srcSystem=200, srcComponent=1))
    with MiniClient() as cli, MockVehicle("px4", targets=[cli.address], profile="ideal") as mv:
        cli.wait_for("HEARTBEAT")
        for _ in range(500):  # one datagram each from distinct source ports
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.sendto(frame, mv.address)
            s.close()
        deadline = time.monotonic() + 5.0
        while mv.server.stats["rx_msgs"] < 500 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert mv.server.stats["rx_msgs"] >= 450  # they were heard (loopback may drop a few)
        assert len(mv.link.learned) <= link_mod.MAX_PEERS
        assert len(mv.server._parsers) <= mavserver.MAX_PARSERS
        assert mv.link.peers[0] == cli.address  # the configured target stays first
        cli.pump(1.6)
        assert len(mv.link.learned) == 0 and len(mv.server._parsers) == 0
        assert cli.wait_for("HEARTBEAT", 2.0) is not None  # the target is still served
        assert mv.error is None
