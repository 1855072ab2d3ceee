"""``eso-offboard proxy`` with MAVLink 2 signing, over real UDP on 127.0.0.1, in simulated time: the
mock, the proxy and the planners step together on one event loop
(:func:`eso_offboard.clock.run_simulated`); the signing timestamps are the wall clock's, as the
protocol has them.

The vehicle is the mock PX4 with signing required (``MAV_SIGN_CFG`` 2), provisioned with
SETUP_SIGNING as MAVProxy's ``signing setup`` does; it checks every frame with pymavlink's
signature check (the key, a per-stream timestamp that must rise, the 6-byte SHA-256) and drops
what fails. The planner is plain pymavlink without the key. Through the proxy it arms (unsigned),
takes off (signed with a key of its own, which the vehicle does not know) and engages; the ESO
flies its target while an unsigned injector talks to both the vehicle and the proxy's vehicle
port. Every frame the mock dropped is the injector's: none of the proxy's or the planner's.

With ``--serve-signing-key`` too, a pymavlink (mavutil) planner signing with the planner-side
key flies the same way end to end, while an unsigned planner's commands to the same proxy port,
from its own port and spoofing the signing planner's, are refused and counted.
"""

from __future__ import annotations

import asyncio
import math
import os
import socket
import time
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from benchmarks.planner_flight import fly_planner, free_udp_port  # noqa: E402
from proxy_helpers import proxy_argv  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from eso_offboard.cli import main  # noqa: E402
from eso_offboard.clock import now_s, run_simulated  # noqa: E402
from eso_offboard.commands.proxy import exposure_warnings  # noqa: E402
from eso_offboard.config import load_config  # noqa: E402
from eso_offboard.link.planner import PlannerLink  # noqa: E402
from eso_offboard.link.signing import (  # noqa: E402
    StrictMAVLink,
    enable_signing,
    passphrase_to_key,
    sign_frame,
    signing_timestamp,
)
from eso_offboard.proxy.server import Proxy  # noqa: E402
from eso_offboard.runner.assemble import build_link  # noqa: E402
from eso_offboard_sitl import MockVehicle  # noqa: E402

KEY = passphrase_to_key("eso-offboard proxy test key")
PLANNER_KEY = passphrase_to_key("the planner's own key")
SERVE_KEY = passphrase_to_key("planner side key")
TARGET = (1.0, 0.0, -2.5)
OFFBOARD = 6 << 16
V1_DROP = "a MAVLink 1 frame cannot be signed"
REQUIRE_SIGNING = {"MAV_SIGN_CFG": 2.0}  # the mock PX4 accepts no unsigned frame

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


async def signed_mock(port: int) -> MockVehicle:
    """The mock PX4 on the running loop, sending to ``port``, requiring signing with KEY."""
    mock = MockVehicle("px4", targets=[("127.0.0.1", port)], disturbance="none", params=REQUIRE_SIGNING)
    mock.start(asyncio.get_running_loop())
    try:
        await provision_signing(mock)
    except BaseException:
        mock.stop()
        raise
    return mock


def _send_key(mock: MockVehicle) -> None:
    """SETUP_SIGNING with KEY to the started mock, sent unsigned as the first one is."""
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = gcs.setup_signing_encode(1, 1, list(KEY), signing_timestamp())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(msg.pack(gcs), mock.address)


async def provision_signing(mock: MockVehicle) -> None:
    """Give the mock started on this loop KEY (at most 2 s for it to take effect)."""
    _send_key(mock)
    for _ in range(200):
        if mock.server is not None and mock.server.signing_key == KEY:
            break
        await asyncio.sleep(0.01)
    assert mock.server is not None and mock.server.signing_key == KEY


