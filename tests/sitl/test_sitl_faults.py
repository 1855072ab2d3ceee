"""Fault injection: specs, position-stream faults, packet faults, reboot, pilot switch, failsafe
(flown in simulated time: the mock and the client step together on one event loop)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections import Counter
from collections.abc import Iterator

import pytest

from eso_offboard_sitl import Fault, FaultError, MockVehicle, parse_fault
from eso_offboard_sitl.client import MiniClient
from eso_offboard_sitl.profile import load_profile

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def test_fault_specs_parse_and_bad_ones_are_named() -> None:
    f = parse_fault("packet_loss:direction=in,probability=0.3@2+5")
    assert (f.kind, f.direction, f.probability, f.start_s, f.duration_s) == (
        "packet_loss",
        "in",
        0.3,
        2.0,
        5.0,
    )
    f = parse_fault("position_jump:offset_m=0/3/-1@1.5")
    assert f.offset_m == (0.0, 3.0, -1.0) and f.duration_s is None
    assert parse_fault("mode_switch:mode=POSCTL@12").mode == "POSCTL"
    with pytest.raises(FaultError, match="unknown kind"):
        parse_fault("gremlins@1")
    with pytest.raises(FaultError, match="probability"):
        parse_fault("packet_loss:probability=2")
    with pytest.raises(FaultError, match="direction"):
        Fault("packet_delay", direction="sideways")
    with pytest.raises(FaultError, match="needs mode"):
        Fault("mode_switch")


# The stream-fault windows below are in the mock's sampling time: with sensor latency, samples
# taken just before a fault ends are published after it. These tests fly the realistic vehicle
# with its latency removed, so a window edge is the fault's edge.
PROMPT = dataclasses.replace(
    load_profile("realistic"),
    sensor=dataclasses.replace(load_profile("realistic").sensor, latency_s=0.0, latency_jitter_s=0.0),
)


@contextlib.contextmanager
def _flying(loop, autopilot: str, profile="realistic", **kw) -> Iterator[tuple[MiniClient, MockVehicle]]:
    """A client and a mock on ``loop`` (the mock sends to the client)."""
    with MiniClient(loop=loop) as cli:
        mv = MockVehicle(autopilot, profile, targets=[cli.address], **kw).start(loop)
        try:
            yield cli, mv
        finally:
            mv.stop()


def _stamps(cli: MiniClient, lo_ms: int, hi_ms: int, cond=None) -> list:
    """LOCAL_POSITION_NED received with time_boot_ms in [lo, hi) (the mock's clock, not ours)."""
    return [
        m
        for _, m in cli.received["LOCAL_POSITION_NED"]
        if lo_ms <= m.time_boot_ms < hi_ms and (cond is None or cond(m))
    ]


def test_position_stream_faults_and_heartbeat_stop(sim_loop) -> None:
    with _flying(sim_loop, "px4", PROMPT, disturbance="none") as (cli, mv):
        cli.wait_for("HEARTBEAT")
        cli.pump(0.2)
        mv.inject(Fault("position_off", duration_s=0.4))
        tb = mv.snapshot().time_boot_ms
        cli.pump(0.6)
        assert not _stamps(cli, tb + 25, tb + 380)
        assert len(_stamps(cli, tb + 420, tb + 520)) >= 4  # 50 Hz stream resumes
        assert "ATTITUDE" in cli.last

        mv.inject(Fault("position_nan", duration_s=0.2))
        tb = mv.snapshot().time_boot_ms
        cli.pump(0.3)
        inside = _stamps(cli, tb + 25, tb + 180)
        assert inside and all(math.isnan(m.x) and math.isnan(m.vz) for m in inside)
        assert not _stamps(cli, tb + 220, tb + 300, lambda m: math.isnan(m.x))

        mv.inject(Fault("position_jump", duration_s=0.2, offset_m=(0.0, 7.0, 0.0)))
        tb = mv.snapshot().time_boot_ms
        cli.pump(0.3)
        inside = _stamps(cli, tb + 25, tb + 180)
        assert inside and all(abs(m.y - 7.0) < 0.1 for m in inside)

        mv.inject(Fault("position_slow", duration_s=1.0, rate_hz=5.0))
        tb = mv.snapshot().time_boot_ms
        cli.pump(1.1)
        slow = _stamps(cli, tb + 100, tb + 900)
        assert 3 <= len(slow) <= 5
        assert all(b.time_boot_ms - a.time_boot_ms >= 180 for a, b in zip(slow, slow[1:], strict=False))

        mv.inject(Fault("heartbeat_stop", duration_s=1.5))
        n = len(cli.received["HEARTBEAT"])
        cli.pump(1.2)
        assert len(cli.received["HEARTBEAT"]) == n
        assert len(cli.received["LOCAL_POSITION_NED"]) > 0


def test_packet_faults_per_direction_and_duplicates(sim_loop) -> None:
    with _flying(sim_loop, "px4", disturbance="none") as (cli, mv):
        cli.wait_for("HEARTBEAT")
        mv.inject(Fault("packet_loss", direction="in", duration_s=0.5))
        with pytest.raises(TimeoutError):
            cli.command(400, 1.0, timeout_s=0.3)  # command dropped on the way in
        assert not mv.snapshot().armed
        assert cli.pump(0.05)  # telemetry still flows out
        cli.pump(0.2)
        assert cli.command(400, 1.0).result == 0

        mv.inject(Fault("packet_loss", direction="out", duration_s=0.3))
        cli.pump(0.02)
        assert not cli.pump(0.2)
        cli.pump(0.2)

        mv.inject(Fault("packet_duplicate", direction="out", duration_s=0.3))
        msgs = cli.pump(0.2)
        counts = Counter(m.get_seq() for m in msgs)
        assert len(counts) > 10
        # all twice: in lockstep no frame is in flight when the fault begins (on the wall clock a
        # few at the window's edge were not, however the threads were scheduled: 85 % was asked)
        assert all(c == 2 for c in counts.values()), counts


def test_reboot_restarts_time_boot_ms_and_disarms(sim_loop) -> None:
    with _flying(sim_loop, "px4", disturbance="none") as (cli, mv):
        cli.wait_for("HEARTBEAT")
        cli.pump(0.5)
        assert cli.command(400, 1.0).result == 0
        before = cli.wait_for("LOCAL_POSITION_NED").time_boot_ms
        assert before > 400
        mv.inject(Fault("reboot", duration_s=0.3))
        cli.pump(0.05)
        assert not cli.pump(0.2)  # silent while rebooting
        lp = cli.wait_for("LOCAL_POSITION_NED", 1.0)
        assert lp.time_boot_ms < before
        assert not mv.snapshot().armed and mv.snapshot().mode == "POSCTL"


def test_pilot_mode_switch_and_failsafe_at_given_times(sim_loop) -> None:
    faults = ["mode_switch:mode=ALTCTL@0.3", "failsafe:action=land,text=Low battery@0.8"]
    with _flying(sim_loop, "px4", faults=faults) as (cli, mv):
        cli.wait_for("HEARTBEAT")
        cli.wait_for("LOCAL_POSITION_NED")  # PX4 arms once it has a position estimate
        assert cli.command(400, 1.0).result == 0
        cli.pump(0.5 - mv.snapshot().t_s)
        assert mv.snapshot().mode == "ALTCTL"
        cli.pump(max(0.0, 1.0 - mv.snapshot().t_s))
        assert mv.snapshot().mode == "AUTO.LAND"
        assert any("Low battery" in m.text for _, m in cli.received["STATUSTEXT"])


def test_position_faults_also_apply_to_an_explicit_rate_stream(sim_loop) -> None:
    with _flying(sim_loop, "px4", disturbance="none") as (cli, mv):
        cli.wait_for("HEARTBEAT")
        assert cli.command(511, 32.0, 100_000.0).result == 0  # LOCAL_POSITION_NED at 10 Hz
        mv.inject(Fault("position_off", duration_s=0.4))
        msgs = [m for m in cli.pump(0.3) if m.get_type() == "LOCAL_POSITION_NED"]
        assert not msgs  # in lockstep none is in flight (on the wall clock at most one was)
        cli.pump(0.2)
        msgs = [m for m in cli.pump(0.5) if m.get_type() == "LOCAL_POSITION_NED"]
        assert 4 <= len(msgs) <= 6
        assert cli.command(511, 32.0, -1.0).result == 0  # off
        cli.pump(0.05)
        assert not [m for m in cli.pump(0.3) if m.get_type() == "LOCAL_POSITION_NED"]


def test_garbage_and_hostile_values_do_not_stop_the_mock(sim_loop) -> None:
    """Random datagrams, mutated frames and non-finite setpoints: the mock keeps answering."""
    import random

    rng = random.Random(7)
    with _flying(sim_loop, "px4", disturbance="none") as (cli, mv):
        cli.wait_for("HEARTBEAT")
        good = cli.mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.6).pack(cli.mav)
        for _ in range(300):
            kind = rng.random()
            if kind < 0.4:
                data = rng.randbytes(rng.randint(1, 300))
            else:
                buf = bytearray(good)
                for _ in range(rng.randint(1, 4)):
                    buf[rng.randrange(len(buf))] = rng.randrange(256)
                data = bytes(buf)
            cli.sock.sendto(data, mv.address)
        cli.attitude_target((math.nan, 0.0, 0.0, 0.0), 0.9)
        cli.attitude_target((1.0, 0.0, 0.0, 0.0), math.inf)
        cli.position_target((math.inf, 0.0, -1.0))
        cli.send(cli.mav.command_long_encode(1, 1, 176, 0, math.nan, math.inf, -1e30, 0, 0, 0, 0))
        cli.wait_for("LOCAL_POSITION_NED")  # PX4 arms once it has a position estimate
        assert cli.command(400, 1.0).result == 0
        s = mv.snapshot()
        assert s.armed and all(math.isfinite(v) for v in s.pos_ned_m + s.q_wxyz)
        assert mv.server is not None and mv.server.stats["rx_msgs"] > 0
    assert mv.error is None


