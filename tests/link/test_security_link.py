"""docs/quality.md R14-R17 at the link: a real VehicleLink on 127.0.0.1, a fake vehicle socket and an
attacker socket (another UDP source address), crafted datagrams; what reaches the callbacks and
where our frames go. The attacks are the link-level rows of issue 10's table.

Each test runs in simulated time (:func:`eso_offboard.clock.run_simulated`): the sockets are real,
the waits (identification windows, timeouts, heartbeats) are the loop's clock."""

from __future__ import annotations

import asyncio
import hashlib
import math
import os
import random
import socket
from collections.abc import Callable
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from eso_offboard.clock import run_simulated  # noqa: E402
from eso_offboard.link.guard import SetpointGuard  # noqa: E402
from eso_offboard.link.mavlink import MAX_SOURCES, VehicleLink  # noqa: E402
from eso_offboard.link.signing import (  # noqa: E402
    enable_signing,
    parse_signing_key,
    passphrase_to_key,
)

OFFBOARD = 6 << 16
POSCTL = 3 << 16
KEY = passphrase_to_key("correct horse battery staple")


def link_at(url: str, **kw: Any) -> VehicleLink:
    return VehicleLink(url, guard=SetpointGuard(), **kw)


class Peer:
    """A UDP socket speaking MAVLink as ``system``/``component`` (a vehicle or an attacker)."""

    def __init__(self, system: int = 1, component: int = 1, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = mav2.MAVLink(None, srcSystem=system, srcComponent=component)
        self.rx = mav2.MAVLink(None)
        self.rx.robust_parsing = True
        if key is not None:
            enable_signing(self.mav, key, sign_outgoing=True)
            enable_signing(self.rx, key, sign_outgoing=False)
            self.rx.signing.allow_unsigned_callback = None
        self.got: list[Any] = []
        self.datagrams = 0

    def frame(self, msg: Any) -> bytes:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def send(self, to_port: int, msg: Any) -> None:
        self.sock.sendto(self.frame(msg), ("127.0.0.1", to_port))

    def raw(self, to_port: int, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", to_port))

    def drain(self) -> list[Any]:
        while True:
            try:
                data, _ = self.sock.recvfrom(4096)
            except BlockingIOError:
                return self.got
            self.datagrams += 1
            self.got += [m for m in self.rx.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]

    def types(self, name: str) -> list[Any]:
        return [m for m in self.drain() if m.get_type() == name]

    def heartbeat(self, custom_mode: int = OFFBOARD, autopilot: int = 12) -> Any:
        return self.mav.heartbeat_encode(2, autopilot, 157, custom_mode, 4)

    def close(self) -> None:
        self.sock.close()


async def settle(cond: Callable[[], bool] = lambda: False, timeout_s: float = 1.0) -> None:
    """Let the event loop receive what was sent (until ``cond`` or ``timeout_s``)."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while loop.time() < end and not cond():
        await asyncio.sleep(0.01)


class Rig:
    """A link on udpin://127.0.0.1:0 with the vehicle pinned, callbacks recorded."""

    def __init__(self, link: VehicleLink, vehicle: Peer, attacker: Peer) -> None:
        self.link, self.vehicle, self.attacker = link, vehicle, attacker
        self.positions: list[Any] = []
        self.attitudes: list[Any] = []
        self.heartbeats: list[Any] = []
        self.foreign: list[Any] = []
        link.on_position = lambda s, t: self.positions.append(s)
        link.on_attitude = lambda s, t: self.attitudes.append(s)
        link.on_heartbeat = lambda m, t: self.heartbeats.append(m)
        link.on_other_sender = lambda who, t: self.foreign.append((who, link.foreign_setpoint))

    @property
    def port(self) -> int:
        assert self.link.transport is not None and self.link.transport.local_address is not None
        return self.link.transport.local_address[1]


async def rig(key: bytes | None = None, attacker_key: bytes | None = None) -> Rig:
    vehicle, attacker = Peer(key=key), Peer(key=attacker_key)
    link = link_at("udpin://127.0.0.1:0", identify_window_s=0.2, signing_key=key)
    r = Rig(link, vehicle, attacker)
    await link.open()
    vehicle.send(r.port, vehicle.heartbeat())
    assert await link.wait_vehicle(2.0), link.identify_error
    assert link.vehicle_source == ("udp", "127.0.0.1", vehicle.port)
    return r


def close(r: Rig) -> None:
    r.link.close()
    r.vehicle.close()
    r.attacker.close()


def position(peer: Peer, t_ms: int, x: float = 0.0) -> Any:
    return peer.mav.local_position_ned_encode(t_ms, x, 0.0, -2.0, 0.0, 0.0, 0.0)


def test_r14_spoofed_ids_from_another_source_reach_nothing() -> None:
    """Positions, a heartbeat showing POSCTL, 30-degree attitude, all as system 1 component 1,
    from another port: none reaches a callback; the vehicle's own do; everything is counted."""

    async def go() -> None:
        r = await rig()
        v, a, port = r.vehicle, r.attacker, r.port
        s30 = math.sin(math.radians(15))
        for i in range(20):
            a.send(port, position(a, 10_300 + 20 * i, x=0.5 * i))
            a.send(port, a.heartbeat(POSCTL))
            c30 = math.cos(math.radians(15))
            a.send(port, a.mav.attitude_quaternion_encode(10_300 + 20 * i, c30, s30, 0, 0, 0, 0, 0))
            v.send(port, position(v, 10_000 + 20 * i))
            v.send(port, v.mav.attitude_quaternion_encode(10_000 + 20 * i, 1.0, 0, 0, 0, 0, 0, 0))
        v.send(port, v.heartbeat(OFFBOARD))
        await settle(lambda: len(r.positions) == 20 and len(r.heartbeats) == 1)
        assert [p.time_boot_ms for p in r.positions] == [10_000 + 20 * i for i in range(20)]
        assert all(p.pos_ned_m[0] == 0.0 for p in r.positions)
        assert all(q.q_wxyz == (1.0, 0.0, 0.0, 0.0) for q in r.attitudes) and len(r.attitudes) == 20
        assert [m.custom_mode for m in r.heartbeats] == [OFFBOARD]
        assert r.link.last_heartbeat is not None and r.link.last_heartbeat.custom_mode == OFFBOARD
        assert r.link.stats.foreign_msgs == 60
        assert r.link.stats.foreign_by_source[f"udp 127.0.0.1:{a.port}"] == 60
        close(r)

    run_simulated(go())


def test_r14_spoofed_ack_and_param_do_not_answer_for_the_vehicle() -> None:
    """A COMMAND_ACK DENIED and a PARAM_VALUE from another source, sent before the vehicle
    answers, are not taken as the vehicle's answers."""

    async def go() -> None:
        r = await rig()
        v, a, port = r.vehicle, r.attacker, r.port

        async def answer_late() -> None:
            await settle(lambda: bool(v.types("COMMAND_LONG")))
            a.send(port, a.mav.command_ack_encode(176, mav2.MAV_RESULT_DENIED, 0, 0, 1, 191))
            await asyncio.sleep(0.1)
            v.send(port, v.mav.command_ack_encode(176, mav2.MAV_RESULT_ACCEPTED, 0, 0, 1, 191))
            await settle(lambda: bool(v.types("PARAM_REQUEST_READ")))
            a.send(port, a.mav.param_value_encode(b"COM_OF_LOSS_T", 99.0, 9, 1, 0))
            await asyncio.sleep(0.1)
            v.send(port, v.mav.param_value_encode(b"COM_OF_LOSS_T", 1.0, 9, 1, 0))

        task = asyncio.get_running_loop().create_task(answer_late())
        assert (await r.link.requests.command(176, (1.0, 6.0), timeout_s=1.0, retries=1)).accepted
        assert await r.link.read_param("COM_OF_LOSS_T", timeout_s=1.0, retries=1) == 1.0
        await task
        close(r)

    run_simulated(go())


def test_r15_a_flood_from_another_port_gets_none_of_our_frames() -> None:
    """udpin used to reply to the latest sender: with a flooder sending valid frames, all
    setpoints, commands and the hand-back go to the pinned vehicle, none to the flooder."""

    async def go() -> None:
        r = await rig()
        v, a, port = r.vehicle, r.attacker, r.port
        for i in range(200):
            a.send(port, a.heartbeat())
            a.send(port, position(a, 10_000 + i))
            if i % 10 == 0:
                await asyncio.sleep(0.002)
                assert r.link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        r.link.requests.send_command(mav2.MAV_CMD_DO_SET_MODE, (1.0, 4.0, 3.0))  # a hand-back
        await settle(lambda: len(v.types("SET_ATTITUDE_TARGET")) == 20 and bool(v.types("COMMAND_LONG")))
        assert len(v.types("SET_ATTITUDE_TARGET")) == 20 and len(v.types("COMMAND_LONG")) == 1
        await settle(lambda: r.link.stats.foreign_msgs == 400)
        assert r.link.stats.foreign_msgs == 400
        assert a.drain() == [] and a.datagrams == 0
        close(r)

    run_simulated(go())


def test_r15_partial_frames_and_garbage_from_elsewhere_do_not_eat_the_vehicles_frames() -> None:
    """3-byte ``FD FF 00`` datagrams used to make the shared parser wait for 267 more bytes and
    swallow the vehicle's next frames; random garbage at 1000 datagrams/s left 1 heartbeat in
    10 s. Now every vehicle frame decodes."""

    async def go() -> None:
        r = await rig()
        v, a, port = r.vehicle, r.attacker, r.port
        rng = random.Random(10)
        n = 100
        for i in range(n):
            a.raw(port, b"\xfd\xff\x00")
            for _ in range(10):
                a.raw(port, bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 280))))
            v.send(port, position(v, 20_000 + 20 * i))
            if i % 10 == 0:
                v.send(port, v.heartbeat())
            # paced, so the kernel's socket buffer never drops a datagram (that is not the test)
            await settle(lambda k=i + 1: len(r.positions) == k, timeout_s=0.5)
        assert [p.time_boot_ms for p in r.positions] == [20_000 + 20 * i for i in range(n)]
        assert len(r.heartbeats) == n // 10
        close(r)

    run_simulated(go())