class Planner:
    """A ground-station script on plain pymavlink: no signing key, sysid 245."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.mav = mav2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.own_key = mav2.MAVLink(None, srcSystem=245, srcComponent=190)  # signs with PLANNER_KEY
        s = self.own_key.signing
        s.secret_key, s.sign_outgoing, s.timestamp = PLANNER_KEY, True, signing_timestamp()
        self.parser = mav2.MAVLink(None)
        self.peer: tuple[str, int] | None = None
        self.rx: list[Any] = []

    def send(self, msg: Any, mav: Any = None, **pack: Any) -> None:
        assert self.peer is not None
        mav = mav or self.mav
        mav.seq = self.mav.seq  # one sequence, whichever key signs
        self.sock.sendto(msg.pack(mav, **pack), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def pump(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except BlockingIOError:
                return
            self.peer = self.peer or addr
            self.rx.extend(m for m in self.parser.parse_buffer(data) or () if m.get_type() != "BAD_DATA")

    async def wait(self, what: str, timeout_s: float, **fields: Any) -> Any:
        deadline = now_s() + timeout_s
        while now_s() < deadline:
            self.pump()
            for i, m in enumerate(self.rx):
                if m.get_type() == what and all(getattr(m, k) == v for k, v in fields.items()):
                    del self.rx[: i + 1]
                    return m
            await asyncio.sleep(0.01)
        raise TimeoutError(f"no {what} {fields} within {timeout_s} s")

    def command(self, cmd: int, *params: float, mav: Any = None) -> None:
        p = (*params, *(0.0,) * (7 - len(params)))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p), mav)


async def inject(mock: MockVehicle, proxy_port: int, sent: list[int]) -> None:
    """Unsigned, every 50 ms: to the vehicle a POSCTL mode change and a forced disarm; to the
    proxy's vehicle port a POSCTL heartbeat and a position 5 m off, as system 1."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    fake = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    try:
        while True:
            for m in (
                gcs.command_long_encode(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0),
                gcs.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0),
            ):
                sock.sendto(m.pack(gcs), mock.address)
                sent[0] += 1
            sock.sendto(fake.heartbeat_encode(2, 12, 157, 3 << 16, 4).pack(fake), ("127.0.0.1", proxy_port))
            sock.sendto(
                fake.local_position_ned_encode(0, 5, 0, -2.5, 0, 0, 0).pack(fake), ("127.0.0.1", proxy_port)
            )
            sent[1] += 2
            await asyncio.sleep(0.05)
    finally:
        sock.close()


async def signed_flight() -> dict[str, Any]:
    vehicle_port, planner_port = free_udp_port(), free_udp_port()
    planner = Planner(planner_port)
    mock = await signed_mock(vehicle_port)
    cfg = load_config("default", {"runner.rate_hz": 100.0, "reference.timeout_s": 2.0})
    proxy = Proxy(
        cfg, f"udpin://127.0.0.1:{vehicle_port}", [f"udpout://127.0.0.1:{planner_port}"], signing_key=KEY
    )
    loop = asyncio.get_running_loop()
    run = loop.create_task(proxy.run())
    injected = [0, 0]
    tasks: list[asyncio.Task[Any]] = []
    out: dict[str, Any] = {"proxy": proxy, "mock": mock, "injected": injected}
    try:
        hb = await planner.wait("HEARTBEAT", 10.0)  # the vehicle's, through the proxy
        check = StrictMAVLink(None)  # the planner does not check; we do, with the vehicle's key
        enable_signing(check, KEY, sign_outgoing=False)
        out["heartbeat_signed"] = [m._signed for m in check.parse_buffer(hb.get_msgbuf()) or ()]
        planner.send(planner.mav.heartbeat_encode(6, 8, 0, 0, 4))
        tasks.append(loop.create_task(inject(mock, vehicle_port, injected)))
        planner.command(400, 1.0)  # arm, unsigned
        out["arm"] = (await planner.wait("COMMAND_ACK", 3.0, command=400)).result
        planner.command(22, mav=planner.own_key)  # take off, signed with the planner's own key
        out["takeoff"] = (await planner.wait("COMMAND_ACK", 3.0, command=22)).result
        v1 = planner.mav.command_long_encode(1, 1, 512, 0, 33, 0, 0, 0, 0, 0, 0)
        planner.send(v1, force_mavlink1=True)  # MAVLink 1: cannot be signed
        while mock.snapshot().pos_ned_m[2] > -2.2:
            await asyncio.sleep(0.05)
        x, y, z = TARGET
        sp = planner.mav.set_position_target_local_ned_encode(
            0, 1, 1, 1, 0b1111_1111_1000, x, y, z, *(0,) * 8
        )
        for _ in range(5):
            planner.send(sp)
            await asyncio.sleep(0.05)
        planner.command(176, 1.0, 6.0)  # OFFBOARD: the proxy engages the ESO controller
        out["engage"] = (await planner.wait("COMMAND_ACK", 8.0, command=176)).result
        errs: list[float] = []
        t_end = now_s() + 5.0
        while now_s() < t_end:
            planner.send(sp)
            planner.pump()
            s = mock.snapshot()
            if t_end - now_s() < 1.5:
                errs.append(math.dist(s.pos_ned_m, TARGET))
            await asyncio.sleep(0.05)
        snap = mock.snapshot()
        out.update(errs=errs, mode=snap.custom_mode, armed=snap.armed)
    finally:
        for t in tasks:
            t.cancel()
        proxy.request_stop("test over")
        out["code"] = await asyncio.wait_for(run, 5.0)
        planner.sock.close()
        mock.stop()
    return out


