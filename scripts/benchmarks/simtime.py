"""S6: simulated time (docs/quality.md S6): one 20 s flight in lockstep, on one core.

The paper helix on the default config against the mock (PX4, realistic profile, the paper's
disturbance, seed 1), 20 s of tracking after the take-off, in simulated time
(``eso_offboard.clock.run_simulated``), pinned to one processor, the imports warmed up first.
Prints the wall time of the flight (the best of three: a shared machine only ever adds), the
simulated time it covered and their ratio; then flies it twice more recording ``states.csv``,
``truth.csv`` and both tlogs, prints that wall time and whether the two runs' CSVs came out
byte for byte the same. Without ``--quick`` it also flies the same flight on the wall clock and
prints both RMS errors: the plant and the controller are the same, so they agree within noise.
``--matrix`` instead times the quick robustness matrix as it was when simulated time came
(4f47f9f: four classes, the quiet hover and the gust helix, four variants, seed 1; 32 flights in
two processes), which took 108-109 s on the wall clock then.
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
    r = run(fly_mock(load_config("default", over), seed=1, record_dir=record), simulated=simulated)
    if r.exit_code != 0:
        raise RuntimeError(f"flight failed: {r.messages}")
    return r


def _timed(record: Path | None):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    r = _fly(record, simulated=True)
    return time.perf_counter() - t0, r


def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for name in ("states.csv", "truth.csv"):
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def run(quick: bool) -> dict[str, float]:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    import eso_offboard_sitl.vehicle  # noqa: F401 - warm the imports (pymavlink's dialect)
    from eso_offboard.runner import mockflight  # noqa: F401

    flights = [_timed(None) for _ in range(3)]
    wall, r = min(flights, key=lambda f: f[0])
    flown = r.mock.sim_time()
    with tempfile.TemporaryDirectory() as tmp:
        recorded = [_timed(Path(tmp) / str(k)) for k in range(2)]
        same = _digest(Path(tmp) / "0") == _digest(Path(tmp) / "1")
    out = {
        "s6_flight_wall_s": round(wall, 3),
        "s6_flight_simulated_s": round(flown, 2),
        "s6_speedup": round(flown / wall, 1),
        "s6_recorded_flight_wall_s": round(min(w for w, _ in recorded), 3),
        "s6_identical_records": float(same),
        "s6_rms_simulated_m": round(r.rms_pos_err_m, 5),
    }
    if not quick:
        real = _fly(None, simulated=False)
        out["s6_rms_wall_clock_m"] = round(real.rms_pos_err_m, 5)
        out["s6_rms_ratio_simulated_over_wall"] = round(r.rms_pos_err_m / real.rms_pos_err_m, 3)
    return out


def matrix_of_4f47f9f() -> dict[str, float]:
    """Wall time of the 32 flights of 4f47f9f's quick matrix (module docstring), two processes."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import robustness as rb

    cells = [
        rb.Cell(v, sc, tr, var, 1)
        for v in ("micro", "quad250", "quad2kg", "hexa8kg")
        for sc, tr in rb.QUICK
        for var in ("holder", "no_eso", "linear", "cascade")
    ]
    t0 = time.perf_counter()
    rows = rb.fly_matrix(cells, jobs=2)
    wall = time.perf_counter() - t0
    failed = sum(r.get("rms_pos_err_m") is None for r in rows)
    return {
        "s6_matrix_flights": float(len(rows)),
        "s6_matrix_wall_s": round(wall, 1),
        "s6_matrix_failed": float(failed),
    }


if __name__ == "__main__":
    print(matrix_of_4f47f9f() if "--matrix" in sys.argv else run("--quick" in sys.argv))
