"""The mock's MAVLink 2 signing (docs/quality.md R17): SETUP_SIGNING provisions the key as MAVProxy's
``signing setup`` does; then the mock signs everything and drops what its personality would drop
(PX4: MAV_SIGN_CFG, RADIO_STATUS always let through; ArduPilot: only RADIO_STATUS / RADIO).

In simulated time: the mock and the clients step together on one event loop. The signing
timestamps are the protocol's calendar stamps (10 us since 2015, from the wall clock as MAVProxy
takes them); nothing waits on them, and the mock only compares them with each other."""

from __future__ import annotations

import hashlib
import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from eso_offboard_sitl import MockVehicle  # noqa: E402
from eso_offboard_sitl.client import MiniClient  # noqa: E402

KEY = hashlib.sha256(b"mock signing").digest()
SIGNING_EPOCH_UNIX_S = 1420070400

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def signed(cli: MiniClient, key: bytes | None) -> MiniClient:
    """Sign what ``cli`` sends and accept only frames signed with ``key`` (None: plain)."""
    import time

    s = cli.mav.signing
    s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = key, key is not None, None
    s.timestamp = max(s.timestamp, int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000))
    s.stream_timestamps.clear()
    return cli


def obeyed(sender: MiniClient, listener: MiniClient) -> bool:
    """Does the mock answer ``sender``'s command? (the ACK, addressed to it, as ``listener``
    hears it: the mock sends to every target)"""
    sender.send(sender.mav.command_long_encode(1, 1, 520, 0, 1, 0, 0, 0, 0, 0, 0))
    sysid = sender.mav.srcSystem
    try:
        listener.wait_for("COMMAND_ACK", 0.5, lambda m: m.command == 520 and m.target_system == sysid)
    except TimeoutError:
        return False
    return True


def provision(cli: MiniClient, key: bytes) -> None:
    import time

    ts = int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)
    cli.send(cli.mav.setup_signing_encode(1, 1, list(key), ts))


@pytest.mark.parametrize(
    ("autopilot", "params", "unsigned_obeyed"),
    [("px4", {"MAV_SIGN_CFG": 2.0}, False), ("px4", {"MAV_SIGN_CFG": 0.0}, True), ("ardupilot", {}, False)],
)
def test_mock_signing_per_personality(autopilot, params, unsigned_obeyed, sim_loop) -> None:  # type: ignore[no-untyped-def]
    cli, other = MiniClient(loop=sim_loop), MiniClient(sysid=254, loop=sim_loop)
    targets = [cli.address, other.address]
    mv = MockVehicle(autopilot, targets=targets, disturbance="none", params=params).start(sim_loop)
    try:
        cli.wait_for("HEARTBEAT")
        other.wait_for("HEARTBEAT")
        assert cli.command(400, 1.0).result is not None  # plain, before any key
        provision(cli, KEY)
        signed(cli, KEY)
        # everything the mock sends is now signed with the key: a parser that rejects the rest
        # still sees heartbeats and answers
        cli.wait_for("HEARTBEAT", 2.0)
        assert cli.command(520, 1.0).result == 0
        assert mv.server is not None and mv.server.signing_key == KEY
        # unsigned, or signed with another key: obeyed only where the personality allows it
        signed(other, None)
        rejected0 = mv.server.stats["rx_rejected_signature"]
        assert obeyed(other, cli) == unsigned_obeyed
        signed(other, hashlib.sha256(b"wrong").digest())
        assert obeyed(other, cli) == unsigned_obeyed  # a bad signature counts as unsigned
        assert mv.server.stats["rx_rejected_signature"] == rejected0 + (0 if unsigned_obeyed else 2)
        # RADIO_STATUS is always let through unsigned (both autopilots' accept lists)
        signed(other, None)
        n = mv.server.stats["rx_msgs"]
        other.send(other.mav.radio_status_encode(200, 190, 50, 40, 30, 0, 0))
        cli.pump(0.2)
        assert mv.server.stats["rx_msgs"] > n
        # an all-zero key and timestamp, signed, turns signing off
        cli.send(cli.mav.setup_signing_encode(1, 1, [0] * 32, 0))
        cli.pump(0.2)
        assert mv.server.signing_key is None
        signed(cli, None)
        assert obeyed(other, cli)
    finally:
        mv.stop()
    cli.close()
    other.close()
    assert mv.error is None


def test_mock_parses_signed_frames_of_the_mavlink_reference(sim_loop) -> None:
    """A frame signed by pymavlink's reference implementation with MAVProxy's passphrase key is
    accepted by the mock (the key convention is MAVProxy's: sha256 of the passphrase)."""
    key = hashlib.sha256(b"passphrase").digest()
    cli = MiniClient(loop=sim_loop)
    mv = MockVehicle("ardupilot", targets=[cli.address], disturbance="none").start(sim_loop)
    try:
        cli.wait_for("HEARTBEAT")
        provision(cli, key)
        signed(cli, key)
        hb = cli.wait_for("HEARTBEAT", 2.0)
        assert hb._signed
        assert cli.command(mav2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0).result == 0
    finally:
        mv.stop()
    cli.close()
    assert mv.error is None
