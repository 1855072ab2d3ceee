"""``--dataset``: one Parquet table over many logs, partitioned by log, read as is by pandas,
polars and Dask; ``--scheduler``: the same work on a Dask cluster (two worker processes), the
same bytes out."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eso_offboard.cli import main

pa = pytest.importorskip("pyarrow")
pytest.importorskip("distributed")

DATA = Path(__file__).resolve().parents[1] / "data"
LOGS = [
    DATA / n
    for n in (
        "dronekit_flight_cut.tlog",
        "ardusub_no_position_cut.tlog",
        "px4_events_topics.ulg",
        "copter_sitl_cut.BIN",
    )
]


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    root = tmp_path_factory.mktemp("local")
    args = [
        "replay",
        *map(str, LOGS),
        "--out",
        str(root / "out"),
        "--dataset",
        str(root / "ds"),
        "--no-progress",
    ]
    assert main(args) == 3  # the no-position log
    return root


def test_one_partition_per_usable_log_with_the_csv_rows(local) -> None:
    ds = local / "ds"
    assert sorted(p.name for p in ds.iterdir()) == [
        "log_id=copter_sitl_cut",
        "log_id=dronekit_flight_cut",
        "log_id=px4_events_topics",
    ]
    assert not list(ds.rglob(".*"))  # no temporary part left
    summary = json.loads((local / "out" / "summary.json").read_text())["logs"]
    for s in summary:
        stem = Path(s["file"]).stem
        csv_rows = (local / "out" / f"{stem}.csv").read_text().count("\n") - 1 if s["status"] == "ok" else 0
        if s["status"] == "ok":
            assert s["outputs"]["dataset"] == {"partition": f"log_id={stem}", "rows": csv_rows}
        else:
            assert "dataset" not in s["outputs"]


def test_pandas_polars_and_dask_read_the_table_as_is(local) -> None:
    pd = pytest.importorskip("pandas")
    pl = pytest.importorskip("polars")
    dd = pytest.importorskip("dask.dataframe")
    ds = str(local / "ds")
    df = pd.read_parquet(ds)
    assert len(df) == 339 + 215 + 635
    assert set(df["log_id"].astype(str)) == {"dronekit_flight_cut", "px4_events_topics", "copter_sitl_cut"}
    need = {"pos_n_m", "vel_d_m_s", "q_w", "thrust", "accel_input_d_m_s2", "sigma_n_m_s2", "force_dist_d_N",
            "mass_kg", "mode", "armed", "vehicle", "format"}  # fmt: skip
    assert need <= set(df.columns)
    px4 = df[df["log_id"] == "px4_events_topics"]
    assert (px4["vehicle"] == "px4").all() and (px4["format"] == "ulog").all()
    assert (px4["force_dist_d_N"] - px4["mass_kg"] * px4["sigma_d_m_s2"]).abs().max() < 1e-9
    # the table agrees with the per-log CSV
    csv = pd.read_csv(local / "out" / "dronekit_flight_cut.csv")
    dk = df[df["log_id"] == "dronekit_flight_cut"].reset_index(drop=True)
    assert dk["sigma_e_m_s2"].tolist() == csv["sigma_e_m_s2"].tolist()
    assert dk["time_boot_ms"].tolist() == csv["time_boot_ms"].tolist()
    lazy = pl.scan_parquet(ds, hive_partitioning=True)
    counts = lazy.group_by("log_id").len().collect()
    assert (
        dict(zip(counts["log_id"].to_list(), counts["len"].to_list(), strict=True))["copter_sitl_cut"] == 635
    )
    assert len(dd.read_parquet(ds)) == len(df)


def test_jobs_and_a_two_worker_dask_cluster_give_the_same_bytes(local, tmp_path) -> None:
    from distributed import LocalCluster

    args = [*map(str, LOGS), "--no-progress"]
    jobs = tmp_path / "jobs"
    assert (
        main(["replay", *args, "--out", str(jobs / "out"), "--dataset", str(jobs / "ds"), "--jobs", "2"]) == 3
    )
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = tmp_path / "dask"
        code = main(["replay", *args, "--out", str(dask / "out"), "--dataset", str(dask / "ds"),
                     "--scheduler", cluster.scheduler_address])  # fmt: skip
    assert code == 3
    expected = _tree(local)
    assert _tree(jobs) == expected
    assert _tree(dask) == expected
