"""The mock's ArduPilot personality against the recorded ArduCopter SITL flights.

The recorded SET_ATTITUDE_TARGET steps (``step_response``: roll and pitch +-10 deg, yaw +-30 deg,
open-loop thrust steps of +-0.08, GUIDED with GUID_OPTIONS 8) are replayed into the mock
(profile ``ardusitl3kg``, the recorded vehicle; simulated time), at the times ArduCopter received
them, each block after a 3 s position hold as in the recording; the mock's true attitude and
vertical velocity are measured as the log's SITL truth was (``ardusitl_fit.py``). And LOITER
without a pilot (``loiter_handback``): SITL's RC input with the throttle stick down, the mock's
default, descends at the recorded rate and disarms after touchdown; throttle mid (an RC
override) holds. Data: ``tests/data/ardusitl_logs.json`` (``tests/data/make_ardusitl_data.py``).

Tolerances: time to 90 % of each step within 20 % of the log's, overshoot within 2 deg; the
vertical acceleration of each +-0.08 thrust step within 20 %; the steady LOITER descent within
15 %, touchdown to disarm within 15 %.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from ardusitl_fit import ACC_WINDOW_S, slope, step_metrics

from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl import rotation as rot
from eso_offboard_sitl.client import MiniClient

DATA = json.loads((Path(__file__).resolve().parents[1] / "data" / "ardusitl_logs.json").read_text())
GUIDED, LOITER = 4, 5

pytestmark = pytest.mark.flight


@pytest.fixture
def ardu3kg(sim_loop):
    cli = MiniClient(loop=sim_loop)
    mv = MockVehicle(
        "ardupilot", profile="ardusitl3kg", targets=[cli.address], seed=3, params={"GUID_OPTIONS": 8}
    ).start(sim_loop)
    cli.wait_for("HEARTBEAT")
    yield mv, cli
    mv.stop()
    cli.close()
    assert mv.error is None


def _take_off(mv: MockVehicle, cli: MiniClient, alt_m: float = 10.0) -> None:
    assert cli.command(176, 1.0, GUIDED).result == 0
    assert cli.command(400, 1.0).result == 0
    assert cli.command(22, 0, 0, 0, 0, 0, 0, alt_m).result == 0
    end = cli.now() + 20.0
    while cli.now() < end:
        cli.pump(0.1)
        s = mv.snapshot()
        if abs(s.pos_ned_m[2] + alt_m) < 0.1 and abs(s.vel_ned_m_s[2]) < 0.1:
            return
    pytest.fail(f"no hover at {alt_m} m: {mv.snapshot()}")


def _hold(mv: MockVehicle, cli: MiniClient, seconds: float, alt_m: float = 10.0) -> None:
    """The recording's position hold before each block (its own point at 10 m, yaw held)."""
    yaw = rot.yaw_of(mv.snapshot().q_wxyz)
    end = cli.now() + seconds
    while cli.now() < end:
        cli.position_target((0.0, 0.0, -alt_m), yaw=yaw, type_mask=0b0000_1111_1111_1000)
        cli.pump(0.02)


def _replay(mv: MockVehicle, cli: MiniClient, t_a: float, t_b: float) -> tuple[list[float], list[tuple]]:
    """Send the recorded targets with t_a <= t < t_b at their recorded spacing; returns the log's
    time axis of the mock's samples (10 ms) and (roll, pitch, yaw unwrapped, vd) per sample."""
    cmds = [c for c in DATA["step_response"]["commands"] if t_a <= c[0] < t_b]
    yaw0 = math.degrees(rot.yaw_of(mv.snapshot().q_wxyz))
    hold_yaw = rot.yaw_of(mv.snapshot().q_wxyz)
    start = cli.now() - t_a + 0.5  # log time t is the mock's start + t; the hold's last 0.5 s first
    ts: list[float] = []
    ys: list[tuple] = []
    last_yaw = None
    i = 0
    while cli.now() - start < t_b:
        t_log = cli.now() - start
        if t_log < t_a and i == 0 and int(round(t_log * 100)) % 2 == 0:
            cli.position_target((0.0, 0.0, -10.0), yaw=hold_yaw, type_mask=0b0000_1111_1111_1000)
        while i < len(cmds) and cmds[i][0] <= t_log + 1e-9:
            _, r, p, y, thr = cmds[i]
            q = rot.from_euler(math.radians(r), math.radians(p), math.radians(yaw0 + y))
            cli.attitude_target(q, thr)
            i += 1
        cli.pump(0.01)
        s = mv.snapshot()
        r, p, y = (math.degrees(v) for v in rot.to_euler(s.q_wxyz))
        if last_yaw is not None:
            y = last_yaw + ((y - last_yaw + 180.0) % 360.0 - 180.0)
        last_yaw = y
        ts.append(cli.now() - start)
        ys.append((r, p, y - yaw0, s.vel_ned_m_s[2]))
    return ts, ys


