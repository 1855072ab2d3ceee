"""Q2 against the disturbance phase: the paper helix (24) under the paper disturbance on the mock's
``realistic`` 2 kg quad, started at six phases of the disturbance relative to the (ramped) helix,
with the ESO, the same gains without it, and the mock autopilot's position controller tuned for
the vehicle (``eso_offboard_sitl.tuning``). Simulated time; RMS of the true position minus the
reference over the trajectory's second half, cm.

The paper's figures imply one phase (``eso_offboard.runner.mockflight.PAPER_PHASE_RAD``); a
deployment gets whichever the flight finds. Where the helix's acceleration and the disturbance
add up past what the 35 degree tilt limit allows, nothing can follow the reference.

    .venv/bin/python scripts/benchmarks/q2_phase.py [--autopilot px4|ardupilot] [--seed 1]
"""

from __future__ import annotations

import argparse
import math

from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner import mockflight
from eso_offboard_sitl.profile import load_profile
from eso_offboard_sitl.tuning import tuned_params

BASE = {"supervisor.engage": "auto", "supervisor.auto_arm": True, "supervisor.duration_s": 16.0}
PHASES = 6


def fly(phase_rad: float, autopilot: str, seed: int, **kw: object) -> float:
    over = kw.pop("over", {})
    saved = mockflight.PAPER_PHASE_RAD
    mockflight.PAPER_PHASE_RAD = phase_rad  # the gate the harness aligns the helix with
    try:
        cfg = load_config("default", {**BASE, **over})  # type: ignore[dict-item]
        r = run_simulated(mockflight.fly_mock(cfg, autopilot=autopilot, seed=seed, **kw))  # type: ignore[arg-type]
    finally:
        mockflight.PAPER_PHASE_RAD = saved
    return r.rms_pos_err_m if r.exit_code == 0 else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--autopilot", default="px4", choices=("px4", "ardupilot"))
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    tuned = tuned_params(a.autopilot, load_profile("realistic"))
    print(f"Q2 by disturbance phase, mock {a.autopilot}, seed {a.seed}: RMS cm")
    print(f"{'phase rad':>10}{'ESO':>9}{'no ESO':>9}{'tuned cascade':>15}")
    for k in range(PHASES):
        phase = mockflight.PAPER_PHASE_RAD + k * 2.0 * math.pi / PHASES
        eso = fly(phase, a.autopilot, a.seed)
        no_eso = fly(phase, a.autopilot, a.seed, over={"controller.use_disturbance_estimate": False})
        cascade = fly(phase, a.autopilot, a.seed, setpoint="position", params=tuned)
        mark = "  (the paper's)" if k == 0 else ""
        print(f"{phase:>10.2f}{eso * 100:>9.1f}{no_eso * 100:>9.1f}{cascade * 100:>15.1f}{mark}", flush=True)


if __name__ == "__main__":
    main()