def test_a_planner_flies_through_a_signing_proxy_and_an_unsigned_injector_changes_nothing() -> None:
    r = run_simulated(signed_flight())
    proxy, mock = r["proxy"], r["mock"]
    assert r["heartbeat_signed"] == [True]  # the vehicle's frames reach the planner with its signature
    assert r["arm"] == 0  # an unsigned planner command, signed by the proxy: accepted
    assert r["takeoff"] == 0  # signed with another key: re-signed, accepted
    assert r["engage"] == 0
    assert r["mode"] == OFFBOARD and r["armed"]  # the injector's POSCTL and disarm were dropped
    assert r["errs"] and max(r["errs"]) < 0.3  # the ESO flies the planner's target
    assert proxy.targets_flown > 20
    assert proxy.planner.stats.dropped == {V1_DROP: 1}
    # every frame the vehicle refused is the injector's: the proxy's own and the forwarded ones
    # all passed its signature check
    assert mock.server.stats["rx_rejected_signature"] == r["injected"][0] > 20
    link = proxy.link.stats
    assert link.signature_rejects >= r["injected"][1] > 20  # dropped before they were decoded
    assert link.foreign_msgs == 0
    assert mock.error is None


@pytest.mark.wallclock  # the command line's own loop (run_realtime), the mock in its own thread
def test_with_a_wrong_vehicle_key_the_proxy_gets_no_vehicle(capsys) -> None:  # type: ignore[no-untyped-def]
    port = free_udp_port()
    mock = MockVehicle("px4", targets=[("127.0.0.1", port)], disturbance="none", params=REQUIRE_SIGNING)
    mock.start()
    try:
        _send_key(mock)
        for _ in range(200):
            if mock.server is not None and mock.server.signing_key == KEY:
                break
            time.sleep(0.01)
        code = main(proxy_argv(port, 1.5, "--signing-key", PLANNER_KEY.hex()))
    finally:
        mock.stop()
    assert code == 2
    err = capsys.readouterr().err
    assert "unsigned or badly signed frames from the vehicle side" in err, err


async def keyless_link_to_a_signed_mock() -> tuple[bool, bool]:
    port = free_udp_port()
    mock = await signed_mock(port)
    try:
        link = build_link(load_config("default"), f"udpin://127.0.0.1:{port}")
        await link.open()
        try:
            return await link.wait_vehicle(5.0), link.vehicle_signs
        finally:
            link.close()
    finally:
        mock.stop()


def test_without_any_key_the_link_says_the_vehicle_signs() -> None:
    """Keyless, the vehicle's signed frames still parse (nobody checks them), but it ignores
    us: the link says why (the proxy and run print it)."""
    assert run_simulated(keyless_link_to_a_signed_mock()) == (True, True)


