"""The local flight record: a CSV of internal states per sent setpoint (the tlog of our traffic
is written by the link, :class:`eso_offboard.link.mavlink.TlogWriter`). Both are best-effort
(:class:`eso_offboard.records.RecordFile`): recording never ends a flight."""

from __future__ import annotations

import time
from pathlib import Path

from eso_offboard.columns import QUAT, column, columns
from eso_offboard.core.loop import Setpoint
from eso_offboard.records import RecordFile

COLUMNS = (
    column("time", unit="s"),
    "tick",
    "state",
    *columns("pos", "m"),
    *columns("vel", "m_s"),
    *columns("ref_pos", "m"),
    *columns("ref_vel", "m_s"),
    *columns("sigma", "m_s2"),
    *columns("force_sat", "N"),
    *columns("q", axes=QUAT),
    "thrust",
)


def record_dir(base: Path, label: str) -> Path:
    """``base/YYYYmmdd-HHMMSS-label`` (wall time only names the folder)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = base / f"{stamp}-{label}"
    n = 1
    while path.exists():
        n += 1
        path = base / f"{stamp}-{label}-{n}"
    path.mkdir(parents=True)
    return path


class StateRecord:
    """``states.csv``: one row per sent setpoint (``t_s`` on the runner's monotonic clock)."""

    def __init__(self, path: Path) -> None:
        self.file = RecordFile(path)
        self.file.write((",".join(COLUMNS) + "\n").encode())

    def write(self, tick: str, state: str, c: Setpoint) -> None:
        r = c.ref
        assert r is not None
        values = (*c.pos_ned_m, *c.vel_ned_m_s, *r.pos_ned_m, *r.vel_ned_m_s, *c.sigma_m_s2,
                  *c.force_sat_ned_n, *c.q_wxyz, c.thrust)  # fmt: skip
        self.file.write(f"{c.t_s:.6f},{tick},{state},{','.join(map(repr, values))}\n".encode())

    def close(self) -> None:
        self.file.close()
