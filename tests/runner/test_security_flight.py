"""docs/quality.md R14, R15 and R17 end to end: the live runner hovers against the mock over UDP on
127.0.0.1 while an attacker on its own UDP port sends what issue 10's table lists; scored on the
mock's true state. The flights must complete as if alone: full duration, the hand-back
acknowledged by the vehicle, the runner's belief within 0.3 m of the truth throughout, the
setpoint rate of an unattacked flight in the same run held, and nothing of ours sent to the
attacker. The signed flight also shows that an unsigned spoofer changes nothing, on either side
of the link.

The four flights (baseline, attacked, signed and attacked, a second runner) run concurrently in
simulated time (eso_offboard.clock): the mocks, the runners and the attackers step together on one
event loop, so the attack's rate and the setpoint times are on the loop's clock."""

from __future__ import annotations

import asyncio
import math
import os
import random
import socket
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

from eso_offboard.clock import now_s, run_simulated  # noqa: E402
from eso_offboard.config import load_config  # noqa: E402
from eso_offboard.link.signing import passphrase_to_key, signing_timestamp  # noqa: E402
from eso_offboard.runner.assemble import build_link  # noqa: E402
from eso_offboard.runner.mockflight import FlightResult, fly_mock  # noqa: E402
from eso_offboard.runner.runner import EXIT_DISENGAGED, EXIT_OK, Runner  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "default.yaml"
KEY = passphrase_to_key("eso-offboard test key")
DURATION_S = 8.0
POSCTL = 3 << 16

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def cfg():  # type: ignore[no-untyped-def]
    over = {
        "supervisor.engage": "auto",
        "supervisor.auto_arm": True,
        "trajectory.kind": "hover",
        "supervisor.duration_s": DURATION_S,
    }
    return load_config(CONFIG, over)


class Watch:
    """What the runner did, seen from outside: setpoint times, belief vs truth, hand-back."""

    def __init__(self) -> None:
        self.setpoint_s: list[float] = []
        self.belief_err_m: list[float] = []
        self.handbacks: list[Any] = []  # CommandResult of each hand-back
        self.attacker_rx = 0
        self.attacker_tx = 0

    def attach(self, runner: Runner) -> None:
        link = runner.link
        send, handback = link.send_attitude_target, link.handback

        def probe_send(q, thrust):  # type: ignore[no-untyped-def]
            ok = send(q, thrust)
            if ok and runner.supervisor is not None and runner.supervisor.tracking:
                self.setpoint_s.append(now_s())
            return ok

        async def probe_handback(adapter, kind):  # type: ignore[no-untyped-def]
            ok = await handback(adapter, kind)
            self.handbacks.append(ok)
            return ok

        link.send_attitude_target = probe_send
        link.handback = probe_handback

    async def score(self, runner: Runner, mock: Any) -> None:
        while True:
            await asyncio.sleep(0.05)
            c, sup = runner.loop.last, runner.supervisor
            if sup is not None and sup.tracking and c is not None:
                self.belief_err_m.append(math.dist(c.pos_ned_m, mock.snapshot().pos_ned_m))

    def rate_hz(self) -> float:
        s = self.setpoint_s
        return (len(s) - 1) / (s[-1] - s[0]) if len(s) > 1 else 0.0


async def runner_port(runner: Runner) -> int:
    while runner.link.transport is None or runner.link.vehicle_source is None:
        await asyncio.sleep(0.01)
    return runner.link.transport.local_address[1]


