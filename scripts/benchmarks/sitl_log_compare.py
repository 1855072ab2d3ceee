"""The recorded ESO circle on a real ArduCopter SITL against the same flight on the mock.

The log (``eso_circle_calm``, ../shared/data/logs/ardupilot_sitl, README): eso-offboard flew the
circle (radius 5 m, 1 rad/s, 3 s ramp) for 30 s on ArduCopter SITL's 3 kg quad ``+`` with
``--config default --set vehicle.mass_kg=3 --set vehicle.hover_thrust=0.39``, GUID_OPTIONS 8,
take-off to 10 m. Here the same command flies the mock's ArduPilot personality on the profile
fitted to that vehicle (``ardusitl3kg``) in simulated time.

Like with like: the log was flown by the code of its day, and how that code dated the samples
decides its error on that link (ArduCopter SITL's TIMESYNC clock is not the one its samples are
stamped on; eso_offboard/core/loop.py, 3e59d6d). The first row therefore flies eso_offboard as
of ``LOG_CODE`` (git archive of that revision, in a subprocess, against today's mock): the last
revision whose sample dating is the log's (7c87aac's rule). The log's own revision (4f47f9f, the
last commit before the log's date, 2026-12-21 21:31 UTC) cannot fly today's mock in simulated
time (that came with 92bfd6c); what changed between them and can matter here: ArduPilot's angle
boost taken once (91d6dbe), time-scaling (40274a8: it does not slow this circle). The ratio
mock / log is of that row. The second row is today's code on the log's command (what a re-flight
would show; no log to compare), the third the class config made for the vehicle.

The figure compared is the one both records give alike: eso-offboard's own tracking error, its
estimate (each LOCAL_POSITION_NED as it arrived: the ``sample`` rows of states.csv) against its
reference, RMS over the 30 s of tracking. The log's figure is read from
``tests/data/ardusitl_logs.json`` (``tests/data/make_ardusitl_data.py`` computed it from the log's
states.csv; it also holds LOCAL_POSITION_NED of the recorder's link against the reference).
The mock's true position against the reference is printed beside it.

The circle takes 98 % of the 30 deg tilt budget (docs/mock.md): at the limit the lag along the path
is neutral, and the log's code keeps up on some seeds (1.4-1.6x the log at cdfc01e) and slips
behind the circle for good on others (metres), so the mean over seeds is the figure, and more
seeds than two (``--seeds 1,2,3,4,5,6,7,8``: about 5 s of processor time a flight). Rows two and three
fly the eso_offboard that is importable (the working tree's).

    .venv/bin/python scripts/benchmarks/sitl_log_compare.py [--seeds 1,2] [--duration 30] [--json]
        [--log-code REV | --no-log-code]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "ardusitl_logs.json"
LOG_CODE = "1b882a5"  # the last revision that dates samples as the log's code did (module docstring)
# the recorded command's settings (README flight 2), and the circle of the log
LOG_SETS: dict[str, Any] = {
    "vehicle.mass_kg": 3.0,
    "vehicle.hover_thrust": 0.39,
}
FLIGHT: dict[str, Any] = {
    "supervisor.engage": "auto",
    "supervisor.auto_arm": True,
    "supervisor.takeoff_alt_m": 10.0,
    "trajectory.kind": "circle",
    "trajectory.radius_m": 5.0,
    "trajectory.omega_rad_s": 1.0,
    "loop.ramp_s": 3.0,
}


def own_rms(states_csv: Path) -> float:
    """RMS of estimate minus reference over the engaged sample rows (as the log's figure)."""
    sq = []
    with states_csv.open() as f:
        for r in csv.DictReader(f):
            if r["state"] == "engaged" and r["tick"] == "sample":
                sq.append(sum((float(r[f"pos_{k}_m"]) - float(r[f"ref_pos_{k}_m"])) ** 2 for k in "ned"))
    return math.sqrt(sum(sq) / len(sq)) if sq else math.nan


def fly(config: str, sets: dict[str, Any], seed: int, duration_s: float) -> dict[str, float]:
    from eso_offboard.clock import run_simulated
    from eso_offboard.config import load_config
    from eso_offboard.runner import mockflight

    cfg = load_config(config, {**FLIGHT, **sets, "supervisor.duration_s": duration_s})
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp)
        flight = mockflight.fly_mock(
            cfg, autopilot="ardupilot", profile="ardusitl3kg", disturbance="none", seed=seed, record_dir=rec
        )
        r = run_simulated(flight)
        states = next(rec.rglob("states.csv"), None)
        own = own_rms(states) if states is not None else math.nan
    truth = [e for _, e, _ in r.errors]
    return {
        "exit": r.exit_code,
        "own_rms_m": own,
        "true_rms_m": math.sqrt(sum(e * e for e in truth) / len(truth)) if truth else math.nan,
    }