def test_r16_two_autopilots_at_start_are_refused_naming_both_unless_sysid_picks_one() -> None:
    async def identify(sysid: int | None, first_system: int) -> tuple[VehicleLink, Peer, Peer]:
        one, two = Peer(system=first_system), Peer(system=2)
        link = link_at("udpin://127.0.0.1:0", identify_window_s=0.3, sysid=sysid)
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        port = link.transport.local_address[1]
        one.send(port, one.heartbeat())  # the spoofer's heartbeat first
        await asyncio.sleep(0.1)
        two.send(port, two.heartbeat(autopilot=3))
        await link.wait_vehicle(2.0)
        return link, one, two

    async def go() -> None:
        link, one, two = await identify(None, 1)
        assert link.vehicle_source is None and link.target_system is None
        err = link.identify_error or ""
        assert f"system 1 component 1 (PX4) at udp 127.0.0.1:{one.port}" in err
        assert f"system 2 component 1 (ArduPilot) at udp 127.0.0.1:{two.port}" in err
        assert "--sysid" in err
        link.close()
        link, one, two = await identify(2, 1)
        assert link.identify_error is None
        assert link.target_system == 2 and link.vehicle_source == ("udp", "127.0.0.1", two.port)
        link.requests.send_command(400, (1.0,))
        await settle(lambda: bool(two.types("COMMAND_LONG")))
        assert two.types("COMMAND_LONG") and one.drain() == []
        one.close()
        two.close()
        link.close()
        # --sysid naming a system nobody is: not pinned, and the message says who was heard
        one = Peer(system=1)
        link = link_at("udpin://127.0.0.1:0", identify_window_s=0.1, sysid=5)
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        one.send(link.transport.local_address[1], one.heartbeat())
        assert not await link.wait_vehicle(0.5)
        assert "no autopilot with system id 5" in (link.identify_error or "")
        assert f"system 1 component 1 (PX4) at udp 127.0.0.1:{one.port}" in (link.identify_error or "")
        one.close()
        link.close()

    run_simulated(go())


