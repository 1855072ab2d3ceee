"""TIMESYNC: the vehicle's clock from round trips (pure), the loop dating samples by the measured
age, and the link measuring the mock's clock over real UDP (a flight in simulated time: the mock
and the runner step together on one event loop)."""

import itertools

import pytest

from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.core.loop import ControlLoop, LoopConfig
from eso_offboard.factory import build_loop
from eso_offboard.samples import PositionSample
from eso_offboard.timesync import ClockSync

OFFSET_S = -1234.5  # our clock minus the vehicle's (ours started later)


def exchange(sync: ClockSync, sent_s: float, up_s: float, down_s: float) -> bool:
    ts1 = sync.request(sent_s)
    tc1 = int(round((sent_s + up_s - OFFSET_S) * 1e9))
    return sync.on_reply(tc1, ts1, sent_s + up_s + down_s)


def test_the_shortest_round_trip_gives_the_offset_and_queueing_does_not_bias_it():
    sync = ClockSync()
    assert sync.offset_s is None
    exchange(sync, 10.0, 0.030, 0.002)  # a queued request: 16 ms of asymmetry
    exchange(sync, 11.0, 0.001, 0.001)
    assert sync.offset_s is None  # fewer than min_replies
    exchange(sync, 12.0, 0.002, 0.040)
    assert sync.offset_s == pytest.approx(OFFSET_S, abs=1e-6)
    assert sync.best[0] == pytest.approx(0.002)


def test_only_answers_to_our_own_outstanding_requests_count():
    sync = ClockSync()
    ts1 = sync.request(5.0)
    tc1 = int((5.0 - OFFSET_S) * 1e9)
    assert not sync.on_reply(tc1, ts1 + 7, 5.001)  # never sent
    assert sync.on_reply(tc1, ts1, 5.001)
    assert not sync.on_reply(tc1, ts1, 5.002)  # a replay of the same answer
    late = sync.request(6.0)
    assert not sync.on_reply(tc1, late, 6.0 + sync.max_rtt_s + 0.01)  # too slow to say anything
    early = sync.request(7.0)
    assert not sync.on_reply(tc1, early, 6.9)  # answered before it was sent: forged
    assert (sync.replies, sync.rejected) == (1, 4)


def test_a_vehicle_reboot_replaces_the_old_exchanges_at_once():
    sync = ClockSync()
    for k in range(5):
        exchange(sync, 20.0 + k, 0.0005, 0.0005)
    assert sync.offset_s == pytest.approx(OFFSET_S, abs=1e-6)
    for k in range(3):  # the clock restarted: 0.5 s since boot at the first answer
        ts1 = sync.request(30.0 + k)
        sync.on_reply(int((0.5 + k) * 1e9), ts1, 30.004 + k)
        assert sync.offset_s == (None if k < 2 else pytest.approx(30.002 - 0.5, abs=1e-6))


def loop_for(**kw) -> ControlLoop:
    cfg = load_config("default")
    base = build_loop(cfg)
    loop = ControlLoop(base.observer, base.controller, base.limits, base.thrust_model, LoopConfig(**kw))
    loop.hold((0.0, 0.0, -2.0), 0.0)
    return loop


def feed(loop: ControlLoop, age_s, n: int = 200, t0_ms: int = 1000) -> None:
    for k in range(n):
        tb = t0_ms + 20 * k
        a = age_s(k) if callable(age_s) else age_s
        loop.on_sample(PositionSample(tb, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0)), tb * 1e-3 + OFFSET_S + a)


def test_the_loop_dates_samples_by_the_measured_age_and_the_eso_models_it():
    loop = loop_for(sample_latency_s=0.025)
    feed(loop, 0.040, n=5)  # clock unknown: the configured latency
    assert loop.sample_age_s is None
    assert loop.sample_t_s == pytest.approx(1080e-3 + OFFSET_S + 0.040 - 0.025)
    loop.clock_offset_s = OFFSET_S
    feed(loop, lambda k: 0.040 + 0.01 * (k % 2), t0_ms=2000)  # 40 or 50 ms: mean 45 ms
    assert loop.sample_t_s == pytest.approx((2000 + 20 * 199) * 1e-3 + OFFSET_S)  # exact, jitter and all
    assert loop.sample_age_s == pytest.approx(0.045, abs=0.002)
    assert loop.observer.params.input_delay_s == pytest.approx(0.045, abs=0.0015)
    assert loop.fresh(loop.sample_t_s + 0.2 - 1e-6)