async def attack(runner: Runner, watch: Watch, mock_addr: tuple[str, int] | None) -> None:
    """Everything at once, from one UDP port, unsigned: a spoofed system 1 / component 1 with
    positions drifting 0.5 m/s north dated 300 ms ahead, POSCTL heartbeats, a 30-degree attitude
    at 500/s, COMMAND_ACK DENIED for every mode change, one +30 m sample 1.5 s ahead, one sample
    at time_boot_ms 0xFFFFFF00, 3-byte FD FF 00 datagrams and random garbage. With
    ``mock_addr`` it also sends the vehicle an unsigned mode change to POSCTL and setpoints."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    port = await runner_port(runner)
    dest = ("127.0.0.1", port)
    mav = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    rng = random.Random(14)
    t0 = now_s()
    i = 0
    half30 = math.radians(15.0)

    def out(m: Any, link: Any = mav, to: tuple[str, int] = dest) -> None:
        sock.sendto(m.pack(link), to)
        link.seq = (link.seq + 1) % 256
        watch.attacker_tx += 1

    try:
        while True:
            await asyncio.sleep(0.005)
            i += 1
            t = now_s() - t0
            sample = runner.loop.sample
            t_ms = runner.link.last_time_boot_ms + 300
            x, y, z = sample.pos_ned_m if sample is not None else (0.0, 0.0, -2.5)
            out(mav.local_position_ned_encode(t_ms, x + 0.5 * t, y, z, 0.5, 0.0, 0.0))
            for _ in range(2):
                out(mav.attitude_quaternion_encode(t_ms, math.cos(half30), math.sin(half30), 0, 0, 0, 0, 0))
            if i % 40 == 0:
                out(mav.heartbeat_encode(2, 12, 157, POSCTL, 4))
                for cmd in (mav2.MAV_CMD_DO_SET_MODE, mav2.MAV_CMD_COMPONENT_ARM_DISARM):
                    out(mav.command_ack_encode(cmd, mav2.MAV_RESULT_DENIED, 0, 0, 1, 191))
            if i == 400:
                out(mav.local_position_ned_encode(t_ms + 1200, x + 30.0, y, z, 0, 0, 0))
            if i == 600:
                out(mav.local_position_ned_encode(0xFFFFFF00, x, y, z, 0, 0, 0))
            if i % 2 == 0:
                sock.sendto(b"\xfd\xff\x00", dest)
            sock.sendto(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 200))), dest)
            if mock_addr is not None and i % 20 == 0:
                posctl = gcs.command_long_encode(1, 1, mav2.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)
                out(posctl, gcs, mock_addr)
                q = [math.cos(half30), math.sin(half30), 0, 0]
                out(gcs.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, 0.9), gcs, mock_addr)
            while True:  # the mock talks to whoever talks to it (as PX4 does); the runner must not
                try:
                    _, addr = sock.recvfrom(4096)
                except BlockingIOError:
                    break
                if addr[1] == port:
                    watch.attacker_rx += 1
    finally:
        sock.close()


async def second_runner(runner: Runner, watch: Watch, who: list[str]) -> None:
    """Another runner (1:191, like us) streams SET_ATTITUDE_TARGET to the vehicle, seen on our
    link, 2 s after we started tracking."""
    port = await runner_port(runner)
    while runner.supervisor is None or not runner.supervisor.tracking:
        await asyncio.sleep(0.02)
    await asyncio.sleep(2.0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    who.append(f"system 1 component 191 at udp 127.0.0.1:{sock.getsockname()[1]} (SET_ATTITUDE_TARGET)")
    mav = mav2.MAVLink(None, srcSystem=1, srcComponent=191)
    try:
        for i in range(10_000):
            sat = mav.set_attitude_target_encode(i, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)
            sock.sendto(sat.pack(mav), ("127.0.0.1", port))
            mav.seq = (mav.seq + 1) % 256
            await asyncio.sleep(0.01)
    finally:
        sock.close()


def provision(mock: Any, key: bytes) -> None:
    """What MAVProxy's ``signing setup PASSPHRASE`` does: SETUP_SIGNING to the vehicle."""
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = gcs.setup_signing_encode(1, 1, list(key), signing_timestamp())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(msg.pack(gcs), mock.link.address)


def flight(  # type: ignore[no-untyped-def]
    watch: Watch, *, attacked: bool, signed: bool, who: list[str] | None = None
):
    async def during(runner: Runner, mock: Any) -> None:
        if signed:
            provision(mock, KEY)
        watch.attach(runner)
        tasks = [asyncio.get_running_loop().create_task(watch.score(runner, mock))]
        if who is not None:
            tasks.append(asyncio.get_running_loop().create_task(second_runner(runner, watch, who)))
        if attacked:
            mock_addr = mock.link.address if signed else None
            tasks.append(asyncio.get_running_loop().create_task(attack(runner, watch, mock_addr)))
        try:
            await asyncio.gather(*tasks)
        finally:
            for t in tasks:
                t.cancel()

    kw: dict[str, Any] = {"during": during}
    if signed:
        kw["params"] = {"MAV_SIGN_CFG": 2.0}
        kw["link_factory"] = lambda cfg, url: build_link(cfg, url, signing_key=KEY)
    return fly_mock(cfg(), disturbance="none", **kw)


