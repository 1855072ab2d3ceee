"""The local flight record: a CSV of internal states per tick (the tlog of our traffic is
written by the link, see :class:`eso_offboard.link.mavlink.TlogWriter`)."""

from __future__ import annotations

import csv
import time
from pathlib import Path

from eso_offboard.runner.control import Command

COLUMNS = (
    "t_s",
    "tick",
    "state",
    "x_m",
    "y_m",
    "z_m",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "ref_x_m",
    "ref_y_m",
    "ref_z_m",
    "ref_vx_m_s",
    "ref_vy_m_s",
    "ref_vz_m_s",
    "sigma_x_m_s2",
    "sigma_y_m_s2",
    "sigma_z_m_s2",
    "fx_n",
    "fy_n",
    "fz_n",
    "qw",
    "qx",
    "qy",
    "qz",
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
        self.path = path
        self._f = open(path, "w", newline="")  # noqa: SIM115 - closed by close()
        self._w = csv.writer(self._f)
        self._w.writerow(COLUMNS)

    def write(self, tick: str, state: str, c: Command) -> None:
        r = c.ref
        self._w.writerow(
            (
                f"{c.t_s:.6f}",
                tick,
                state,
                *c.pos_ned_m,
                *c.vel_ned_m_s,
                *r.pos_ned_m,
                *r.vel_ned_m_s,
                *c.sigma_m_s2,
                *c.force_sat_ned_n,
                *c.q_wxyz,
                c.thrust,
            )
        )

    def close(self) -> None:
        self._f.close()