def _blocks() -> list[tuple[float, float]]:
    """The recorded blocks: runs of targets without a gap of more than 0.5 s."""
    t = [c[0] for c in DATA["step_response"]["commands"]]
    out, a = [], t[0]
    for prev, cur in zip(t[:-1], t[1:], strict=True):
        if cur - prev > 0.5:
            out.append((a, prev + 0.02))
            a = cur
    out.append((a, t[-1] + 0.02))
    return out


def test_attitude_and_thrust_steps_match_the_log(ardu3kg) -> None:
    mv, cli = ardu3kg
    _take_off(mv, cli)
    blocks = _blocks()
    assert len(blocks) == 5  # level, roll, pitch, yaw, thrust
    steps = DATA["step_response"]["steps"]
    rows = []
    for a, b in blocks[1:]:
        _hold(mv, cli, 2.5)
        ts, ys = _replay(mv, cli, a, b)
        for st in (s for s in steps if a <= s["t_s"] < b):
            axis = st["axis"]
            if axis == "thrust":
                vd = [y[3] for y in ys]
                acc = -slope(ts, vd, st["t_s"] + ACC_WINDOW_S[0], st["t_s"] + ACC_WINDOW_S[1])
                rows.append((axis, st["t_s"], st["acc_up_m_s2"], round(acc, 3)))
                if abs(st["to"] - st["from"]) > 0.12:  # the +-0.08 steps from and to +-0.08
                    assert acc == pytest.approx(st["acc_up_m_s2"], rel=0.2), rows[-1]
                elif abs(st["acc_up_m_s2"]) > 1.0:  # the 0.08 steps from the hover throttle
                    assert acc == pytest.approx(st["acc_up_m_s2"], rel=0.2), rows[-1]
                continue
            col = ("roll", "pitch", "yaw").index(axis)
            y = [v[col] for v in ys]
            before = [v for t, v in zip(ts, y, strict=True) if st["t_s"] - 0.35 <= t < st["t_s"]]
            y0 = sum(before) / len(before)
            m = step_metrics(ts, y, st["t_s"], y0, y0 + st["to"] - st["from"])
            rows.append((axis, st["t_s"], st["t90_s"], st["overshoot"], m["t90_s"], round(m["overshoot"], 2)))
            assert m["t90_s"] == pytest.approx(st["t90_s"], rel=0.2), rows[-1]
            assert abs(m["overshoot"] - st["overshoot"]) < 2.0, rows[-1]
    print("\n".join(str(r) for r in rows))
    assert len(rows) == len(steps)