def test_r16_spoofed_vehicle_ids_from_two_sources_are_refused_even_with_sysid() -> None:
    async def go() -> None:
        spoof, real = Peer(system=1), Peer(system=1)
        link = link_at("udpin://127.0.0.1:0", identify_window_s=0.3, sysid=1)
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        port = link.transport.local_address[1]
        spoof.send(port, spoof.heartbeat())
        real.send(port, real.heartbeat())
        assert not await link.wait_vehicle(2.0)
        err = link.identify_error or ""
        assert str(spoof.port) in err and str(real.port) in err and "both claim system 1" in err
        link.close()
        spoof.close()
        real.close()

    run_simulated(go())


def test_r16_another_sender_of_offboard_setpoints_is_reported_with_who_it_is() -> None:
    """A second runner (1:191 like us) or a GCS streaming setpoints to the vehicle on our link is
    reported (callback, counter, who); our own setpoints echoed by a router are not."""

    async def go() -> None:
        r = await rig()
        v, port = r.vehicle, r.port
        other = Peer(system=1, component=191)
        for i in range(5):
            sat = other.mav.set_attitude_target_encode(777 + i, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)
            other.send(port, sat)
        # our own setpoint, echoed back by the vehicle's side (a router)
        assert r.link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await settle(lambda: bool(v.types("SET_ATTITUDE_TARGET")))
        (echo,) = v.types("SET_ATTITUDE_TARGET")
        v.raw(port, echo.get_msgbuf())
        # a second runner behind the vehicle's own source (a router forwarding everything)
        behind = mav2.MAVLink(None, srcSystem=1, srcComponent=192)
        v.raw(port, behind.set_attitude_target_encode(5, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5).pack(behind))
        gcs = Peer(system=255, component=190)
        for target in (1, 9):  # ours, then another vehicle's
            z = (0.0,) * 8
            gcs.send(port, gcs.mav.set_position_target_local_ned_encode(0, target, 1, 1, 0, 0, 0, -5, *z))
        await settle(lambda: len(r.foreign) >= 7)
        await asyncio.sleep(0.05)
        whos = {who for who, _ in r.foreign}
        assert all(fs is not None and fs.who == who for who, fs in r.foreign)
        assert whos == {
            f"system 1 component 191 at udp 127.0.0.1:{other.port} (SET_ATTITUDE_TARGET)",
            f"system 1 component 192 at udp 127.0.0.1:{v.port} (SET_ATTITUDE_TARGET)",
            f"system 255 component 190 at udp 127.0.0.1:{gcs.port} (SET_POSITION_TARGET_LOCAL_NED)",
        }
        assert r.link.stats.foreign_setpoints == 7  # the one for system 9 is not for our vehicle
        assert r.link.foreign_setpoint is not None and r.link.foreign_setpoint.system == 255
        other.close()
        gcs.close()
        close(r)

    run_simulated(go())


