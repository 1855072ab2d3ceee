"""S6: simulated time (docs/quality.md S6): one 20 s flight in lockstep, on one core.

The paper helix on the default config against the mock (PX4, realistic profile, the paper's
disturbance, seed 1), 20 s of tracking after the take-off, in simulated time
(``eso_offboard.clock.run_simulated``), pinned to one processor. Prints the wall time of the
flight (the imports are warmed up first), the simulated time it covered and their ratio; then
flies it again and says whether ``states.csv`` and ``truth.csv`` came out byte for byte the same.
Without ``--quick`` it also flies the same flight on the wall clock and prints both RMS errors:
the plant and the controller are the same, so they agree within noise.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

DURATION_S = 20.0


def _fly(record: Path | None, simulated: bool):  # type: ignore[no-untyped-def]
    from eso_offboard.clock import run
    from eso_offboard.config import load_config
    from eso_offboard.runner.mockflight import fly_mock

    over = {"supervisor.engage": "auto", "supervisor.auto_arm": True, "supervisor.duration_s": DURATION_S}
    return run(fly_mock(load_config("default", over), seed=1, record_dir=record), simulated=simulated)


def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for name in ("states.csv", "truth.csv"):
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def run(quick: bool) -> dict[str, float]:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    import eso_offboard_sitl.vehicle  # noqa: F401 - warm the imports (pymavlink's dialect)
    from eso_offboard.runner import mockflight  # noqa: F401

    with tempfile.TemporaryDirectory() as tmp:
        walls, digests = [], []
        for k in range(2):
            t0 = time.perf_counter()
            r = _fly(Path(tmp) / str(k), simulated=True)
            walls.append(time.perf_counter() - t0)
            if r.exit_code != 0:
                raise RuntimeError(f"simulated flight failed: {r.messages}")
            digests.append(_digest(Path(tmp) / str(k)))
        flown = r.mock.sim_time()
        out = {
            "s6_flight_wall_s": round(min(walls), 3),
            "s6_flight_simulated_s": round(flown, 2),
            "s6_speedup": round(flown / min(walls), 1),
            "s6_identical_records": float(digests[0] == digests[1]),
            "s6_rms_simulated_m": round(r.rms_pos_err_m, 5),
        }
    if not quick:
        real = _fly(None, simulated=False)
        out["s6_rms_wall_clock_m"] = round(real.rms_pos_err_m, 5)
        out["s6_rms_ratio_simulated_over_wall"] = round(r.rms_pos_err_m / real.rms_pos_err_m, 3)
    return out


if __name__ == "__main__":
    print(run("--quick" in sys.argv))