def test_an_implausible_age_is_not_taken():
    loop = loop_for(sample_latency_s=0.025)
    loop.clock_offset_s = OFFSET_S - 5.0  # a clock that says every sample is 5 s old
    feed(loop, 0.010, n=3)
    assert loop.sample_age_s is None and loop.ignored["age_implausible"] == 3
    assert loop.sample_t_s == pytest.approx(1040e-3 + OFFSET_S + 0.010 - 0.025)


def test_a_slightly_negative_age_within_the_clocks_error_is_dated_at_arrival():
    """Next to no latency, an offset known to +-2 ms makes some ages read below 0: those samples
    arrived as they were measured, not with the configured 25 ms (which misdated them by 25 ms).
    Beyond the error (and the stamp's millisecond) the clock is wrong."""
    loop = loop_for(sample_latency_s=0.025)
    loop.clock_offset_s, loop.clock_offset_error_s = OFFSET_S + 0.002, 0.002
    feed(loop, lambda k: 0.0005 * (k % 3), n=30)  # true ages 0-1 ms: measured -2 to -1 ms
    last_arrival = (1000 + 20 * 29) * 1e-3 + OFFSET_S + 0.0005 * (29 % 3)
    assert loop.ignored["age_implausible"] == 0
    assert loop.sample_t_s == pytest.approx(last_arrival)
    assert loop.sample_age_s == pytest.approx(0.0)


def test_a_clock_the_samples_contradict_is_not_used_until_the_loop_restarts():
    """A sample that arrives before its time_boot_ms on the TIMESYNC clock, by more than that
    clock's error and the stamp's millisecond, says the clock is not the one the samples are
    stamped on (ArduPilot SITL: tests below). Every sample from then on is dated without it (the
    least-delayed arrival less the configured latency), not only those that happen to read
    negative: dated sample by sample, the two datings are the configured latency apart."""
    loop = loop_for(sample_latency_s=0.025)
    loop.clock_offset_s, loop.clock_offset_error_s = OFFSET_S + 0.005, 0.002  # 5 ms off, 2 ms error
    feed(loop, 0.0, n=3, t0_ms=3000)
    assert loop.ignored["clock_contradicted"] == 3 and loop.sample_age_s is None
    assert loop.sample_t_s == pytest.approx((3000 + 40) * 1e-3 + OFFSET_S - 0.025, abs=1e-6)
    feed(loop, 0.008, n=3, t0_ms=4000)  # ages 3 ms on that clock: plausible, still not taken
    assert loop.ignored["clock_contradicted"] == 6 and loop.sample_age_s is None
    assert loop.sample_t_s - 4.040 == pytest.approx(OFFSET_S - 0.025, abs=1e-4)  # the same dating
    assert loop.observer.input_delay_s == pytest.approx(0.025)
    loop.reset()  # a gap or a reboot: the clock is tried again
    loop.clock_offset_s = OFFSET_S
    feed(loop, 0.004, n=3, t0_ms=5000)
    assert loop.ignored["clock_contradicted"] == 6
    assert loop.sample_age_s == pytest.approx(0.004, abs=1e-6)


