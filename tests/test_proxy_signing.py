"""``eso-offboard proxy`` with MAVLink 2 signing, over real UDP on 127.0.0.1.

The vehicle is the mock PX4 with signing required (``MAV_SIGN_CFG`` 2), provisioned with
SETUP_SIGNING as MAVProxy's ``signing setup`` does; it checks every frame with pymavlink's
signature check (the key, a per-stream timestamp that must rise, the 6-byte SHA-256) and drops
what fails. The planner is plain pymavlink without the key. Through the proxy it arms (unsigned),
takes off (signed with a key of its own, which the vehicle does not know) and engages; the ESO
flies its target while an unsigned injector talks to both the vehicle and the proxy's vehicle
port. Every frame the mock dropped is the injector's: none of the proxy's or the planner's.
"""

from __future__ import annotations

import asyncio
import math
import os
import socket
import time
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from eso_offboard.cli import main  # noqa: E402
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
from eso_offboard.proxy.mockflight import free_udp_port  # noqa: E402
from eso_offboard.proxy.server import Proxy  # noqa: E402
from eso_offboard.runner.assemble import build_link  # noqa: E402
from eso_offboard_sitl import MockVehicle  # noqa: E402

KEY = passphrase_to_key("eso-offboard proxy test key")
PLANNER_KEY = passphrase_to_key("the planner's own key")
SERVE_KEY = passphrase_to_key("planner side key")
TARGET = (1.0, 0.0, -2.5)
OFFBOARD = 6 << 16
V1_DROP = "a MAVLink 1 frame cannot be signed"


def signed_mock(port: int) -> MockVehicle:
    """The mock PX4 sending to ``port``, requiring signing with KEY (provisioned unsigned, as the
    first SETUP_SIGNING is)."""
    mock = MockVehicle("px4", targets=[("127.0.0.1", port)], disturbance="none", params={"MAV_SIGN_CFG": 2.0})
    mock.start()
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = gcs.setup_signing_encode(1, 1, list(KEY), signing_timestamp())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(msg.pack(gcs), mock.address)
    deadline = time.monotonic() + 2.0
    while (mock.server is None or mock.server.signing_key != KEY) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert mock.server is not None and mock.server.signing_key == KEY
    return mock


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
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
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
    mock = signed_mock(vehicle_port)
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
        t_end = time.monotonic() + 5.0
        while time.monotonic() < t_end:
            planner.send(sp)
            planner.pump()
            s = mock.snapshot()
            if t_end - time.monotonic() < 1.5:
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
        await asyncio.to_thread(mock.stop)
    return out


def test_a_planner_flies_through_a_signing_proxy_and_an_unsigned_injector_changes_nothing() -> None:
    r = asyncio.run(signed_flight())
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


def test_with_a_wrong_vehicle_key_the_proxy_gets_no_vehicle(capsys) -> None:  # type: ignore[no-untyped-def]
    port = free_udp_port()
    mock = signed_mock(port)
    try:
        code = main(
            [
                "proxy",
                "--connect",
                f"udpin://127.0.0.1:{port}",
                "--serve",
                "udpout://127.0.0.1:9",
                "--signing-key",
                PLANNER_KEY.hex(),
                "--vehicle-timeout",
                "1.5",
                "--no-record",
            ]
        )
    finally:
        mock.stop()
    assert code == 2
    err = capsys.readouterr().err
    assert "unsigned or badly signed frames from the vehicle side" in err, err


async def keyless_link_to(port: int) -> tuple[bool, bool]:
    link = build_link(load_config("default"), f"udpin://127.0.0.1:{port}")
    await link.open()
    try:
        return await link.wait_vehicle(5.0), link.vehicle_signs
    finally:
        link.close()


def test_without_any_key_the_link_says_the_vehicle_signs() -> None:
    """Keyless, the vehicle's signed frames still parse (nobody checks them), but it ignores
    us: the link says why (the proxy and run print it)."""
    port = free_udp_port()
    mock = signed_mock(port)
    try:
        assert asyncio.run(keyless_link_to(port)) == (True, True)
    finally:
        mock.stop()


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
    relayed, good = asyncio.run(relayed_by_a_signed_link())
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
    link = PlannerLink(["udpin://127.0.0.1:0"], clock=time.monotonic, signing_key=SERVE_KEY)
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
            s.settimeout(1.0)
            mav = mav2.MAVLink(None, srcSystem=sysid, srcComponent=190)
            if key is not None:
                mav.signing.secret_key, mav.signing.sign_outgoing = key, True
                mav.signing.timestamp = signing_timestamp()
            s.sendto(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav), where)
            s.sendto(mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(mav), where)
            socks.append(s)
            await asyncio.sleep(0.05)
        loop = asyncio.get_running_loop()
        ack = await loop.run_in_executor(None, socks[2].recv, 300)
        vehicle = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        vehicle.seq = 42
        link.forward_to_planners(bytes(vehicle.heartbeat_encode(2, 12, 0, 0, 4).pack(vehicle)))
        fwd = await loop.run_in_executor(None, socks[2].recv, 300)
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
    r = asyncio.run(serve_signed())
    assert r["stats"].signature_rejects == 4  # the unsigned and the wrongly signed intruder
    assert r["stats"].mode_requests == 1  # only the signing planner's
    assert [mav2.MAVLink(None).parse_buffer(f)[0].get_srcSystem() for f in r["to_vehicle"]] == [245]
    assert r["rejects"] == 0  # what the planner got is signed with the planner-side key
    (ack,) = r["ack"]
    assert ack.get_type() == "COMMAND_ACK" and ack._signed and ack.target_system == 245
    (hb,) = r["fwd"]
    assert hb.get_type() == "HEARTBEAT" and hb._signed and hb.get_seq() == 42 and hb.get_srcSystem() == 1
