import math

import pytest

from eso_offboard.samples import (
    AttitudeGate,
    AttitudeSample,
    GateLimits,
    PositionSample,
    SampleGate,
    Verdict,
    reach_m,
)


def s(t_ms, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)):
    return PositionSample(t_ms, pos, vel)


def test_first_then_accept_then_duplicate_and_out_of_order():
    g = SampleGate()
    assert g.check(s(1000)) is Verdict.FIRST
    assert g.check(s(1020, pos=(0.01, 0, 0))) is Verdict.ACCEPT
    assert g.check(s(1020, pos=(0.01, 0, 0))) is Verdict.DUPLICATE
    assert g.check(s(1010)) is Verdict.OUT_OF_ORDER
    assert g.last.time_boot_ms == 1020
    assert g.rejected == 2


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected_and_state_kept(bad):
    g = SampleGate()
    g.check(s(1000))
    assert g.check(s(1020, pos=(bad, 0, 0))) is Verdict.NON_FINITE
    assert g.check(s(1040, vel=(0, bad, 0))) is Verdict.NON_FINITE
    assert g.check(s(1060)) is Verdict.ACCEPT


def test_jump_rejected_but_fast_motion_accepted():
    g = SampleGate(GateLimits(max_accel_m_s2=20.0, jump_margin_m=0.2))
    g.check(s(1000, vel=(10.0, 0, 0)))
    assert g.check(s(1100, pos=(1.0, 0, 0), vel=(10.0, 0, 0))) is Verdict.ACCEPT
    assert g.check(s(1120, pos=(6.0, 0, 0), vel=(10.0, 0, 0))) is Verdict.JUMP


def test_gap_restarts_and_a_reboot_needs_three_consistent_samples():
    g = SampleGate(GateLimits(gap_reset_s=0.5, reboot_back_s=2.0))
    g.check(s(100_000))
    assert g.check(s(100_600)).restarts  # gap
    assert g.check(s(5_000)) is Verdict.REBOOT_PENDING
    assert g.check(s(5_020)) is Verdict.REBOOT_PENDING
    assert g.check(s(5_040)) is Verdict.REBOOT
    assert g.check(s(5_060)) is Verdict.ACCEPT


def _stream(g, t0_ms, n, now0_s, pos=(0.0, 0.0, 0.0), heartbeat_s=None, period_ms=20):
    out = []
    for i in range(n):
        t = t0_ms + i * period_ms
        out.append(g.check(s(t, pos), now0_s + (t - t0_ms) * 1e-3 + 0.002, heartbeat_s))
    return out


def test_one_packet_far_ahead_is_rejected_and_the_real_stream_goes_on():
    """The 0xFFFFFF00 packet: without a clock it would be a GAP and the real samples a 'reboot'."""
    g = SampleGate()
    assert all(v.accepted for v in _stream(g, 10_000, 20, 100.0))
    assert g.check(s(0xFFFFFF00), 100.41) is Verdict.AHEAD
    assert g.check(s(10_400), 100.402) is Verdict.ACCEPT
    assert g.counts[Verdict.REBOOT] == 0 and g.counts[Verdict.GAP] == 0


def test_a_stream_dated_300ms_ahead_is_rejected_the_vehicle_is_not():
    g = SampleGate()
    _stream(g, 10_000, 20, 100.0)
    for i in range(50):  # interleaved: spoofed +300 ms, then the vehicle's own
        now = 100.4 + 0.02 * i
        t_real = 10_400 + 20 * i
        assert g.check(s(t_real + 300, pos=(0.01 * i, 0, 0)), now) is Verdict.AHEAD
        assert g.check(s(t_real), now + 0.002) is Verdict.ACCEPT


def test_queued_start_up_samples_do_not_lock_the_clock():
    """The first samples may arrive late (queued): the clock settles on the faster ones."""
    g = SampleGate()
    assert g.check(s(10_000), 100.3) is Verdict.FIRST  # 300 ms late
    assert all(v.accepted for v in _stream(g, 10_020, 30, 100.022))


def test_jump_checked_after_a_gap_against_how_far_the_vehicle_can_go():
    g = SampleGate()
    g.check(s(10_000))
    assert g.check(s(11_500, pos=(30.0, 0, 0))) is Verdict.JUMP  # +30 m in 1.5 s from hover
    assert g.check(s(11_500, pos=(5.0, 0, 0))) is Verdict.GAP  # 5 m in 1.5 s: possible
    # a sample claiming a huge speed does not buy itself a bigger allowance
    g2 = SampleGate()
    g2.check(s(10_000))
    assert g2.check(s(11_500, pos=(40.0, 0, 0), vel=(99.0, 0, 0))) is Verdict.JUMP
    # a long gap at speed: reach grows with it
    assert reach_m(10.0, 10.0, 50.0, 20.0) > 150.0


def test_reboot_needs_a_heartbeat_after_the_new_timeline_began():
    g = SampleGate()
    _stream(g, 100_000, 20, 50.0)
    verdicts = _stream(g, 100, 500, 51.0, heartbeat_s=50.9)  # heartbeat older than the new timeline
    assert all(v is Verdict.REBOOT_PENDING for v in verdicts)
    assert len(g._timeline.held) <= 16  # bounded however long it waits
    assert g.check(s(10_100), 61.002, heartbeat_s=61.0) is Verdict.REBOOT
    assert g.check(s(10_120), 61.022, heartbeat_s=61.0) is Verdict.ACCEPT
    assert g.clock.offset_s is not None and abs(g.clock.offset_s - 50.902) < 1e-6  # the new timeline


def test_a_new_timeline_must_advance_with_our_clock_and_the_old_one_refutes_it():
    g = SampleGate()
    _stream(g, 100_000, 20, 50.0)
    # spoofed 'reboot' samples 0.5 s apart in vehicle time arriving 20 ms apart
    for i in range(5):
        assert g.check(s(100 + 500 * i), 50.41 + 0.02 * i) is Verdict.REBOOT_PENDING
    assert g.check(s(100_400), 50.402) is Verdict.ACCEPT  # the real stream: the candidate is gone
    assert g.check(s(3000), 50.52) is Verdict.REBOOT_PENDING
    assert g.counts[Verdict.REBOOT] == 0


def q_roll(deg):
    h = math.radians(deg) / 2
    return (math.cos(h), math.sin(h), 0.0, 0.0)


def test_attitude_gate():
    g = AttitudeGate()
    assert g.check(AttitudeSample(1000, q_roll(0)), 10.0) is Verdict.FIRST
    assert g.check(AttitudeSample(1020, q_roll(5)), 10.02) is Verdict.ACCEPT
    assert g.check(AttitudeSample(1022, q_roll(35)), 10.022) is Verdict.RATE  # 30 deg in 2 ms
    assert g.check(AttitudeSample(1030, (0.9, 0.0, 0.0, 0.0)), 10.03) is Verdict.NOT_UNIT
    assert g.check(AttitudeSample(1030, (math.nan, 0.0, 0.0, 0.0)), 10.03) is Verdict.NON_FINITE
    assert g.check(AttitudeSample(1020, q_roll(5)), 10.03) is Verdict.DUPLICATE
    assert g.check(AttitudeSample(1040, q_roll(10)), 10.04) is Verdict.ACCEPT  # 250 deg/s: fine
    assert g.last.time_boot_ms == 1040
    assert g.rejected == 4


def test_out_of_bounds():
    g = SampleGate(GateLimits(max_abs_pos_m=100.0))
    assert g.check(s(1, pos=(0, 0, 1e6))) is Verdict.OUT_OF_BOUNDS
    assert g.last is None