async def relayed_by_a_signed_link() -> tuple[list[bytes], bytes]:
    link = build_link(load_config("default"), "udpin://127.0.0.1:0", signing_key=KEY, identify_window_s=0.05)
    relayed: list[bytes] = []
    link.on_raw = relayed.append
    await link.open()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    to = link.transport.local_address[:2]  # type: ignore[union-attr]
    vehicle, forger = (mav2.MAVLink(None, srcSystem=1, srcComponent=1) for _ in range(2))
    for mav, key in ((vehicle, KEY), (forger, PLANNER_KEY)):
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp = signing_timestamp()
    plain = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    try:
        while link.vehicle_source is None:
            sock.sendto(vehicle.heartbeat_encode(2, 12, 0, 0, 4).pack(vehicle), to)
            await asyncio.sleep(0.02)
        relayed.clear()
        good = bytes(vehicle.statustext_encode(6, b"genuine").pack(vehicle))
        mixed = (
            plain.statustext_encode(6, b"unsigned").pack(plain)
            + good
            + forger.statustext_encode(6, b"wrong key").pack(forger)
        )
        sock.sendto(mixed, to)  # from the pinned vehicle's own address and port
        await asyncio.sleep(0.1)
    finally:
        sock.close()
        link.close()
    return relayed, good


def test_a_signed_link_relays_only_the_vehicles_frames_whose_signature_held() -> None:
    relayed, good = run_simulated(relayed_by_a_signed_link())
    assert relayed == [good]


def test_the_network_warning_is_only_for_a_side_that_is_not_signed() -> None:
    net, lo = "udpin://0.0.0.0:14550", "udpout://127.0.0.1:14540"
    assert exposure_warnings(net, [lo], {"--signing-key"}) == []
    (w,) = exposure_warnings(net, [lo], {"--serve-signing-key"})
    assert w.startswith(f"--connect {net} ") and w.endswith("--signing-key")
    (w,) = exposure_warnings(lo, ["udpin://0.0.0.0:14541"], {"--signing-key"})
    assert w.startswith("--serve ") and w.endswith("--serve-signing-key")
    assert exposure_warnings(lo, ["udpin://0.0.0.0:14541"], {"--signing-key", "--serve-signing-key"}) == []


def test_a_bad_signing_key_is_refused_naming_the_flag(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["proxy", "--serve-signing-key", "abc", "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].count("--serve-signing-key") == 1 and "64 hex digits" in err[0]


def test_sign_frame_makes_pymavlinks_bytes_and_replaces_a_signature() -> None:
    msg_args = (1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    plain = mav2.MAVLink(None, srcSystem=245, srcComponent=190)
    plain.seq = 17
    frame = bytes(plain.command_long_encode(*msg_args).pack(plain))
    ref = mav2.MAVLink(None, srcSystem=245, srcComponent=190)
    ref.seq = 17
    ref.signing.secret_key, ref.signing.sign_outgoing, ref.signing.timestamp = KEY, True, 123456789
    expected = bytes(ref.command_long_encode(*msg_args).pack(ref))
    ours = mav2.MAVLinkSigning()
    ours.secret_key, ours.link_id, ours.timestamp = KEY, 0, 123456789
    assert sign_frame(frame, ours) == expected
    assert ours.timestamp == 123456790
    other = mav2.MAVLinkSigning()
    other.secret_key, other.link_id, other.timestamp = SERVE_KEY, 0, signing_timestamp()
    resigned = sign_frame(expected, other)
    check = StrictMAVLink(None)
    enable_signing(check, SERVE_KEY, sign_outgoing=False)
    (m,) = check.parse_buffer(resigned)
    assert m._signed and m.get_seq() == 17 and (m.get_srcSystem(), m.get_srcComponent()) == (245, 190)
    v1 = bytes(plain.command_long_encode(*msg_args).pack(plain, force_mavlink1=True))
    for bad, why in ((v1, "MAVLink 1"), (frame[:-1], "whole"), (frame[:7], "truncated")):
        try:
            sign_frame(bad, ours)
        except ValueError as err:
            assert why in str(err)
        else:
            raise AssertionError(f"signed {bad!r}")


async def serve_signed() -> dict[str, Any]:
    link = PlannerLink(["udpin://127.0.0.1:0"], signing_key=SERVE_KEY)
    to_vehicle: list[bytes] = []
    link.to_vehicle = to_vehicle.append
    link.on_set_mode = lambda req, reply: (reply(0), True)[1]
    await link.open()
    where = link.endpoints[0].transport.local_address  # type: ignore[union-attr]
    socks = []
    try:
        for sysid, key in ((250, None), (251, PLANNER_KEY), (245, SERVE_KEY)):  # intruders first
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)  # read on the loop (sock_recv)
            mav = mav2.MAVLink(None, srcSystem=sysid, srcComponent=190)
            if key is not None:
                mav.signing.secret_key, mav.signing.sign_outgoing = key, True
                mav.signing.timestamp = signing_timestamp()
            s.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), where)
            s.sendto(mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(mav), where)
            socks.append(s)
            await asyncio.sleep(0.05)
        loop = asyncio.get_running_loop()
        ack = await asyncio.wait_for(loop.sock_recv(socks[2], 300), 1.0)
        vehicle = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        vehicle.seq = 42
        link.forward_to_planners(bytes(vehicle.heartbeat_encode(2, 12, 0, 0, 4).pack(vehicle)))
        fwd = await asyncio.wait_for(loop.sock_recv(socks[2], 300), 1.0)
    finally:
        link.close()
        for s in socks:
            s.close()
    check = StrictMAVLink(None)
    enable_signing(check, SERVE_KEY, sign_outgoing=False)
    return {
        "to_vehicle": to_vehicle,
        "stats": link.stats,
        "ack": check.parse_buffer(ack),
        "fwd": check.parse_buffer(fwd),
        "rejects": check.signing.reject_count,
    }


