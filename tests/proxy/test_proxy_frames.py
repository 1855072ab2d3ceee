"""SET_POSITION_TARGET_LOCAL_NED read as the identified autopilot reads it (pure)."""

from __future__ import annotations

import math

import pytest

from eso_offboard.core.attitude import quat_from_euler
from eso_offboard.proxy.frames import (
    FORCE,
    FRAME_BODY_NED,
    FRAME_BODY_OFFSET_NED,
    FRAME_LOCAL_NED,
    FRAME_LOCAL_OFFSET_NED,
    IGNORE_ACC,
    IGNORE_POS,
    IGNORE_VEL,
    IGNORE_YAW,
    IGNORE_YAW_RATE,
    FrameError,
    target_from,
)

HERE = (10.0, 20.0, -3.0)
YAW = math.pi / 2  # facing east
Q = quat_from_euler(0.0, 0.0, YAW)
REF = (9.0, 19.0, -3.0)


def t(
    ap: str, frame: int, mask: int, pos=(1.0, 2.0, -1.0), vel=(0.5, 0.0, 0.0), acc=(0.1, 0.0, 0.0), yaw=0.3
):
    return target_from(
        ap,
        frame,
        mask,
        pos,
        vel,
        acc,
        yaw,
        vehicle_pos_ned_m=HERE,
        vehicle_q_wxyz=Q,
        vehicle_yaw_rad=YAW,
        ref_pos_ned_m=REF,
    )


def test_mavsdk_set_position_ned_is_a_position_and_yaw() -> None:
    mask = IGNORE_VEL | IGNORE_ACC | IGNORE_YAW_RATE
    for ap in ("px4", "ardupilot"):
        tg = t(ap, FRAME_LOCAL_NED, mask)
        assert tg.pos_ned_m == (1.0, 2.0, -1.0) and tg.vel_ned_m_s is None and tg.acc_ned_m_s2 is None
        assert tg.yaw_rad == pytest.approx(0.3)


def test_partly_ignored_position_axes_come_from_the_current_reference() -> None:
    tg = t("px4", FRAME_LOCAL_NED, 0b011 | IGNORE_VEL | IGNORE_ACC | IGNORE_YAW)
    assert tg.pos_ned_m == (9.0, 19.0, -1.0) and tg.yaw_rad is None


def test_px4_body_ned_rotates_velocity_and_ignores_position() -> None:
    tg = t("px4", FRAME_BODY_NED, IGNORE_YAW | IGNORE_YAW_RATE)
    assert tg.pos_ned_m is None
    assert tg.vel_ned_m_s == pytest.approx((0.0, 0.5, 0.0), abs=1e-12)  # forward = east
    assert tg.acc_ned_m_s2 == pytest.approx((0.0, 0.1, 0.0), abs=1e-12)


def test_px4_refuses_offset_frames_as_px4_does() -> None:
    with pytest.raises(FrameError, match="unsupported"):
        t("px4", FRAME_LOCAL_OFFSET_NED, 0)


def test_ardupilot_offset_and_body_frames() -> None:
    off = t("ardupilot", FRAME_LOCAL_OFFSET_NED, IGNORE_VEL | IGNORE_ACC | IGNORE_YAW)
    assert off.pos_ned_m == pytest.approx((11.0, 22.0, -4.0))
    for frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
        b = t("ardupilot", frame, 0)
        # 1 m forward, 2 m right of a vehicle facing east: 2 m south, 1 m east of it
        assert b.pos_ned_m == pytest.approx((8.0, 21.0, -4.0))
        assert b.vel_ned_m_s == pytest.approx((0.0, 0.5, 0.0), abs=1e-12)
        assert b.yaw_rad == pytest.approx(YAW + 0.3)  # relative to the heading


def test_bad_targets_are_refused_with_a_reason() -> None:
    with pytest.raises(FrameError, match="force"):
        t("px4", FRAME_LOCAL_NED, FORCE | IGNORE_POS | IGNORE_VEL)
    with pytest.raises(FrameError, match="non-finite position"):
        t("px4", FRAME_LOCAL_NED, IGNORE_VEL | IGNORE_ACC, pos=(math.nan, 0.0, 0.0))
    with pytest.raises(FrameError, match="ignores everything"):
        t("px4", FRAME_LOCAL_NED, IGNORE_POS | IGNORE_VEL | IGNORE_ACC | IGNORE_YAW | IGNORE_YAW_RATE)
    with pytest.raises(FrameError, match="frame 12"):
        t("ardupilot", 12, 0)


def test_a_yaw_rate_is_used_when_the_yaw_is_ignored_and_the_yaw_wins_otherwise() -> None:
    mask = IGNORE_POS | IGNORE_ACC | IGNORE_YAW  # MAVSDK's set_velocity_body: velocity + yaw rate
    for ap in ("px4", "ardupilot"):
        tg = target_from(
            ap,
            FRAME_BODY_NED,
            mask,
            (0.0, 0.0, 0.0),
            (1.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            0.0,
            vehicle_pos_ned_m=HERE,
            vehicle_q_wxyz=Q,
            vehicle_yaw_rad=YAW,
            ref_pos_ned_m=REF,
            yaw_rate_rad_s=0.5,
        )
        assert tg.yaw_rad is None and tg.yaw_rate_rad_s == 0.5
        assert tg.vel_ned_m_s == pytest.approx((0.0, 1.0, 0.0))  # forward = east
    only_rate = IGNORE_POS | IGNORE_VEL | IGNORE_ACC | IGNORE_YAW
    assert t("px4", FRAME_LOCAL_NED, only_rate).yaw_rate_rad_s == 0.0  # flown (not "ignores everything")
    assert t("px4", FRAME_LOCAL_NED, IGNORE_VEL | IGNORE_ACC).yaw_rate_rad_s is None  # yaw given: yaw wins
