"""Replay throughput over an archive: logs/s for one process, a local process pool and a local
Dask cluster, against ``--jobs 1`` in the same run.

The archive: ``n`` logs (200; ``--quick``: 40) cycling over the five test cuts (tlog, DataFlash,
ULog, one without position), made by :mod:`synth_logs`. Each configuration runs the command's
own batch path (:func:`eso_offboard.replay.batch.replay_files`) the way a fleet analysis would:
``--dataset`` on, no PNGs. Figures:

- ``*_logs_per_s`` and ``*_ms_per_log``: wall time over the whole archive;
- ``pool2_speedup`` / ``dask2_speedup``: logs/s against ``jobs1`` (2 workers; the machine has 2
  cores shared with other work, so 2.0 is the ceiling);
- ``dask2_start_s``: starting the 2-worker ``LocalCluster`` (paid once per command), not in
  ``dask2_logs_per_s``; ``dask2_with_start_logs_per_s`` includes it.

Every configuration's outputs are compared byte for byte with ``jobs1``'s (an error otherwise).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from synth_logs import archive  # noqa: E402


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def run(quick: bool, n: int | None = None) -> dict[str, float]:
    """``n`` logs (default 200, ``quick`` 40)."""
    from eso_offboard.config import load_config
    from eso_offboard.replay.batch import replay_files

    n = n or (40 if quick else 200)
    cfg = load_config(None)
    figures: dict[str, float] = {"scale_logs": n}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        paths = [str(p) for p in archive(t / "archive", n)]

        def batch(name: str, **kw: object) -> float:
            out = t / name
            t0 = time.perf_counter()
            replay_files(paths, out / "out", cfg, plot=False, dataset=out / "ds", **kw)  # type: ignore[arg-type]
            return time.perf_counter() - t0

        base = batch("jobs1", jobs=1)
        figures["jobs1_logs_per_s"] = round(n / base, 2)
        figures["jobs1_ms_per_log"] = round(1000 * base / n, 1)
        pool = batch("pool2", jobs=2)
        figures["pool2_logs_per_s"] = round(n / pool, 2)
        figures["pool2_speedup"] = round(base / pool, 2)
        from distributed import LocalCluster

        t0 = time.perf_counter()
        with LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            start = time.perf_counter() - t0
            dask = batch("dask2", scheduler=cluster)
        figures["dask2_start_s"] = round(start, 2)
        figures["dask2_logs_per_s"] = round(n / dask, 2)
        figures["dask2_speedup"] = round(base / dask, 2)
        figures["dask2_with_start_logs_per_s"] = round(n / (dask + start), 2)
        ref = _tree(t / "jobs1")
        for name in ("pool2", "dask2"):
            if _tree(t / name) != ref:
                raise RuntimeError(f"{name}: outputs differ from jobs1's")
    return figures


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), indent=1))