@pytest.fixture(scope="module")
def flights() -> dict[str, tuple[FlightResult, Watch]]:
    watches = {name: Watch() for name in ("alone", "attacked", "signed", "second_runner")}

    async def go() -> list[FlightResult]:
        return await asyncio.gather(
            flight(watches["alone"], attacked=False, signed=False),
            flight(watches["attacked"], attacked=True, signed=False),
            flight(watches["signed"], attacked=True, signed=True),
            flight(watches["second_runner"], attacked=False, signed=False, who=SECOND_RUNNER),
        )

    results = run_simulated(go())
    return {name: (res, watches[name]) for name, res in zip(watches, results, strict=True)}


SECOND_RUNNER: list[str] = []  # who the second runner is, once it started


def as_if_alone(res: FlightResult, watch: Watch, alone: Watch) -> None:
    runner = res.runner
    assert runner is not None
    assert res.exit_code == EXIT_OK, res.messages
    assert res.errors and res.errors[-1][0] >= DURATION_S - 0.3  # tracked for the full duration
    assert [h.accepted for h in watch.handbacks] == [True]  # one hand-back, acknowledged
    assert res.mock.snapshot().mode == "AUTO.LOITER"  # handed back to hold, not a failsafe
    assert watch.belief_err_m and max(watch.belief_err_m) < 0.3
    assert res.max_pos_err_m < 0.3
    assert watch.rate_hz() >= 0.9 * alone.rate_hz()
    gaps = [b - a for a, b in zip(watch.setpoint_s, watch.setpoint_s[1:], strict=False)]
    # never a tick without a setpoint: in simulated time nothing but the attack could delay one
    # (the wall clock allowed 0.1 s for the machine's scheduling)
    assert max(gaps) <= 1.0 / runner.rcfg.rate_hz + 1e-6, max(gaps)
    assert watch.attacker_rx == 0  # nothing of ours went to the attacker


def test_r14_r15_attacked_flight_completes_as_if_alone(flights) -> None:  # type: ignore[no-untyped-def]
    res, watch = flights["attacked"]
    alone_res, alone = flights["alone"]
    as_if_alone(res, watch, alone)
    # In simulated time the same seed flies the same flight: nothing the attacker sent reached the
    # controller, so the true error is the unattacked flight's, sample for sample.
    assert res.errors == alone_res.errors
    link = res.runner.link
    assert watch.attacker_tx > 2000 and link.stats.foreign_msgs > 1000
    assert link.stats.bad_frames > 100


def test_r17_signed_flight_an_unsigned_spoofer_changes_nothing(flights) -> None:  # type: ignore[no-untyped-def]
    res, watch = flights["signed"]
    alone = flights["alone"][1]
    as_if_alone(res, watch, alone)
    link = res.runner.link
    assert link.stats.signature_rejects > 1000  # the spoofer's frames, before they were decoded
    assert link.stats.foreign_msgs == 0  # none of them even got as far as the dispatcher
    server = res.mock.server
    assert server.signing_key == KEY
    assert server.stats["rx_rejected_signature"] > 10  # its mode changes and setpoints
    assert link.stats.counts.get("HEARTBEAT", 0) > 5  # the vehicle's signed frames all decode


def test_r16_a_second_runner_is_named_and_we_hand_back(flights) -> None:  # type: ignore[no-untyped-def]
    """The link reports the other sender; the supervisor hands back at once, naming it."""
    res, watch = flights["second_runner"]
    (who,) = SECOND_RUNNER
    link = res.runner.link
    assert link.foreign_setpoint is not None and link.foreign_setpoint.who == who
    assert res.exit_code == EXIT_DISENGAGED
    assert [h.accepted for h in watch.handbacks] == [True]
    assert any(who in m for m in res.messages), res.messages
    assert res.errors[-1][0] < DURATION_S - 2.0  # stopped early, not at the end


def test_baseline_flight_is_sane(flights) -> None:  # type: ignore[no-untyped-def]
    res, watch = flights["alone"]
    assert res.exit_code == EXIT_OK and [h.accepted for h in watch.handbacks] == [True]
    assert watch.rate_hz() > 100.0 and max(watch.belief_err_m) < 0.3
