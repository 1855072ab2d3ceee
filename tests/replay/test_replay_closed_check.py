"""Closed check (issue 5, item 4): a tlog recorded by the mock vehicle with a known disturbance,
replayed, gives sigma^ close to the true sigma in the mock's ground-truth CSV.

The flight: PX4 personality, realistic profile (50 Hz position with 1 cm / 5 cm/s noise, 0.1 s
attitude lag, 20 ms thrust lag), disturbance = the paper's tau_d plus a constant (3, -2, 1) N.
A 50 Hz in-test loop flies a hover at 2 m with the core's controller (23) *without* the
disturbance estimate, so the vehicle really feels the disturbance. The replay uses the default
config (paper gains), the logged ATTITUDE_TARGET thrust along the logged attitude.

Tolerance, over the airborne part after a 2 s warm-up (~7 s, ~350 samples), per axis:
|mean error| <= 0.15 m/s^2, RMS error <= 0.8 m/s^2, correlation >= 0.85. Measured when
written: mean error <= 0.04, RMS error 0.44-0.57 (true sigma RMS 1.4-2.2), correlation 0.93-0.97.
The RMS error is the paper-gain observer's noise and lag (~75 ms) on 5 cm/s velocity noise.

The flight runs in simulated time: the mock and the in-test loop step together on one event loop
(the tlog is stamped with the wall clock at start plus the flight's own time). The in-test loop
keeps a period of its own, 20 ms plus a seeded 0-2.5 ms (what it took on the wall clock): at
exactly 20 ms it would stay phase-locked to the autopilot's 50 Hz ATTITUDE_TARGET stream for the
whole flight, and the replay's z error depends on that phase (0.43-0.95 m/s^2 RMS over 0-19 ms);
on two clocks, as in flight, the phase sweeps.
"""

from __future__ import annotations

import asyncio
import csv
import random
from pathlib import Path

import numpy as np
import pytest

from eso_offboard.config import load_config
from eso_offboard.core.saturation import saturate_force
from eso_offboard.core.setpoint import attitude_thrust_from_force
from eso_offboard.core.trajectories import Hover
from eso_offboard.factory import build_controller, build_limits, build_thrust_model
from eso_offboard.replay.engine import replay
from eso_offboard.replay.readers import read_log
from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl.client import MiniClient

DISTURBANCE = {"paper": True, "constant_n": [3.0, -2.0, 1.0]}

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def _fly(loop: asyncio.AbstractEventLoop, record_dir: Path, offboard_s: float, jitter_s: float) -> None:
    cfg = load_config(None, {"controller.use_disturbance_estimate": False})
    ctrl, model = build_controller(cfg), build_thrust_model(cfg)
    limits = build_limits(cfg, model)
    ref = Hover(origin_ned_m=(0.0, 0.0, -2.0)).sample(0.0)
    cli = MiniClient(loop=loop)
    mv = MockVehicle("px4", targets=[cli.address], seed=3, record_dir=record_dir, disturbance=DISTURBANCE)
    mv.start(loop)
    try:
        cli.wait_for("HEARTBEAT")
        cli.wait_for("LOCAL_POSITION_NED")  # PX4 arms once it has a position estimate
        assert cli.command(511, 83.0, 20_000.0).result == 0  # ATTITUDE_TARGET at 50 Hz in the log
        assert cli.command(400, 1.0).result == 0  # arm

        rng = random.Random(1)

        def fly_for(seconds: float) -> None:
            end = cli.now() + seconds
            while cli.now() < end:
                lp = cli.last.get("LOCAL_POSITION_NED")
                q, thrust = (1.0, 0.0, 0.0, 0.0), 0.3
                if lp is not None:
                    f = ctrl.force_ned_n((lp.x, lp.y, lp.z), (lp.vx, lp.vy, lp.vz), ref, (0.0, 0.0, 0.0))
                    q, thrust = attitude_thrust_from_force(saturate_force(f, limits), 0.0, model)
                cli.attitude_target(q, thrust)
                cli.pump(0.02 + rng.uniform(0.0, jitter_s))

        fly_for(1.2)  # PX4 wants the setpoint stream for 1 s before OFFBOARD
        assert cli.command(176, 1.0, 6.0).result == 0
        fly_for(offboard_s)
    finally:
        mv.stop()
        cli.close()
    assert mv.error is None