def test_stuck_intermittent_and_reordered_streams(sim_loop) -> None:
    with _flying(sim_loop, "px4", PROMPT) as (cli, mv):  # noisy sensor
        cli.wait_for("HEARTBEAT")
        cli.pump(0.1)
        mv.inject(Fault("position_stuck", duration_s=0.3))
        tb = mv.snapshot().time_boot_ms
        cli.pump(0.4)
        stuck = _stamps(cli, tb + 25, tb + 280)
        assert len(stuck) >= 8 and len({(m.x, m.y, m.z, m.vx) for m in stuck}) == 1  # frozen values
        assert len({m.time_boot_ms for m in stuck}) == len(stuck)  # ... with a running clock
        fresh = _stamps(cli, tb + 320, tb + 400)
        assert len({(m.x, m.vx) for m in fresh}) == len(fresh) > 1  # noise again: live

        mv.inject(Fault("position_intermittent", duration_s=1.0, period_s=0.2, on_fraction=0.5))
        tb = mv.snapshot().time_boot_ms
        cli.pump(1.1)
        got = _stamps(cli, tb, tb + 1000)
        assert 18 <= len(got) <= 32  # about half of 50
        off_half = [m for m in got if 110 <= (m.time_boot_ms - tb) % 200 <= 190]
        assert not off_half  # nothing in the "off" half of each period (edges excluded)

        mv.inject(Fault("packet_reorder", direction="out", probability=0.3, delay_s=0.03, duration_s=0.5))
        msgs = cli.pump(0.5)
        seqs = [m.get_seq() for m in msgs]
        back = sum(1 for a, b in zip(seqs, seqs[1:], strict=False) if (b - a) % 256 > 128)
        assert back >= 3  # sequence numbers went backwards: overtaken packets