def test_r15_a_second_tcp_client_does_not_replace_the_vehicle() -> None:
    async def go() -> None:
        link = link_at("tcpin://127.0.0.1:0", identify_window_s=0.2)
        positions: list[Any] = []
        link.on_position = lambda s, t: positions.append(s)
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        port = link.transport.local_address[1]
        ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        vr, vw = await asyncio.open_connection("127.0.0.1", port)
        vw.write(ap.heartbeat_encode(2, 12, 157, OFFBOARD, 4).pack(ap))
        assert await link.wait_vehicle(2.0)
        ar, aw = await asyncio.open_connection("127.0.0.1", port)
        for i in range(10):
            aw.write(ap.heartbeat_encode(2, 12, 157, POSCTL, 4).pack(ap))
            aw.write(ap.local_position_ned_encode(5000 + i, 9.0, 0, 0, 0, 0, 0).pack(ap))
            vw.write(ap.local_position_ned_encode(1000 + i, 0.0, 0, 0, 0, 0, 0).pack(ap))
        await aw.drain()
        await vw.drain()
        await settle(lambda: len(positions) == 10)
        assert [p.time_boot_ms for p in positions] == list(range(1000, 1010))
        assert link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        rx = mav2.MAVLink(None)
        rx.robust_parsing = True
        got: list[Any] = []
        while not any(m.get_type() == "SET_ATTITUDE_TARGET" for m in got):
            got += rx.parse_buffer(await asyncio.wait_for(vr.read(4096), 2.0)) or []
        with pytest.raises(TimeoutError):  # the second client hears nothing from us
            await asyncio.wait_for(ar.read(4096), 0.3)
        assert link.stats.foreign_msgs == 20
        aw.close()
        vw.close()
        link.close()

    run_simulated(go())