def test_a_serve_signing_key_lets_only_signing_planners_in_and_signs_what_they_get() -> None:
    r = run_simulated(serve_signed())
    assert r["stats"].signature_rejects == 4  # the unsigned and the wrongly signed intruder
    assert r["stats"].mode_requests == 1  # only the signing planner's
    assert [mav2.MAVLink(None).parse_buffer(f)[0].get_srcSystem() for f in r["to_vehicle"]] == [245]
    assert r["rejects"] == 0  # what the planner got is signed with the planner-side key
    (ack,) = r["ack"]
    assert ack.get_type() == "COMMAND_ACK" and ack._signed and ack.target_system == 245
    (hb,) = r["fwd"]
    assert hb.get_type() == "HEARTBEAT" and hb._signed and hb.get_seq() == 42 and hb.get_srcSystem() == 1


SIGNED_TARGET = (1.5, -1.0, -3.0, 0.0)  # (n, e, d, yaw deg) the signing planner flies
SIGNED_HOLD_S = 5.0


class SigningPlanner:
    """A ground-station script on pymavlink's mavutil signing with SERVE_KEY (sysid 245): it
    accepts only frames signed with that key (an unsigned or badly signed one is BAD_DATA) and,
    once it has started, sends its heartbeat at 1 Hz while it waits (as a ground station)."""

    def __init__(self, url: str) -> None:
        port = int(url.rsplit(":", 1)[1])
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=245, source_component=190
        )
        self.conn.setup_signing(SERVE_KEY, sign_outgoing=True)
        self.bad: list[str] = []  # why a received frame was refused
        self.received: dict[str, int] = {}
        self.last_heartbeat_s: float | None = None

    def heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(6, 8, 0, 0, 4)
        self.last_heartbeat_s = now_s()

    def pump(self, what: str = "", **fields: Any) -> Any:
        """Read what has arrived; the first ``what`` with those fields, if any."""
        while (m := self.conn.recv_msg()) is not None:
            kind = m.get_type()
            if kind == "BAD_DATA":
                self.bad.append(str(m.reason))
                continue
            self.received[kind] = self.received.get(kind, 0) + 1
            if kind == what and all(getattr(m, k) == v for k, v in fields.items()):
                return m
        return None

    async def wait(self, what: str, timeout_s: float, **fields: Any) -> Any:
        deadline = now_s() + timeout_s
        while now_s() < deadline:
            if (m := self.pump(what, **fields)) is not None:
                return m
            if self.last_heartbeat_s is not None and now_s() - self.last_heartbeat_s > 1.0:
                self.heartbeat()
            await asyncio.sleep(0.01)
        raise TimeoutError(f"no {what} {fields} within {timeout_s} s")

    def command(self, cmd: int, *params: float) -> None:
        self.conn.mav.command_long_send(1, 1, cmd, 0, *params, *(0.0,) * (7 - len(params)))

    def target(self, n: float, e: float, d: float) -> None:
        self.conn.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b1111_1111_1000, n, e, d, *(0,) * 8)


