"""The fleet dataset: one Parquet table over many logs, one row per accepted sample.

``DIR`` is a Hive-partitioned dataset, one partition per log: ``DIR/log_id=<stem>/part-0.parquet``,
which pandas (``pd.read_parquet(DIR)``), polars (``pl.scan_parquet(DIR, hive_partitioning=True)``)
and Dask (``dd.read_parquet(DIR)``) read as one table with a ``log_id`` column. Each partition is
written by the process that replayed its log, through a hidden temporary file renamed when
complete (readers skip names starting with ``.``), so the table never shows half a log and the
same log gives the same bytes whichever worker wrote it.

Columns follow :mod:`eso_offboard.columns`: the replay CSV's (time, position, velocity,
``sigma_*_m_s2`` the primary estimate, ``force_dist_*_N`` with ``mass_kg``, the input
``accel_input_*_m_s2`` and its source ``input``, residuals, ``mode``, ``armed``), the measured
attitude ``q_w q_x q_y q_z`` and the logged normalised ``thrust`` (NaN where the log has none),
and per log ``vehicle``, ``format`` and ``mass_kg`` (the mass the force is given with).
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from eso_offboard.replay.outputs import OutputError, commit_part

ROW_GROUP_ROWS = 32_768
_INT = {"time_boot_ms", "boot", "segment"}
_STR = {"event", "input", "mode"}
_LISTS = _STR | {"armed"}


def partition_dir(root: Path, log_id: str) -> Path:
    return root / f"log_id={log_id}"


class ParquetSink:
    """Rows of one log to ``root/log_id=<log_id>/part-0.parquet``, in row groups of
    :data:`ROW_GROUP_ROWS` (memory: one row group, packed)."""

    def __init__(self, root: Path, log_id: str, constants: dict[str, Any]) -> None:
        import pyarrow as pa

        self.pa = pa
        self.root, self.log_id = root, log_id
        self.constants = constants  # per-log columns: vehicle, format, mass_kg
        self.path = partition_dir(root, log_id) / "part-0.parquet"
        self.rows = 0
        self._writer: Any = None
        self._part: Path | None = None
        self._names: list[str] = []
        self._cols: list[Any] = []

    def _fresh(self) -> list[Any]:
        return [array("q") if n in _INT else [] if n in _LISTS else array("d") for n in self._names]

    def open(self, names: Sequence[str]) -> None:
        pa = self.pa
        self._names = list(names)
        fields = []
        for n in self._names:
            typ = (
                pa.int64()
                if n in _INT
                else pa.string()
                if n in _STR
                else pa.bool_()
                if n == "armed"
                else pa.float64()
            )
            fields.append(pa.field(n, typ))
        fields += [
            pa.field("vehicle", pa.string()),
            pa.field("format", pa.string()),
            pa.field("mass_kg", pa.float64()),
        ]
        self.schema = pa.schema(fields)
        self._cols = self._fresh()
        self._armed = self._names.index("armed")

    def add(self, row: list[Any]) -> None:
        for i, (c, v) in enumerate(zip(self._cols, row, strict=True)):
            if i == self._armed:
                c.append(bool(v) if v != "" else None)
            else:
                c.append(v)
        self.rows += 1
        if len(self._cols[0]) >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:
        import pyarrow.parquet as pq

        pa = self.pa
        n = len(self._cols[0])
        if n == 0:
            return
        arrays = [pa.array(c, type=f.type) for c, f in zip(self._cols, self.schema, strict=False)]
        arrays += [
            pa.array([self.constants["vehicle"]] * n, pa.string()),
            pa.array([self.constants["format"]] * n, pa.string()),
            pa.array([self.constants["mass_kg"]] * n, pa.float64()),
        ]
        table = pa.Table.from_arrays(arrays, schema=self.schema)
        try:
            if self._writer is None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._part = self.path.with_name(f".{self.path.name}.part")
                self._writer = pq.ParquetWriter(self._part, self.schema, compression="zstd")
            self._writer.write_table(table)
        except OSError as exc:
            self.abort()
            raise OutputError(exc.errno, f"cannot write {self.path}: {exc.strerror or exc}") from exc
        self._cols = self._fresh()

    def close(self) -> None:
        self._flush()
        if self._writer is None:
            return
        writer, part = self._writer, self._part
        self._writer = None
        assert part is not None
        try:
            writer.close()
        except OSError as exc:
            part.unlink(missing_ok=True)
            raise OutputError(exc.errno, f"cannot write {self.path}: {exc.strerror or exc}") from exc
        commit_part(part, self.path)

    def abort(self) -> None:
        self._cols = self._fresh() if self._names else []
        if self._writer is not None:
            try:
                self._writer.close()
            except OSError:
                pass
            self._writer = None
        if self._part is not None:
            self._part.unlink(missing_ok=True)
            try:
                self._part.parent.rmdir()  # only if empty: no other file of this log
            except OSError:
                pass