def test_r15_tcp_pins_the_connection_the_vehicle_speaks_on_even_if_it_came_second() -> None:
    async def go() -> None:
        link = link_at("tcpin://127.0.0.1:0", identify_window_s=0.2)
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        port = link.transport.local_address[1]
        ar, aw = await asyncio.open_connection("127.0.0.1", port)  # first, but silent
        await asyncio.sleep(0.05)
        ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        vr, vw = await asyncio.open_connection("127.0.0.1", port)
        vw.write(ap.heartbeat_encode(2, 12, 157, OFFBOARD, 4).pack(ap))
        assert await link.wait_vehicle(2.0)
        local = vw.get_extra_info("sockname")
        assert link.vehicle_source == ("tcp", local[0], local[1])
        assert link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        rx = mav2.MAVLink(None)
        rx.robust_parsing = True
        got: list[Any] = []
        while not any(m.get_type() == "SET_ATTITUDE_TARGET" for m in got):
            got += rx.parse_buffer(await asyncio.wait_for(vr.read(4096), 2.0)) or []
        leaked = mav2.MAVLink(None)
        leaked.robust_parsing = True
        try:
            while True:
                for m in leaked.parse_buffer(await asyncio.wait_for(ar.read(4096), 0.3)) or []:
                    assert m.get_type() != "SET_ATTITUDE_TARGET"
        except TimeoutError:
            pass
        aw.close()
        vw.close()
        link.close()

    run_simulated(go())


def test_endpoints_know_loopback_and_udpout_to_loopback_binds_loopback() -> None:
    from eso_offboard.link.endpoint import parse_endpoint

    loop = {
        "udpin://127.0.0.1:14540": True,
        "udpin://localhost:14540": True,
        "tcpin://::1:5760": True,
        "udpin://0.0.0.0:14540": False,
        "udpin://192.168.1.5:14540": False,
        "udpout://10.0.0.2:14550": False,
        "udpout://vehicle.local:14550": False,  # names other than localhost are not resolved
    }
    for text, is_loop in loop.items():
        assert parse_endpoint(text).loopback is is_loop, text

    async def go() -> None:
        link = link_at("udpout://127.0.0.1:9")
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        assert link.transport.local_address[0] == "127.0.0.1"
        link.close()

    run_simulated(go())


def test_r1_r15_no_source_can_corrupt_anothers_frames() -> None:
    """Seeded fuzz through the whole receive path: random bytes, partial and mutated frames from
    40 other sources (more than the parser table holds), interleaved with the vehicle's frames,
    themselves cut at random datagram boundaries: every vehicle frame decodes, in order."""

    async def go() -> None:
        r = await rig()
        link, v = r.link, r.vehicle
        rng = random.Random(15)
        stream = b"".join(v.frame(position(v, 40_000 + i)) for i in range(500))
        others = [("udp", f"10.1.0.{k + 1}", 5000 + k) for k in range(40)]
        pos = 0
        while pos < len(stream):
            for _ in range(rng.randint(0, 4)):
                kind = rng.random()
                if kind < 0.4:
                    junk = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
                elif kind < 0.7:
                    junk = b"\xfd" + bytes([rng.randint(0, 255)]) + b"\x00"
                else:
                    junk = bytearray(v.frame(position(v, rng.randint(0, 2**31))))
                    junk[rng.randrange(len(junk))] ^= 1 << rng.randrange(8)
                    junk = bytes(junk[: rng.randint(1, len(junk))])
                link._on_bytes(junk, rng.choice(others))
            n = rng.randint(1, 120)
            link._on_bytes(stream[pos : pos + n], link.vehicle_source)
            pos += n
        assert [p.time_boot_ms for p in r.positions] == [40_000 + i for i in range(500)]
        assert len(link._parsers) <= MAX_SOURCES
        close(r)

    run_simulated(go())


