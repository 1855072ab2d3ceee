"""docs/quality.md S4: tlog replay throughput against a bare ``pymavlink.mavutil`` pass, same run.

Files: the two tlog cuts in ``tests/data`` (real logs: ArduCopter MAVLink 1 with bad CRCs and a
truncated tail, ArduSub MAVLink 2), so the figure is reproducible from the repository alone.

- baseline: ``mavutil.mavlink_connection(path, robust_parsing=True)`` and ``recv_msg()`` until
  the end (robust parsing: the files have bad-CRC frames), counting the complete messages;
- replay: what ``eso-offboard replay --no-plot`` does per log: read (framing, CRC check of every
  frame, decoding the replay's message types), source selection, the gate and the Hölder ESO
  over every position sample, the summary, and writing the CSV (streamed to a temporary file
  renamed when complete, in a temporary directory).

messages/s = complete messages in the file / wall time (``time.perf_counter``). Runs alternate
(baseline, replay, baseline, ...) and the medians are compared, so load on the shared machine
hits both alike. ``s4_ratio`` is the smaller of the two files' ratios; the target is >= 0.7.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FILES = (ROOT / "tests/data/dronekit_flight_cut.tlog", ROOT / "tests/data/ardusub_small_cut.tlog")


def _mavutil_pass(path: Path) -> int:
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
    n = 0
    while (msg := conn.recv_msg()) is not None:
        if msg.get_type() != "BAD_DATA":
            n += 1
    conn.close()
    return n


def _replay_pass(path: Path, out: Path) -> int:
    from eso_offboard.config import load_config
    from eso_offboard.replay.engine import STATE_COLUMNS, replay
    from eso_offboard.replay.readers import read_log
    from eso_offboard.replay.sinks import CsvSink

    data = read_log(path)
    sink = CsvSink(out / f"{path.stem}.csv", stop_at=STATE_COLUMNS[0])
    replay(data, load_config(None), sink)
    sink.close()
    return data.info.messages


def run(quick: bool) -> dict[str, float]:
    os.environ["MAVLINK20"] = "1"
    reps = 3 if quick else 7
    figures: dict[str, float] = {}
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for path in FILES:
            _mavutil_pass(path)  # warm imports and caches for both
            _replay_pass(path, out)
            base, rep = [], []
            n_base = n_rep = 0
            for _ in range(reps):
                t0 = time.perf_counter()
                n_base = _mavutil_pass(path)
                t1 = time.perf_counter()
                n_rep = _replay_pass(path, out)
                t2 = time.perf_counter()
                base.append(t1 - t0)
                rep.append(t2 - t1)
            if n_base != n_rep:
                raise RuntimeError(f"{path.name}: mavutil found {n_base} messages, the replay kept {n_rep}")
            key = path.stem.split("_")[0]
            mb, mr = n_base / statistics.median(base), n_rep / statistics.median(rep)
            figures[f"s4_{key}_mavutil_msgs_per_s"] = round(mb)
            figures[f"s4_{key}_replay_msgs_per_s"] = round(mr)
            figures[f"s4_{key}_ratio"] = round(mr / mb, 3)
            ratios.append(mr / mb)
    figures["s4_ratio"] = round(min(ratios), 3)
    figures["s4_target_ratio"] = 0.7
    return figures
