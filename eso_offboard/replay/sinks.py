"""Row sinks: where the replay's rows go, one row per accepted position sample.

A sink is opened with the column names, takes rows (lists, in the column order) and is closed
(committed) or aborted. :class:`ColumnSink` keeps the table in memory (the API and the tests),
:class:`CsvSink` streams it to ``<stem>.csv`` through a temporary file renamed when complete,
:class:`PlotSink` keeps only what the PNG draws, as packed float arrays.

CSV cells are written with ``repr`` for floats (the shortest round-trip form), so the same rows
give the same bytes.
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

from eso_offboard.replay.outputs import AtomicFile


class RowSink(Protocol):
    def open(self, names: Sequence[str]) -> None: ...
    def add(self, row: list[Any]) -> None: ...
    def close(self) -> None: ...
    def abort(self) -> None: ...


class ColumnSink:
    """The whole table in memory: ``columns[name]`` is a list per column."""

    def __init__(self) -> None:
        self.columns: dict[str, list[Any]] = {}
        self._cols: list[list[Any]] = []

    def open(self, names: Sequence[str]) -> None:
        self.columns = {n: [] for n in names}
        self._cols = list(self.columns.values())

    def add(self, row: list[Any]) -> None:
        for c, v in zip(self._cols, row, strict=True):
            c.append(v)

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


class CsvSink:
    """``path`` written through a temporary file in the same folder, renamed by :meth:`close`;
    the columns up to (not including) ``stop_at`` (default: all)."""

    _FLUSH_ROWS = 2048

    def __init__(self, path: Path, stop_at: str | None = None) -> None:
        self.path = path
        self.stop_at = stop_at
        self._n: int | None = None
        self._file: AtomicFile | None = None
        self._lines: list[str] = []

    def open(self, names: Sequence[str]) -> None:
        names = list(names)
        self._n = names.index(self.stop_at) if self.stop_at in names else None
        self._file = AtomicFile(self.path)
        self._file.write(",".join(names[: self._n]) + "\n")

    def add(self, row: list[Any]) -> None:
        lines = self._lines
        cells = row if self._n is None else row[: self._n]
        lines.append(",".join([repr(v) if type(v) is float else str(v) for v in cells]) + "\n")
        if len(lines) >= self._FLUSH_ROWS:
            self._flush()

    def _flush(self) -> None:
        if self._file is not None and self._lines:
            self._file.write("".join(self._lines))
        self._lines.clear()

    def close(self) -> None:
        self._flush()
        if self._file is not None:
            self._file.commit()
            self._file = None

    def abort(self) -> None:
        self._lines.clear()
        if self._file is not None:
            self._file.discard()
            self._file = None


PLOT_COLUMNS = ("elapsed_s", "segment", "pos_n_m", "pos_e_m", "pos_d_m", "force_dist_n_N", "force_dist_e_N",
                "force_dist_d_N", "armed")  # fmt: skip


class PlotSink:
    """The columns the PNG draws, as float arrays (8 bytes a value; ``armed`` "" becomes NaN)."""

    def __init__(self) -> None:
        self.columns: dict[str, array[float]] = {}
        self._pick: list[tuple[int, array[float]]] = []

    def open(self, names: Sequence[str]) -> None:
        self.columns = {n: array("d") for n in PLOT_COLUMNS}
        index = {n: i for i, n in enumerate(names)}
        self._pick = [(index[n], self.columns[n]) for n in PLOT_COLUMNS]

    def add(self, row: list[Any]) -> None:
        for i, col in self._pick:
            v = row[i]
            col.append(float(v) if v != "" else float("nan"))

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


class TeeSink:
    """Every row to each of ``sinks``."""

    def __init__(self, *sinks: RowSink) -> None:
        self.sinks = sinks

    def open(self, names: Sequence[str]) -> None:
        for s in self.sinks:
            s.open(names)

    def add(self, row: list[Any]) -> None:
        for s in self.sinks:
            s.add(row)

    def close(self) -> None:
        for s in self.sinks:
            s.close()

    def abort(self) -> None:
        for s in self.sinks:
            s.abort()