def unsigned_frames() -> list[bytes]:
    """What an intruder without the key sends: a forced disarm, a POSCTL mode request and a
    target 5 m off, each once."""
    mav = mav2.MAVLink(None, srcSystem=245, srcComponent=190)
    return [
        bytes(m.pack(mav))
        for m in (
            mav.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0),
            mav.command_long_encode(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0),
            mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0b1111_1111_1000, 5, 5, -3, *(0,) * 8),
        )
    ]


async def signing_planner_flight() -> tuple[Any, dict[str, Any]]:
    """The signing planner through a proxy with ``--serve-signing-key`` (and ``--signing-key``
    in front of the mock PX4 requiring signing): arm, take off, engage, fly SIGNED_TARGET. An
    unsigned planner on its own port sends to the proxy's planner port before the signing
    planner is pinned and all along after; the same unsigned frames come from the pinned
    planner's own address and port as well (a spoofer of its source)."""
    out: dict[str, Any] = {"before_pin": 0, "same_source": 0, "other_source": 0, "acks": {}}

    async def script(url: str, on_target: Any) -> None:
        p = SigningPlanner(url)
        out["planner"] = p
        intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        intruder.bind(("127.0.0.1", 0))
        frames = unsigned_frames()

        async def intrude() -> None:
            while True:
                for f in frames:
                    intruder.sendto(f, proxy_at)
                    p.conn.port.sendto(f, proxy_at)
                    out["other_source"] += 1
                    out["same_source"] += 1
                await asyncio.sleep(0.05)

        try:
            await p.wait("HEARTBEAT", 10.0)  # the vehicle's, re-signed by the proxy
            (proxy_at,) = p.conn.clients  # the proxy's planner port, where the heartbeat came from
            for _ in range(5):  # before the signing planner has sent anything: nothing pins
                for f in frames:
                    intruder.sendto(f, proxy_at)
                    out["before_pin"] += 1
                await asyncio.sleep(0.02)
            p.heartbeat()  # the first signed frame: the signing planner is pinned
            task = asyncio.get_running_loop().create_task(intrude())
            try:
                p.command(400, 1.0)  # arm
                out["acks"]["arm"] = (await p.wait("COMMAND_ACK", 3.0, command=400)).result
                p.command(22)  # take off (MIS_TAKEOFF_ALT)
                out["acks"]["takeoff"] = (await p.wait("COMMAND_ACK", 3.0, command=22)).result
                while (await p.wait("LOCAL_POSITION_NED", 2.0)).z > -2.2:
                    pass
                n, e, d, _ = SIGNED_TARGET
                for _ in range(10):  # the target before OFFBOARD, as MAVSDK does (counted, not flown)
                    p.target(n, e, d)
                    await asyncio.sleep(0.05)
                p.command(176, 1.0, 6.0)  # OFFBOARD: the proxy engages the ESO controller
                out["acks"]["engage"] = (await p.wait("COMMAND_ACK", 8.0, command=176)).result
                on_target(0, SIGNED_TARGET)
                t_end = now_s() + SIGNED_HOLD_S
                while now_s() < t_end:
                    p.target(n, e, d)  # 20 Hz: the planner is never silent for REPIN_S
                    p.pump()
                    await asyncio.sleep(0.05)
                out["hold_end"] = now_s()
            finally:
                task.cancel()
        finally:
            intruder.close()
            p.conn.close()

    cfg = load_config("default", {"runner.rate_hz": 100.0})
    flight = await fly_planner(
        script,
        cfg,
        via_proxy=True,
        params=REQUIRE_SIGNING,
        prepare_mock=provision_signing,
        proxy_kw={"signing_key": KEY, "serve_signing_key": SERVE_KEY},
        hold_s=SIGNED_HOLD_S,
        window_s=1.5,
        timeout_s=40.0,
    )
    return flight, out