def fly_at(rev: str, config: str, sets: dict[str, Any], seed: int, duration_s: float) -> dict[str, float]:
    """:func:`fly` with eso_offboard as of git revision ``rev`` (today's mock, this script)."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "code.tar"
        git = ["git", "-C", str(ROOT), "archive", "-o", str(archive), rev, "eso_offboard", "configs"]
        subprocess.run(git, check=True)
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter="data")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([tmp, str(ROOT / "sitl")])}
        job = json.dumps([config, sets, seed, duration_s])
        out = subprocess.run(
            [sys.executable, __file__, "--worker", job], env=env, check=True, capture_output=True, text=True
        )
    return json.loads(out.stdout.strip().splitlines()[-1])


def row(name: str, runs: list[dict[str, float]], seeds: list[int], log_rms_m: float) -> dict[str, Any]:
    own = sum(x["own_rms_m"] for x in runs) / len(runs)
    return {
        "flight": name,
        "seeds": seeds,
        "exit": [x["exit"] for x in runs],
        "mock_own_rms_m": round(own, 4),
        "mock_own_rms_per_seed_m": [round(x["own_rms_m"], 4) for x in runs],
        "mock_true_rms_m": round(sum(x["true_rms_m"] for x in runs) / len(runs), 4),
        "log_own_rms_m": log_rms_m,
        "ratio": round(own / log_rms_m, 3),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--log-code", default=LOG_CODE, help="git revision of the log's code (first row)")
    ap.add_argument("--no-log-code", action="store_true", help="skip the row flown with the log's code")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:  # one flight, for fly_at
        print(json.dumps(fly(*json.loads(a.worker))))
        return {"worker": True}
    log = json.loads(DATA.read_text())["eso_circle_calm"]
    seeds = [int(s) for s in a.seeds.split(",")]
    rows = []
    if not a.no_log_code:
        runs = [fly_at(a.log_code, "default", LOG_SETS, s, a.duration) for s in seeds]
        name = f"as logged: the log's code ({a.log_code}) and command"
        rows.append(row(name, runs, seeds, log["own_rms_m"]))
    for name, config, sets in (("today's code, the log's command", "default", LOG_SETS),
                               ("today's code, class config ardusitl3kg", "ardusitl3kg", {})):  # fmt: skip
        runs = [fly(config, sets, s, a.duration) for s in seeds]
        rows.append(row(name, runs, seeds, log["own_rms_m"]))
    out = {"log": log, "rows": rows, "duration_s": a.duration}
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"log eso_circle_calm: own RMS {log['own_rms_m']:.4f} m (recorder's LOCAL_POSITION_NED "
              f"against the reference: {log['link_rms_m']:.4f} m), {log['engaged_s']} s")  # fmt: skip
        for r in rows:
            print(
                f"mock {r['flight']}: own RMS {r['mock_own_rms_m']:.4f} m (per seed "
                f"{r['mock_own_rms_per_seed_m']}; true {r['mock_true_rms_m']:.4f} m), ratio mock / log "
                f"{r['ratio']:.3f}, exit {r['exit']}, seeds {r['seeds']}"
            )
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
