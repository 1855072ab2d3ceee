"""Replay peak memory against the log's size: synthetic 44 MB tlog, DataFlash and ULog logs.

The logs are made from the test cuts (:mod:`synth_logs`). Each is replayed by the real command
(``eso-offboard replay FILE --out DIR``, CSV and PNG) in a fresh subprocess, which reports its own
peak resident set (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) and the wall time. A baseline in
the same run: the peak of ``replay --help`` (the interpreter and the command's parser). The
target is a peak of at most 150 MB for the 44 MB tlog (``--quick``: 11 MB logs).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from synth_logs import big_dataflash, big_tlog, big_ulog  # noqa: E402

_CHILD = """
import json, resource, sys, time
from eso_offboard.cli import main
t0 = time.perf_counter()
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
dt = time.perf_counter() - t0
rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"rss_mb": rss_mb, "s": dt, "code": code}))
"""


def _peak(args: list[str]) -> dict[str, float]:
    r = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, check=False)
    last = r.stdout.strip().splitlines()[-1]
    return json.loads(last)


def run(quick: bool, size_mb: int | None = None) -> dict[str, float]:
    """Logs of ``size_mb`` MB (default 44, ``quick`` 11)."""
    size = (size_mb or (11 if quick else 44)) * 1_000_000
    label = f"{size // 1_000_000}mb"
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        base = _peak(["replay", "--help"])
        figures["help_rss_mb"] = round(base["rss_mb"], 1)
        for kind, make in (("tlog", big_tlog), ("bin", big_dataflash), ("ulg", big_ulog)):
            path = make(t / f"big.{kind}", size)
            res = _peak(["replay", str(path), "--out", str(t / f"out_{kind}"), "--no-progress"])
            figures[f"{kind}_{label}_file_mb"] = round(path.stat().st_size / 1e6, 1)
            figures[f"{kind}_{label}_rss_mb"] = round(res["rss_mb"], 1)
            figures[f"{kind}_{label}_over_help_mb"] = round(res["rss_mb"] - base["rss_mb"], 1)
            figures[f"{kind}_{label}_wall_s"] = round(res["s"], 2)
            figures[f"{kind}_{label}_exit"] = res["code"]
            path.unlink()
    figures["target_tlog_44mb_rss_mb"] = 150
    return figures


if __name__ == "__main__":
    print(json.dumps(run("--quick" in sys.argv), indent=1))