def _recorded_arducopter_timing(loop: ControlLoop) -> list[tuple[float, float]]:
    """Feed the recorded link timing of ArduCopter SITL (tests/data/ardusitl_timing.json) to
    ``loop`` and a ClockSync as the runner does; (arrival, dating offset sample_t - time_boot)
    of each sample once the clock is measured."""
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parents[1] / "data" / "ardusitl_timing.json").read_text())
    events = [(s * 1e-6, 0, (s, r, tc1)) for s, r, tc1 in data["timesync"]]
    events += [(r * 1e-6, 1, (s, r, tc1)) for s, r, tc1 in data["timesync"]]
    events += [(a * 1e-6, 2, tb) for a, tb in data["position"]]
    events.sort(key=lambda e: (e[0], e[1]))
    sync, ts1, out = ClockSync(), {}, []
    for t, kind, what in events:
        if kind == 0:
            ts1[what] = sync.request(t)
        elif kind == 1:
            sync.on_reply(what[2], ts1.pop(what), t)
        else:
            best = sync.best
            loop.set_clock_offset(sync.offset_s, None if best is None else 0.5 * best[0])
            loop.on_sample(PositionSample(what, (0.0, 0.0, -10.0), (0.0, 0.0, 0.0)), t)
            if sync.offset_s is not None:
                out.append((t, loop.sample_t_s - what * 1e-3))
    return out


def test_on_the_recorded_arducopter_sitl_link_every_sample_is_dated_on_one_clock():
    """ArduCopter SITL (eso_circle_calm, ../shared/data/logs/ardupilot_sitl): its TIMESYNC answer
    reads its clock before the moment it names (GCS_Common.cpp timesync_receive_timestamp_ns: the
    port's receive-time constraint, which SITL's UARTDriver.cpp puts 86 us a byte, SERIAL0_BAUD
    115200, before the read), so on the clock eso-offboard measures most samples arrive before
    their time_boot_ms (ages -7 to +2.5 ms). The loop that flew that log dated the samples that read
    within the clock's error by it and the others without it, the configured 25 ms apart: the
    dating jumped by 28 ms between more than half of the consecutive samples and the ESO's input
    delay followed the first kind down to 1 ms. Now: one dating, no jump above 1 ms (the
    least-delayed arrival's own creep), the configured delay kept."""
    loop = loop_for(sample_latency_s=0.025)
    dated = _recorded_arducopter_timing(loop)
    assert len(dated) > 1000
    jumps = [abs(b[1] - a[1]) for a, b in itertools.pairwise(dated)]
    assert max(jumps) < 0.001, max(jumps)
    assert loop.ignored["clock_contradicted"] == len(dated)
    assert loop.observer.input_delay_s == pytest.approx(0.025)
    assert loop.sample_age_s is None


def test_measure_latency_off_keeps_the_configured_latency():
    loop = loop_for(sample_latency_s=0.025, measure_latency=False)
    loop.clock_offset_s = OFFSET_S
    feed(loop, 0.040, n=3)
    assert loop.sample_age_s is None
    assert loop.observer.params.input_delay_s == pytest.approx(0.025)


@pytest.mark.flight
def test_the_link_measures_the_mock_clock_and_the_runner_dates_by_it():
    """Over real UDP: the mock publishes LOCAL_POSITION_NED 40 ms after measuring it; TIMESYNC
    answers at once. The loop's measured age must see those 40 ms and no more."""
    import dataclasses

    from eso_offboard.runner.mockflight import fly_mock
    from eso_offboard_sitl.profile import load_profile

    prof = load_profile("quad2kg")
    prof = dataclasses.replace(
        prof, sensor=dataclasses.replace(prof.sensor, latency_s=0.04, latency_jitter_s=0.0)
    )
    cfg = load_config(
        "quad2kg",
        {
            "supervisor.engage": "auto",
            "supervisor.auto_arm": True,
            "supervisor.duration_s": 2.0,
            "trajectory.kind": "hover",
        },
    )
    r = run_simulated(fly_mock(cfg, profile=prof, disturbance=None, align_paper_phase=False))
    assert r.exit_code == 0
    run = r.runner
    rtt, _ = run.link.clock_sync.best
    # in simulated time the mock answers within the send and publishes on the microsecond: the
    # wall clock's scheduling (a 20 ms round trip, 5 ms on the age) no longer comes on top
    assert rtt < 0.001
    assert 0.038 <= run.loop.sample_age_s <= 0.040 + 0.001  # sent as it arrives (ms stamps)
    assert run.loop.observer.params.input_delay_s == pytest.approx(run.loop.sample_age_s, abs=0.0015)
