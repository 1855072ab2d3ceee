import math

import pytest

from eso_offboard.samples import GateLimits, PositionSample, SampleGate, Verdict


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


def test_gap_and_reboot_restart():
    g = SampleGate(GateLimits(gap_reset_s=0.5, reboot_back_s=2.0))
    g.check(s(100_000))
    assert g.check(s(100_600)).restarts  # gap
    assert g.check(s(5_000)) is Verdict.REBOOT
    assert g.check(s(5_020)) is Verdict.ACCEPT


def test_out_of_bounds():
    g = SampleGate(GateLimits(max_abs_pos_m=100.0))
    assert g.check(s(1, pos=(0, 0, 1e6))) is Verdict.OUT_OF_BOUNDS
    assert g.last is None