def test_parser_table_is_bounded_and_keeps_the_vehicle() -> None:
    async def go() -> None:
        r = await rig()
        link = r.link
        v = r.vehicle
        half = v.frame(position(v, 30_000))[:20]
        link._on_bytes(half, link.vehicle_source)  # half a vehicle frame is buffered
        for i in range(3 * MAX_SOURCES):
            link._on_bytes(b"\xfd\xff\x00", ("udp", "10.0.0.1", 1000 + i))
        assert len(link._parsers) <= MAX_SOURCES and link.stats.sources_evicted > 0
        assert link.vehicle_source in link._parsers
        close(r)

    run_simulated(go())


def test_r4_liveness_is_any_message_from_the_pinned_vehicle() -> None:
    async def go() -> None:
        r = await rig()
        t_pin = r.link.last_rx_s
        assert t_pin is not None and r.link.last_heartbeat_s == t_pin
        alive: list[float] = []
        r.link.on_alive = alive.append
        await asyncio.sleep(0.05)
        r.attacker.send(r.port, r.attacker.heartbeat())
        r.attacker.send(r.port, position(r.attacker, 900))
        await settle(lambda: r.link.stats.foreign_msgs == 2)
        assert r.link.last_rx_s == t_pin and alive == []  # not from someone else
        r.vehicle.send(r.port, position(r.vehicle, 1000))  # the fast path
        r.vehicle.send(r.port, r.vehicle.mav.sys_status_encode(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        await settle(lambda: len(alive) == 2)
        assert len(alive) == 2 and alive[-1] == r.link.last_rx_s and alive[0] > t_pin
        assert r.link.last_heartbeat_s == t_pin  # the mode still comes from heartbeats only
        close(r)

    run_simulated(go())


# -- signing (R17) -------------------------------------------------------------------------


def test_signing_key_from_hex_file_or_passphrase_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    hexkey = "00" * 31 + "ff"
    assert parse_signing_key(hexkey) == bytes(31) + b"\xff"
    f = tmp_path / "key"
    f.write_text(hexkey.upper() + "\n")
    assert parse_signing_key(str(f)) == bytes(31) + b"\xff"
    f.write_text("correct horse battery staple\n")
    assert parse_signing_key(str(f)) == hashlib.sha256(b"correct horse battery staple").digest() == KEY
    for bad, why in [("abc", "neither a readable file nor 64 hex digits"), ("zz" * 32, "neither")]:
        with pytest.raises(ValueError, match=why):
            parse_signing_key(bad)
    f.write_bytes(b"\xff\xfe")
    with pytest.raises(ValueError, match="not UTF-8"):
        parse_signing_key(str(f))
    f.write_text("  \n")
    with pytest.raises(ValueError, match="empty"):
        parse_signing_key(str(f))


def test_r17_signed_link_rejects_unsigned_and_badly_signed_frames_and_signs_its_own() -> None:
    async def go() -> None:
        r = await rig(key=KEY)
        v, a, port = r.vehicle, r.attacker, r.port
        wrong = Peer(key=passphrase_to_key("wrong"))
        for i in range(10):
            v.send(port, position(v, 1000 + 20 * i))
            a.send(port, position(a, 1010 + 20 * i, x=5.0))  # unsigned, another port
            wrong.send(port, position(wrong, 1010 + 20 * i, x=6.0))  # signed with another key
        # the vehicle's own source, unsigned (a spoofed source address): the fast position path
        # must not let it through
        plain = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        v.raw(port, position(Peer(), 5000, x=7.0).pack(plain))
        # a vehicle frame with one signature byte flipped
        bad = bytearray(v.frame(position(v, 6000, x=8.0)))
        bad[-1] ^= 1
        v.raw(port, bytes(bad))
        await settle(lambda: r.link.stats.signature_rejects >= 22, timeout_s=2.0)
        assert [p.time_boot_ms for p in r.positions] == [1000 + 20 * i for i in range(10)]
        assert r.link.stats.signature_rejects == 22
        assert r.link.parser(r.link.vehicle_source).signature_rejects == 2
        assert r.link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)  # signed: the fast path yields
        r.link.requests.send_command(400, (1.0,))
        await settle(lambda: bool(v.types("COMMAND_LONG")))
        sat = v.types("SET_ATTITUDE_TARGET")
        assert len(sat) == 1 and len(v.types("COMMAND_LONG")) == 1  # v's parser accepts signed only
        assert v.rx.signing.goodsig_count >= 2 and v.rx.signing.reject_count == 0
        wrong.close()
        close(r)

    run_simulated(go())


@pytest.mark.parametrize("key", [None, KEY])
def test_r17_before_identification_only_an_unsigned_link_answers_the_latest_sender(key) -> None:
    """udpin before the vehicle is known: without a key our heartbeat goes to the latest sender
    (as PX4 and MAVSDK do); with a key to nobody, until a signed heartbeat pins the vehicle."""

    async def go() -> None:
        link = link_at("udpin://127.0.0.1:0", identify_window_s=0.2, signing_key=key)
        await link.open()
        assert link.transport is not None and link.transport.local_address is not None
        port = link.transport.local_address[1]
        stranger, vehicle = Peer(system=7), Peer(key=key)
        for _ in range(3):  # over two of our heartbeats, before the vehicle speaks
            stranger.send(port, stranger.heartbeat(autopilot=8))  # MAV_AUTOPILOT_INVALID: no vehicle
            await settle(timeout_s=0.5)
        answered = len(stranger.types("HEARTBEAT"))
        vehicle.send(port, vehicle.heartbeat())
        assert await link.wait_vehicle(2.0), link.identify_error
        await settle(lambda: bool(vehicle.types("HEARTBEAT")), timeout_s=1.5)
        if key is None:
            assert answered >= 1
        else:
            assert answered == 0 and stranger.datagrams == 0
        assert any(m.get_type() == "HEARTBEAT" for m in vehicle.got)  # pinned: ours reach the vehicle
        link.close()
        stranger.close()
        vehicle.close()

    run_simulated(go())


def test_r17_a_companion_computer_with_its_clock_unset_signs_on_from_the_vehicles_timestamp() -> None:
    async def go() -> None:
        r = await rig(key=KEY)
        r.link.codec.mav.signing.timestamp = 0  # as if the wall clock said 1970
        v = r.vehicle
        v.send(r.port, position(v, 1000))
        await settle(lambda: bool(r.positions))
        assert r.link.codec.mav.signing.timestamp >= v.mav.signing.timestamp - 1
        assert r.link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        await settle(lambda: bool(v.types("SET_ATTITUDE_TARGET")))
        assert len(v.types("SET_ATTITUDE_TARGET")) == 1  # the vehicle accepts our stream
        close(r)

    run_simulated(go())


def test_r17_one_forged_frame_with_a_future_timestamp_does_not_lock_out_the_vehicle() -> None:
    """pymavlink records a frame's signing timestamp before checking its signature; ours does
    not, so a forged frame (spoofed source, the vehicle's ids, timestamp far ahead) changes
    nothing."""

    async def go() -> None:
        r = await rig(key=KEY)
        v = r.vehicle
        forger = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        enable_signing(forger, passphrase_to_key("not the key"), sign_outgoing=True)
        forger.signing.timestamp = v.mav.signing.timestamp + 10**12
        r.link._on_bytes(position(v, 100, x=9.0).pack(forger), r.link.vehicle_source)
        for i in range(5):
            r.link._on_bytes(v.frame(position(v, 200 + i)), r.link.vehicle_source)
        assert [p.time_boot_ms for p in r.positions] == [200, 201, 202, 203, 204]
        # and a replay of a genuine frame is rejected
        frame = v.frame(position(v, 300))
        r.link._on_bytes(frame, r.link.vehicle_source)
        r.link._on_bytes(frame, r.link.vehicle_source)
        assert [p.time_boot_ms for p in r.positions][-2:] == [204, 300]
        close(r)

    run_simulated(go())
