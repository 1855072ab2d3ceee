"""The column rule ``<quantity>_<axis>_<unit>`` (eso_offboard/columns.py) and the replay's tables."""

from __future__ import annotations

import re

import pytest

from eso_offboard.columns import BODY, QUAT, column, columns
from eso_offboard.replay.engine import BASE_COLUMNS, REFERENCE_COLUMNS, STATE_COLUMNS

_UNITS = ("m", "m_s", "m_s2", "rad", "rad_s", "deg", "s", "ms", "kg", "N")
_AXES = ("n", "e", "d", "x", "y", "z", "w")
_SCALARS = {"time_boot_ms", "boot", "segment", "event", "input", "mode", "armed", "cmd_thrust", "thrust"}


def test_column_names_are_built_from_their_parts() -> None:
    assert column("pos", "n", "m") == "pos_n_m" and column("sigma", "d", "m_s2") == "sigma_d_m_s2"
    assert column("time", unit="s") == "time_s" and column("q", "w") == "q_w"
    assert columns("vel", "m_s") == ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]
    assert columns("rate_body", "rad_s", BODY)[2] == "rate_body_z_rad_s"
    assert columns("q", axes=QUAT) == ["q_w", "q_x", "q_y", "q_z"]
    for bad in ("", "Pos", "pos-n", "pos n"):
        with pytest.raises(ValueError, match="lower-case words"):
            column(bad, "n", "m")


def test_every_replay_column_follows_the_rule() -> None:
    units = "|".join(_UNITS)
    axes = "|".join(_AXES)
    rule = re.compile(rf"^[a-z][a-z0-9_]*?(_({axes}))?(_({units}))?$")
    for name in BASE_COLUMNS + REFERENCE_COLUMNS + STATE_COLUMNS:
        assert rule.match(name), name
        if name not in _SCALARS:
            assert name.endswith(tuple(f"_{u}" for u in _UNITS)) or name.startswith("q_"), name
    assert "force_dist_n_N" in BASE_COLUMNS and "pos_n_m" in BASE_COLUMNS  # newton never reads as north