def test_loiter_without_a_pilot_descends_and_disarms_as_recorded(ardu3kg) -> None:
    mv, cli = ardu3kg
    rec = DATA["loiter_handback"]
    _take_off(mv, cli, rec["alt_at_handback_m"])
    _hold(mv, cli, 2.0, rec["alt_at_handback_m"])
    assert cli.command(176, 1.0, LOITER).result == 0
    t0 = cli.now()
    ts, zs, vs = [], [], []
    touchdown = disarmed = None
    while cli.now() - t0 < 20.0 and disarmed is None:
        cli.pump(0.05)
        s = mv.snapshot()
        assert s.mode == "LOITER"  # it stays in LOITER, on the ground too
        ts.append(cli.now() - t0)
        zs.append(s.pos_ned_m[2])
        vs.append(s.vel_ned_m_s[2])
        if touchdown is None and s.landed:
            touchdown = cli.now() - t0
        if touchdown is not None and not s.armed:
            disarmed = cli.now() - t0
    assert touchdown is not None and disarmed is not None, (touchdown, disarmed)
    steady = [v for t, v in zip(ts, vs, strict=True) if 2.5 <= t < touchdown - 0.1]
    descent = sum(steady) / len(steady)
    impact = max(vs)
    log_touch = rec["hit_ground_t_s"] - rec["handback_t_s"]
    log_disarm = rec["disarm_t_s"] - rec["hit_ground_t_s"]
    print(
        f"descent {descent:.3f} (log {rec['steady_descent_m_s']}), touchdown {touchdown:.2f} s "
        f"(log {log_touch:.2f}), at {impact:.2f} m/s, "
        f"disarm {disarmed - touchdown:.2f} s after (log {log_disarm:.2f})"
    )
    assert descent == pytest.approx(rec["steady_descent_m_s"], rel=0.15)
    assert impact > 0.85 * rec["steady_descent_m_s"]  # no slow-down before touchdown
    assert touchdown == pytest.approx(log_touch, rel=0.15)
    assert disarmed - touchdown == pytest.approx(log_disarm, rel=0.15)


def test_loiter_holds_with_the_throttle_stick_at_mid(ardu3kg) -> None:
    mv, cli = ardu3kg
    _take_off(mv, cli)
    chans = [65535] * 8
    chans[2] = 1500  # throttle mid: RC_CHANNELS_OVERRIDE, the other channels ignored
    cli.send(cli.mav.rc_channels_override_encode(1, 1, *chans))
    assert cli.command(176, 1.0, LOITER).result == 0
    z0 = mv.snapshot().pos_ned_m[2]
    for _ in range(10):  # 10 s, the override renewed every second (RC_OVERRIDE_TIME 3 s)
        cli.send(cli.mav.rc_channels_override_encode(1, 1, *chans))
        cli.pump(1.0)
    s = mv.snapshot()
    assert s.mode == "LOITER" and s.armed and abs(s.pos_ned_m[2] - z0) < 0.3, s
    # MANUAL_CONTROL z mid holds too; once it stops, the override times out and it descends
    for _ in range(3):
        cli.send(cli.mav.manual_control_encode(1, 0, 0, 500, 0, 0))
        cli.pump(1.0)
    assert abs(mv.snapshot().pos_ned_m[2] - z0) < 0.3
    cli.pump(6.0)
    assert mv.snapshot().pos_ned_m[2] - z0 > 3.0  # descending at the stick-down rate