def test_a_signing_planner_flies_through_a_serve_signing_proxy_and_unsigned_ones_are_refused() -> None:
    f, r = run_simulated(signing_planner_flight())
    assert f.error is None, f.error
    proxy, mock = f.proxy, f.mock
    assert r["acks"] == {"arm": 0, "takeoff": 0, "engage": 0}
    (score,) = f.scores
    assert score.mean_err_m < 0.15 and score.max_err_m < 0.3, score  # the mock's true position
    on_target = [(c, m) for t, i, c, m in f.controls if i == 0 and t < r["hold_end"]]
    assert on_target and all(m == "OFFBOARD" for _, m in on_target)  # no disarm, no POSCTL
    assert [c for c, _ in on_target].count("attitude") / len(on_target) > 0.95  # the ESO's setpoints
    assert proxy.link.stats.setpoints_sent > 500 and proxy.targets_flown > 50
    stats = proxy.planner.stats
    # the intruder's frames: refused by their signature until a signed frame pinned the
    # endpoint, then as a second source; the spoofed ones from the pinned source by signature
    assert stats.signature_rejects == r["before_pin"] + r["same_source"] > 20
    assert stats.foreign == r["other_source"] > 20
    assert stats.mode_requests == 1  # only the signing planner's OFFBOARD
    assert stats.targets > 50 and not stats.dropped
    # the planner got only frames signed with the planner-side key, the vehicle's among them
    p = r["planner"]
    assert not p.bad and p.received["HEARTBEAT"] > 3 and p.conn.mav.signing.goodsig_count > 100
    # everything that reached the vehicle, the planner's re-signed commands included, held
    # the vehicle's key
    assert mock.server.stats["rx_rejected_signature"] == 0 and mock.server.signing_key == KEY
    assert mock.error is None


async def udpin_served_to_whom() -> dict[str, list[bytes]]:
    """A ``--serve udpin://`` endpoint with the planner-side key: an unsigned intruder sends
    first, then the vehicle's heartbeat is relayed; then a signing planner sends, and another."""
    link = PlannerLink(["udpin://127.0.0.1:0"], signing_key=SERVE_KEY)
    await link.open()
    where = link.endpoints[0].transport.local_address  # type: ignore[union-attr]
    vehicle = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    got: dict[str, list[bytes]] = {"intruder": [], "planner": []}
    socks = {}
    try:
        for who in got:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            socks[who] = s
        intruder = mav2.MAVLink(None, srcSystem=250, srcComponent=190)
        planner = mav2.MAVLink(None, srcSystem=245, srcComponent=190)
        planner.signing.secret_key, planner.signing.sign_outgoing = SERVE_KEY, True
        planner.signing.timestamp = signing_timestamp()
        for who, mav in (("intruder", intruder), ("planner", planner)):
            socks[who].sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), where)
            await asyncio.sleep(0.05)
            link.forward_to_planners(bytes(vehicle.heartbeat_encode(2, 12, 0, 0, 4).pack(vehicle)))
            await asyncio.sleep(0.05)
        for who, s in socks.items():
            while True:
                try:
                    got[who].append(s.recv(300))
                except BlockingIOError:
                    break
    finally:
        link.close()
        for s in socks.values():
            s.close()
    return got


def test_an_unsigned_sender_does_not_learn_a_signing_udpin_endpoints_replies() -> None:
    """Until a planner pins a udpin endpoint, replies go to the latest sender (as PX4 does);
    with the planner-side key only a sender whose signature held counts, else anyone could
    have the vehicle's telemetry before the planner connects."""
    got = run_simulated(udpin_served_to_whom())
    assert got["intruder"] == []
    assert len(got["planner"]) == 1  # the second heartbeat, after the planner's signed one