def _replay_errors(record_dir: Path) -> tuple[np.ndarray, np.ndarray, list[float], str]:
    """Replay ``record_dir/mock.tlog``; per axis the |mean| and RMS of sigma^ - sigma over the
    airborne part after a 2 s warm-up, the correlation, and a message with all of them."""
    data = read_log(record_dir / "mock.tlog")
    # the replay is told the mock's motor lag (realistic: 50 ms): the logged command does not show it
    result = replay(data, load_config(None, {"observer.holder.input_lag_s": 0.05}))
    s = result.summary
    assert s["status"] == "ok" and s["source"] == "1:1" and s["vehicle"] == "px4"
    assert s["thrust"]["source"] == "ATTITUDE_TARGET.thrust" and s["integrity"]["issue_counts"] == {}
    assert s["position_samples"]["rejected"] == {}

    rows = list(csv.DictReader((record_dir / "truth.csv").open()))
    t_true = np.array([float(r["time_boot_ms"]) for r in rows])
    sig_true = np.array([[float(r[f"sigma_{a}_m_s2"]) for a in "xyz"] for r in rows])
    ground = np.array([float(r["on_ground"]) for r in rows])
    c = result.columns
    t = np.array(c["time_boot_ms"], dtype=float)
    est = np.array([c["sigma_n_m_s2"], c["sigma_e_m_s2"], c["sigma_d_m_s2"]]).T
    true = np.array([np.interp(t, t_true, sig_true[:, k]) for k in range(3)]).T
    airborne = np.interp(t, t_true, ground) < 0.5
    window = airborne & (t >= t[airborne][0] + 2000.0)
    assert window.sum() >= 250
    err = est[window] - true[window]
    mean_err, rms_err = np.abs(err.mean(axis=0)), np.sqrt((err**2).mean(axis=0))
    corr = [float(np.corrcoef(est[window][:, k], true[window][:, k])[0, 1]) for k in range(3)]
    true_rms = np.sqrt((true[window] ** 2).mean(axis=0))
    msg = f"mean err {mean_err}, rms err {rms_err}, corr {corr}, true rms {true_rms}"
    return mean_err, rms_err, corr, msg


def test_replayed_mock_flight_recovers_the_true_disturbance(tmp_path, sim_loop) -> None:
    _fly(sim_loop, tmp_path, offboard_s=9.0, jitter_s=0.0025)
    mean_err, rms_err, corr, msg = _replay_errors(tmp_path)
    assert np.all(mean_err <= 0.15), msg
    assert np.all(rms_err <= 0.8), msg
    assert min(corr) >= 0.85, msg
    print(msg)  # the measured figures, for the report (pytest -s)


@pytest.mark.xfail(
    strict=True,
    reason="the replay takes the log in arrival order: inputs logged after a position's measurement "
    "but before its arrival (20-30 ms later) count toward that position's interval",
)
def test_the_replay_is_as_good_when_the_setpoints_keep_one_phase(tmp_path, sim_loop) -> None:
    """The same flight with the in-test loop at exactly 20 ms, phase-locked to the mock's 50 Hz
    ATTITUDE_TARGET stream at the offset where the log is exact (each logged thrust is the one
    applied, at the same instant): the replay's z error is 0.95 m/s^2 RMS (correlation 0.83),
    against 0.52 (0.94) when the phase sweeps."""
    _fly(sim_loop, tmp_path, offboard_s=9.0, jitter_s=0.0)
    _, rms_err, corr, msg = _replay_errors(tmp_path)
    assert np.all(rms_err <= 0.8) and min(corr) >= 0.85, msg
