"""docs/quality.md R2, R5-R10, R13 against the mock over UDP.

Flights hover (the faults are about supervision, not tracking) and run concurrently in a few
groups, in simulated time (eso_offboard.clock: the mocks and the runners in lockstep on one event
loop), so every time below is the loop's clock. R13 (the wall clock steps by +-1 h) is about real
time and flies alone on the wall clock (``wallclock``). A probe wraps the runner's link to log
every setpoint sent (with the age of the sample it came from) and every heartbeat processed.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import time
from typing import Any

import pytest

from eso_offboard.clock import now_s, run_realtime, run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import FlightResult, fly_mock
from eso_offboard.runner.runner import EXIT_DISENGAGED, EXIT_ERROR, EXIT_OK, EXIT_REFUSED, Runner
from eso_offboard.runner.supervisor import State

CONFIG = "default"
OFFBOARD = 6 << 16

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def cfg(**over: Any):
    base = {
        "supervisor.engage": "auto",
        "supervisor.auto_arm": True,
        "trajectory.kind": "hover",
        "supervisor.duration_s": 8.0,
    }
    return load_config(CONFIG, {**base, **over})


class Probe:
    def __init__(self) -> None:
        self.sends: list[tuple[float, tuple[float, ...], float, float]] = []  # t, q, thrust, sample age
        # processed at t, custom_mode, setpoints sent before it (simulated time: many events share
        # an instant, so the order says what came after)
        self.heartbeats: list[tuple[float, int, int]] = []
        self.t_fault: float | None = None
        self.dts: list[float] = []

    def attach(self, runner: Runner) -> None:
        link = runner.link
        send = link.send_attitude_target
        hb = link.on_heartbeat

        def probe_send(q, thrust):  # type: ignore[no-untyped-def]
            ok = send(q, thrust)
            if ok:
                now = now_s()
                self.sends.append((now, tuple(q), thrust, now - runner.loop.sample_t_s))
            return ok

        def probe_hb(mode, t):  # type: ignore[no-untyped-def]
            hb(mode, t)
            self.heartbeats.append((now_s(), mode.custom_mode, len(self.sends)))

        link.send_attitude_target = probe_send
        link.on_heartbeat = probe_hb

    def sends_after(self, t: float) -> int:
        return sum(1 for s in self.sends if s[0] > t)


async def tracking(runner: Runner, timeout_s: float = 30.0) -> None:
    t0 = now_s()
    while runner.supervisor is None or runner.supervisor.track_start_s is None:
        if now_s() - t0 > timeout_s:
            sup = runner.supervisor
            raise AssertionError(f"never started tracking: {sup and sup.messages}")
        await asyncio.sleep(0.02)


def fault_after(probe: Probe, fault: str, delay_s: float = 1.0):  # type: ignore[no-untyped-def]
    async def during(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        probe.attach(runner)
        await tracking(runner)
        await asyncio.sleep(delay_s)
        probe.t_fault = now_s()
        mock.inject(fault)

    return during


def attach_only(probe: Probe):  # type: ignore[no-untyped-def]
    async def during(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        probe.attach(runner)

    return during


class DtLogger:
    """Wraps an observer and logs the dt of every update."""

    def __init__(self, inner: Any, dts: list[float]) -> None:
        self._inner, self._dts = inner, dts

    def update(self, dt_s: float, *args: Any) -> None:
        self._dts.append(dt_s)
        self._inner.update(dt_s, *args)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


async def _gather(*flights) -> list[FlightResult]:  # type: ignore[no-untyped-def]
    return list(await asyncio.gather(*flights))


def run_all(*flights) -> list[FlightResult]:  # type: ignore[no-untyped-def]
    """Fly ``flights`` concurrently in simulated time."""
    return run_simulated(_gather(*flights))


@pytest.fixture(scope="module")
def group_a() -> dict[str, tuple[FlightResult, Probe]]:
    probes = {k: Probe() for k in ("r5", "r6", "reboot", "r8_guid", "r8_disarmed", "r2")}

    async def reboot(runner: Runner, mock: Any) -> None:
        await fault_after(probes["reboot"], "reboot")(runner, mock)
        await asyncio.sleep(5.0)  # the stream pauses (stale), then time_boot_ms restarts
        probes["reboot"].engages_after = runner.supervisor.engage_requests  # type: ignore[attr-defined]
        runner.request_stop("test done")

    results = run_all(
        fly_mock(cfg(), during=fault_after(probes["r5"], "position_off")),
        fly_mock(cfg(), during=fault_after(probes["r6"], "mode_switch:mode=POSCTL")),
        fly_mock(cfg(), during=reboot, runner_kw={"exit_on_disengage": False}),
        fly_mock(
            cfg(), autopilot="ardupilot", params={"GUID_OPTIONS": 0.0}, during=attach_only(probes["r8_guid"])
        ),
        fly_mock(
            cfg(**{"supervisor.auto_arm": False, "supervisor.precondition_timeout_s": 2.0}),
            during=attach_only(probes["r8_disarmed"]),
        ),
        fly_mock(
            cfg(), faults=["position_nan@8+0.1", "position_jump@10+0.06"], during=attach_only(probes["r2"])
        ),
    )
    return dict(zip(probes, zip(results, probes.values(), strict=True), strict=True))


def test_r5_position_stall_detected_hands_back_once_and_stops(group_a) -> None:  # type: ignore[no-untyped-def]
    r, p = group_a["r5"]
    assert r.exit_code == EXIT_DISENGAGED and "stale" in r.messages[-1]
    assert r.runner.supervisor.handbacks == 1
    assert all(age <= 0.2 for _, _, _, age in p.sends)  # never a setpoint from stale data
    last_sample = r.runner.loop.sample_t_s
    # threshold + 1 tick (on the wall clock it had 10 ms more for scheduling; simulated: 0.196 s)
    assert max(t for t, *_ in p.sends) - last_sample <= 0.2 + 0.004
    assert r.mock.snapshot().mode == "AUTO.LOITER"  # the hold we asked for


def test_r6_mode_switch_stops_setpoints_at_once_and_never_reengages(group_a) -> None:  # type: ignore[no-untyped-def]
    r, p = group_a["r6"]
    assert r.exit_code == EXIT_DISENGAGED and "POSCTL" in r.messages[-1]
    # not one setpoint after the first heartbeat that says so (by order: in simulated time a tick
    # can fall in the same instant, just before it)
    _, _, sent_before = next(h for h in p.heartbeats if h[0] > p.t_fault and h[1] != OFFBOARD)
    assert len(p.sends) == sent_before
    assert r.runner.supervisor.engage_requests == 1 and r.mock.snapshot().mode == "POSCTL"


def test_r7_reboot_resets_observer_and_disengages(group_a) -> None:  # type: ignore[no-untyped-def]
    r, p = group_a["reboot"]
    assert any("rebooted" in m for m in r.messages), r.messages
    assert r.runner.gate.counts  # the post-reboot samples were accepted as a restart
    assert not r.runner.loop.estimating and not r.runner.loop.observer.initialized
    assert p.engages_after == 1 and r.runner.supervisor.engage_requests == 1


def test_r8_ardupilot_without_guid_options_bit3_refused_without_mode_request(group_a) -> None:  # type: ignore[no-untyped-def]
    r, p = group_a["r8_guid"]
    assert r.exit_code == EXIT_REFUSED and "GUID_OPTIONS = 8" in r.messages[-1]
    assert r.runner.supervisor.engage_requests == 0 and not p.sends
    assert r.mock.snapshot().mode == "STABILIZE" and not r.mock.snapshot().armed


def test_r8_disarmed_vehicle_refused_without_mode_request(group_a) -> None:  # type: ignore[no-untyped-def]
    r, p = group_a["r8_disarmed"]
    assert r.exit_code == EXIT_REFUSED and "disarmed" in r.messages[-1]
    assert r.runner.supervisor.engage_requests == 0 and r.mock.snapshot().mode != "OFFBOARD"


def test_r2_implausible_samples_rejected_and_counted_flight_continues(group_a) -> None:  # type: ignore[no-untyped-def]
    r, p = group_a["r2"]
    counts = {v.value: n for v, n in r.runner.gate.counts.items()}
    assert r.exit_code == EXIT_OK, r.messages
    assert counts.get("non_finite", 0) >= 3 and counts.get("jump", 0) >= 2, counts
    assert all(math.isfinite(x) for _, q, thr, _ in p.sends for x in (*q, thr))
    assert r.steady_offset_m < 0.05


@pytest.fixture(scope="module")
def group_b() -> dict[str, tuple[FlightResult, Probe]]:
    probes = {k: Probe() for k in ("hb", "r10", "exc")}
    hb = probes["hb"]

    async def heartbeat_loss(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        hb.attach(runner)
        await tracking(runner)
        hb.t_fault = now_s()
        mock.inject("packet_loss:direction=out,probability=1.0@0+4")  # the vehicle falls silent
        await asyncio.sleep(8.0)  # lost after 3 s, back after 4 s, then 4 s more
        hb.state_after_return = runner.state  # type: ignore[attr-defined]
        hb.engages_after_return = runner.supervisor.engage_requests  # type: ignore[attr-defined]
        runner.request_engage()
        t0 = now_s()
        while runner.state is not State.ENGAGED and now_s() - t0 < 8.0:
            await asyncio.sleep(0.05)
        hb.reengaged = runner.state is State.ENGAGED  # type: ignore[attr-defined]
        runner.request_stop("test done")

    async def exception(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        probes["exc"].attach(runner)
        await tracking(runner)
        await asyncio.sleep(1.0)

        def boom(_now_s: float):  # type: ignore[no-untyped-def]
            raise RuntimeError("injected controller failure")

        probes["exc"].t_fault = now_s()
        runner.loop.on_timer = boom  # type: ignore[method-assign]

    async def r10(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        probes["r10"].attach(runner)
        runner.loop.observer = DtLogger(runner.loop.observer, probes["r10"].dts)

    faults = [
        "packet_delay:direction=out,delay_s=0.05",
        "packet_reorder:direction=out,probability=0.05",
        "packet_duplicate:direction=out,probability=0.05",
    ]
    results = run_all(
        fly_mock(cfg(), during=heartbeat_loss, runner_kw={"exit_on_disengage": False}),
        fly_mock(cfg(**{"supervisor.duration_s": 10.0}), faults=faults, during=r10),
        fly_mock(cfg(), during=exception),
    )
    return dict(zip(probes, zip(results, probes.values(), strict=True), strict=True))


def test_r7_vehicle_silence_disengages_and_reengage_needs_request(group_b) -> None:  # type: ignore[no-untyped-def]
    r, p = group_b["hb"]
    assert any("no message from the vehicle for 3 s" in m for m in r.messages), r.messages
    assert p.state_after_return is State.IDLE and p.engages_after_return == 1
    # the silence is noticed 3 s after the last message, which came before t_fault (on the wall
    # clock the window started 0.1 s later, for scheduling)
    lost = [t for t, *_ in p.sends if p.t_fault + 3.0 < t < p.t_fault + 7.0]
    assert not lost  # not streaming while disengaged
    assert p.reengaged and r.runner.supervisor.engage_requests == 2


@pytest.mark.wallclock
def test_r13_wall_clock_steps_do_not_trip_any_watchdog() -> None:
    """The wall clock (``time.time``) steps by +1 h, then -1 h, during a flight. In simulated time
    no timeout could read it, so this one flies on the wall clock, as ``eso-offboard run`` does
    (:func:`~eso_offboard.clock.run_realtime`: the monotonic clock)."""
    probe = Probe()
    real_time = time.time

    async def wall_clock_steps(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        probe.attach(runner)
        await tracking(runner)
        for step in (3600.0, -3600.0):
            await asyncio.sleep(1.5)
            time.time = lambda s=step: real_time() + s  # type: ignore[assignment]
        await asyncio.sleep(1.5)
        time.time = real_time  # type: ignore[assignment]

    try:
        r = run_realtime(fly_mock(cfg(), during=wall_clock_steps))
    finally:
        time.time = real_time  # type: ignore[assignment]
    assert r.exit_code == EXIT_OK and not r.messages
    assert r.runner.supervisor.handbacks == 1  # only the end of the trajectory
    gaps = [b[0] - a[0] for a, b in zip(probe.sends, probe.sends[1:], strict=False)]
    # A misfiring watchdog stops the stream for good (stale position: 0.2 s, then hand-back) or
    # disengages (asserted above); a VM stall of the whole process can delay a few setpoints by
    # up to ~0.1 s (S3 measured such stalls), which is not a misfire. So: below the stale limit.
    assert max(gaps) < 0.2, max(gaps)


def test_r10_latency_reorder_duplicates_dropped_dt_positive_flight_stable(group_b) -> None:  # type: ignore[no-untyped-def]
    r, p = group_b["r10"]
    counts = {v.value: n for v, n in r.runner.gate.counts.items()}
    assert r.exit_code == EXIT_OK, r.messages
    assert counts.get("out_of_order", 0) + counts.get("duplicate", 0) > 5, counts
    assert p.dts and min(p.dts) > 0.0
    # Stable, not precise: a constant 50 ms delay is invisible to the sample dating (it only sees
    # jitter), so the loop acts on 50 ms old positions (measured: 0.18-0.29 m RMS, 0.4 m max in
    # hover). The mean of that oscillation over the last 5 s scatters by a few cm (measured
    # 0.027-0.056 m), so the bias bound has margin: a drifting or diverging flight exceeds both.
    assert r.steady_offset_m < 0.15 and r.max_pos_err_m < 0.6, (r.steady_offset_m, r.summary())


def test_r9_exception_hands_back_once_and_stops(group_b) -> None:  # type: ignore[no-untyped-def]
    r, p = group_b["exc"]
    assert r.exit_code == EXIT_ERROR and r.runner.supervisor.handbacks == 1
    assert p.sends_after(p.t_fault) == 0  # none after the fault's instant (wall clock: + 10 ms)
    assert r.runner.finished_s - p.t_fault < 1.0
    assert r.mock.snapshot().mode == "AUTO.LOITER"


def test_r9_sigint_hands_back_once_and_exits_within_1s() -> None:
    probe = Probe()

    async def interrupt(runner: Runner, mock: Any) -> None:
        await asyncio.sleep(0)
        probe.attach(runner)
        await tracking(runner)
        await asyncio.sleep(1.0)
        probe.t_fault = now_s()
        os.kill(os.getpid(), signal.SIGINT)

    (r,) = run_all(fly_mock(cfg(), during=interrupt, runner_kw={"install_signals": True}))
    assert r.exit_code == EXIT_OK and r.runner.supervisor.handbacks == 1
    assert r.runner.finished_s - probe.t_fault < 1.0
    assert probe.sends_after(probe.t_fault) == 0  # none after the kill's instant (wall clock: + 10 ms)
    assert r.mock.snapshot().mode == "AUTO.LOITER"
