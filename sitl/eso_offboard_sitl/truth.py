"""Ground-truth records of a mock flight: a tlog of the link and a CSV of the true state.

``mock.tlog``: every MAVLink frame the mock sent (when it actually left, after outgoing packet
faults) and every datagram it processed (after incoming faults), each prefixed with an 8-byte
big-endian timestamp in microseconds (the format ``pymavlink.mavutil`` reads): the wall clock at
start plus the vehicle's time, so a flight in simulated time reads at its own pace.

``truth.csv``: one row per ``1 / truth_rate_hz`` of simulated time. Columns:

- ``t_s``: seconds since the mock started; ``time_boot_ms``: the vehicle clock the MAVLink
  messages carry (restarts on an injected reboot). Both are the vehicle's clock, so a flight in
  simulated time gives the same rows, byte for byte, on every run.
- ``dist_t_s``: the disturbance time ``t`` (seconds since the latest arming; 0 while disarmed,
  when there is no external force) at which the row's ``tau_d`` was evaluated: the row holds the
  state at ``t_s`` after a physics step that applied that force.
- ``x,y,z_m``, ``vx,vy,vz_m_s``, ``ax,ay,az_m_s2``: true position/velocity/acceleration, NED.
- ``qw,qx,qy,qz``: true attitude; ``thrust_n``: realised rotor force.
- ``tau_d_{x,y,z}_n``: disturbance force tau_d; ``sigma_{x,y,z}_m_s2``: true sigma.
  ``sigma = (tau_d - C mu) / M`` (paper (7)) is everything acting on the vehicle
  except gravity, the realised rotor thrust and ground reaction, per unit mass: the external
  force (paper, constant, gusts) plus all aerodynamic drag (linear and quadratic, relative to
  the wind). ``tau_d`` is defined as ``M sigma + C mu`` so the identity holds exactly; with
  neither wind nor quadratic drag it is exactly the external force. Errors of the commanded
  thrust scale (hover thrust, motor curve) are *not* in sigma: they are in ``thrust_n``.
- ``armed``, ``custom_mode``, ``mode``, ``on_ground``.
"""

from __future__ import annotations

import csv
import struct
from pathlib import Path
from typing import IO, Any

COLUMNS = (
    "t_s",
    "time_boot_ms",
    "dist_t_s",
    "x_m",
    "y_m",
    "z_m",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "ax_m_s2",
    "ay_m_s2",
    "az_m_s2",
    "qw",
    "qx",
    "qy",
    "qz",
    "thrust_n",
    "tau_d_x_n",
    "tau_d_y_n",
    "tau_d_z_n",
    "sigma_x_m_s2",
    "sigma_y_m_s2",
    "sigma_z_m_s2",
    "armed",
    "custom_mode",
    "mode",
    "on_ground",
)


class Recorder:
    """Writes ``mock.tlog`` and ``truth.csv`` into ``record_dir``."""

    def __init__(self, record_dir: str | Path) -> None:
        self.dir = Path(record_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.tlog_path = self.dir / "mock.tlog"
        self.csv_path = self.dir / "truth.csv"
        self._tlog: IO[bytes] = open(self.tlog_path, "wb")  # noqa: SIM115 - closed in close()
        self._csv_file: IO[str] = open(self.csv_path, "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(COLUMNS)
        self._pack = struct.Struct(">Q").pack

    def frame(self, data: bytes, unix_s: float) -> None:
        """One frame stamped with ``unix_s`` (the wall clock at start plus the vehicle's time)."""
        self._tlog.write(self._pack(int(unix_s * 1e6)) + data)

    def row(self, values: tuple[Any, ...]) -> None:
        self._csv.writerow(values)

    def close(self) -> None:
        for f in (self._tlog, self._csv_file):
            if not f.closed:
                f.flush()
                f.close()
