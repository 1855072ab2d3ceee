"""Trajectories: analytic derivatives against finite differences, the paper's helix, waypoints."""

import math

import pytest

from eso_offboard.core.trajectories import (
    Circle,
    FigureEight,
    Helix,
    Hover,
    TrajectoryConfig,
    Waypoints,
    anchored,
    trajectory_from_config,
)

ALL = [
    Helix(),
    Helix(radius_m=2.0, omega_rad_s=0.7, climb_rate_m_s=-0.2, origin_ned_m=(1.0, 2.0, -3.0), start_s=1.0),
    Circle(radius_m=3.0, omega_rad_s=0.4),
    FigureEight(size_x_m=4.0, size_y_m=2.0, omega_rad_s=0.6, origin_ned_m=(0.0, 0.0, -2.0)),
    Waypoints(points_ned_m=((0, 0, -1), (3, 0, -1), (3, 4, -2), (0, 0, -1)), max_speed_m_s=2.0, hold_s=0.5),
    Hover(origin_ned_m=(1.0, -1.0, -2.0)),
]


@pytest.mark.parametrize("traj", ALL, ids=lambda t: type(t).__name__)
def test_velocity_and_acceleration_are_derivatives_of_position(traj):
    h = 1e-5
    t_end = min(traj.duration_s, 15.0) + traj.start_s
    k = 0
    t = traj.start_s + 0.0137
    while t < t_end - h:
        s0, sm, sp = traj.sample(t), traj.sample(t - h), traj.sample(t + h)
        for i in range(3):
            assert (sp.pos_ned_m[i] - sm.pos_ned_m[i]) / (2 * h) == pytest.approx(s0.vel_ned_m_s[i], abs=1e-5)
            assert (sp.vel_ned_m_s[i] - sm.vel_ned_m_s[i]) / (2 * h) == pytest.approx(
                s0.acc_ned_m_s2[i], abs=1e-4
            )
        t += 0.173
        k += 1
    assert k > 5


def test_helix_is_eq_24():
    h = Helix()
    for t in (0.0, 0.5, 3.0, 17.2):
        s = h.sample(t)
        assert s.pos_ned_m == pytest.approx((5 * math.cos(t), 5 * math.sin(t), -0.5 * t))
        assert s.vel_ned_m_s == pytest.approx((-5 * math.sin(t), 5 * math.cos(t), -0.5))
        assert s.acc_ned_m_s2 == pytest.approx((-5 * math.cos(t), -5 * math.sin(t), 0.0))
    assert h.duration_s == math.inf


def test_anchored_start_and_hold_before_start():
    h = anchored(Helix(), (10.0, -2.0, -5.0), 3.0)
    s = h.sample(3.0)
    assert s.pos_ned_m == pytest.approx((10.0, -2.0, -5.0))
    assert h.sample(1.0).pos_ned_m == pytest.approx((10.0, -2.0, -5.0))
    assert h.sample(1.0).vel_ned_m_s == (0.0, 0.0, 0.0)
    assert h.sample(3.5).pos_ned_m[2] == pytest.approx(-5.0 - 0.25)


def test_waypoints_rest_at_each_point_and_respect_limits():
    pts = ((0.0, 0.0, -1.0), (3.0, 0.0, -1.0), (3.0, 4.0, -2.0))
    w = Waypoints(points_ned_m=pts, max_speed_m_s=1.5, max_accel_m_s2=0.8, hold_s=1.0)
    seg = w._seg_s
    t = 0.0
    for i, T in enumerate(seg):
        t += T
        s = w.sample(t)
        assert s.pos_ned_m == pytest.approx(pts[i + 1], abs=1e-9)
        assert s.vel_ned_m_s == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
        t += 1.0
    assert w.duration_s == pytest.approx(t)
    assert w.sample(t + 100).pos_ned_m == pts[-1]
    peak_v = max(math.hypot(*w.sample(k * 0.01).vel_ned_m_s) for k in range(int(w.duration_s / 0.01)))
    peak_a = max(math.hypot(*w.sample(k * 0.01).acc_ned_m_s2) for k in range(int(w.duration_s / 0.01)))
    assert peak_v <= 1.5 * (1 + 1e-3) and peak_a <= 0.8 * (1 + 1e-3)
    assert peak_v > 1.0  # the limits are used, not just respected
    with pytest.raises(ValueError, match="at least one point"):
        Waypoints(points_ned_m=())


def test_built_from_config():
    cfg = TrajectoryConfig(
        kind="circle", radius_m=2.0, omega_rad_s=0.5, origin_ned_m=(0.0, 0.0, -3.0), yaw_deg=90
    )
    t = trajectory_from_config(cfg)
    assert isinstance(t, Circle)
    s = t.sample(0.0)
    assert s.pos_ned_m == pytest.approx((2.0, 0.0, -3.0)) and s.yaw_rad == pytest.approx(math.pi / 2)
    assert isinstance(trajectory_from_config(TrajectoryConfig()), Helix)
    assert isinstance(trajectory_from_config(TrajectoryConfig(kind="hover")), Hover)
    assert isinstance(trajectory_from_config(TrajectoryConfig(kind="figure_eight")), FigureEight)
    wp = trajectory_from_config(TrajectoryConfig(kind="waypoints", points_ned_m=((0, 0, 0), (1, 1, -1))))
    assert isinstance(wp, Waypoints) and wp.sample(1e6).pos_ned_m == (1.0, 1.0, -1.0)


def test_the_fence_look_ahead_is_bounded_and_still_finds_a_late_exit() -> None:
    """The runner checks the whole trajectory against the fence when tracking starts, on its event
    loop: an hour is looked at in at most 1000 samples (at 50 ms it held the loop 0.2 s, as long
    as a stale estimate), and a climb that leaves the 30 m fence after 50 min is still found."""
    from eso_offboard.core.fence import Fence, FenceConfig, FencedTrajectory
    from eso_offboard.core.trajectories import TrajectorySample

    class Climb:
        calls = 0

        def sample(self, t_s: float) -> TrajectorySample:
            Climb.calls += 1
            return TrajectorySample((0.0, 0.0, -2.0 - t_s / 100.0), (0.0, 0.0, -0.01), (0.0, 0.0, 0.0), 0.0)

    fenced = FencedTrajectory(Climb(), Fence(FenceConfig(), (0.0, 0.0, 0.0)))
    t = fenced.leaves(0.0, 3600.0)
    assert Climb.calls <= 1001
    assert t is not None and 2800.0 <= t <= 2800.0 + 3.6  # 30 m at 28 m above the start
    Climb.calls = 0
    assert fenced.leaves(0.0, 20.0) is None and Climb.calls == 401  # short ones as before: every 50 ms