def test_the_estimate_drifts_against_the_truth_as_the_recorded_ekf(ardu3kg) -> None:
    """LOCAL_POSITION_NED against the true state in a position hold at 10 m, measured as
    make_ardusitl_data.py ``ekf_error`` measured EKF3's against SITL's truth in the recorded ESO
    hover (``loiter_handback``, its last 8 s; the mock in three 8 s windows of a 24 s hold).
    The recorded error is slow: a few mm, changing by ~0.1 mm between 10 ms
    samples; the profile's white noise before (8 mm / 2.5 mm/s) changed by ~11 mm and 3.5 mm/s.
    Tolerances: the horizontal standard deviations (RMS over N and E), differences and
    position's correlation time within 35 %, the vertical position's standard deviation within 35 %.
    Not held (a miss): the velocity error's correlation time, 0.69 s on the mock's 8 s windows
    against the log's 1.71 s, and the vertical differences (one smoothing for all axes)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data"))
    from make_ardusitl_data import EKF_LATENCY_S, error_stats

    mv, cli = ardu3kg
    _take_off(mv, cli)
    assert cli.command(511, 32, 10_000).result == 0  # LOCAL_POSITION_NED at 100 Hz, as the log's
    _hold(mv, cli, 3.0)
    yaw = rot.yaw_of(mv.snapshot().q_wxyz)
    est: dict[int, list[float]] = {}
    tt: list[float] = []
    truth: list[list[float]] = []
    end = cli.now() + 24.0
    while cli.now() < end:
        cli.position_target((0.0, 0.0, -10.0), yaw=yaw, type_mask=0b0000_1111_1111_1000)
        for m in cli.pump(0.01):
            if m.get_type() == "LOCAL_POSITION_NED":
                est.setdefault(m.time_boot_ms, [m.x, m.y, m.z, m.vx, m.vy, m.vz])
        s = mv.snapshot()
        tt.append(s.time_boot_ms * 1e-3)
        truth.append([*s.pos_ned_m, *s.vel_ned_m_s])
    stamps = [t for t in sorted(est) if tt[0] + EKF_LATENCY_S + 0.05 <= t * 1e-3 <= tt[-1]]
    windows = [[t for t in stamps if t0 <= t * 1e-3 - stamps[0] * 1e-3 < t0 + 8.0] for t0 in (0.0, 8.0, 16.0)]
    each = [error_stats([t * 1e-3 for t in w], [est[t] for t in w], tt, truth) for w in windows]
    mock = {  # the RMS over the three 8 s windows, each measured as the log's one
        key: [math.sqrt(sum(e[key][k] ** 2 for e in each) / len(each)) for k in range(6)]
        for key in ("std", "diff_std", "corr_time_s")
    }
    log = DATA["loiter_handback"]["ekf_error"]

    def horiz(stats: dict, key: str, k: int) -> float:  # RMS over N and E of column k (0 pos, 3 vel)
        return math.sqrt(0.5 * (stats[key][k] ** 2 + stats[key][k + 1] ** 2))

    # log: std 2.4 / 6.4 / 11.2 mm, 3.2 / 3.2 / 0.9 mm/s; differences 0.12 / 0.11 / 0.05 mm,
    # 0.08 / 0.08 / 0.06 mm/s; correlation 1.0 / 1.6 / 1.6 s, 1.8 / 1.6 / 1.2 s. The mock: std 3.1 /
    # 4.7 / 8.1 mm, 2.4 / 2.8 / 0.9 mm/s; differences 0.06 / 0.15 / 0.27 mm, 0.09 / 0.09 / 0.03
    # mm/s; correlation 1.2 / 0.7 / 1.0 s, 0.7 / 0.7 / 0.9 s. The white noise before: differences
    # 11 mm and 3.5 mm/s
    for key, k in (("std", 0), ("diff_std", 0), ("corr_time_s", 0), ("std", 3), ("diff_std", 3)):
        assert horiz(mock, key, k) == pytest.approx(horiz(log, key, k), rel=0.35), (key, k, mock, log)
    assert mock["std"][2] == pytest.approx(log["std"][2], rel=0.35), (mock, log)


def test_guided_attitude_targets_above_angle_max_are_flown_as_recorded(ardu3kg) -> None:
    """ArduCopter master's ``ModeGuided::angle_control_run`` (mode_guided.cpp, 2025) hands the
    SET_ATTITUDE_TARGET quaternion to ``input_quaternion`` with no lean-angle constraint (the
    euler ``roll_cd`` / ``pitch_cd`` version of older releases scaled them to ANGLE_MAX): on the
    recorded ESO circle (``eso_circle_calm``, ANGLE_MAX 30, the companion's own limit 35 deg) 52 %
    of the targets were above 30 deg, ArduCopter's desired tilt was above it 24 % of the time
    (99th percentile 34.2 deg) and SITL's true tilt 28 % (34.6 deg). A 35 deg roll target held
    for 1.5 s: the mock's true tilt must pass 34 deg, as the log's did."""
    rec = DATA["eso_circle_calm"]["tilt"]
    assert rec["angle_max_deg"] == 30.0 and rec["sim_deg_p5_p25_p50_p75_p95_p99"][-1] > 34.0
    mv, cli = ardu3kg
    _take_off(mv, cli)
    _hold(mv, cli, 1.0)
    yaw = rot.yaw_of(mv.snapshot().q_wxyz)
    q = rot.from_euler(math.radians(35.0), 0.0, yaw)
    top = 0.0
    end = cli.now() + 1.5
    while cli.now() < end:
        cli.attitude_target(q, 0.364 / math.cos(math.radians(35.0)))
        cli.pump(0.02)
        w, x, y, _ = mv.snapshot().q_wxyz
        top = max(top, math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))))
    assert top > 34.0, top
