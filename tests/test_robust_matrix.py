"""A reduced robustness matrix against the mock, each cell asserted as issue 9 point 2 states it.

Flies ``scripts/benchmarks/robustness.py`` cells (PX4 personality, the class config per vehicle,
no paper-phase alignment), each in simulated time on an event loop of its own (``rb.fly_one``),
so a row is the same as the benchmark's for that cell: the Hölder ESO at most half the error of the same
controller without it where a disturbance is present, below the mock's PX4-style cascade, within
10 % of the class's linear ESO, and below 2 mm RMS in the quiet hover.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from benchmarks import robustness as rb  # noqa: E402


def _fly(cells: list[rb.Cell]) -> list[dict]:
    """One after the other, each on its own simulated-time loop (its row depends on its cell only)."""
    return [rb.fly_one(c) for c in cells]


@pytest.mark.timeout(150)
@pytest.mark.parametrize(
    ("vehicle", "scenario", "trajectory"),
    [("micro", "gusts", "helix"), ("hexa8kg", "payload", "hover")],
)
def test_disturbed_cell_beats_every_baseline(vehicle: str, scenario: str, trajectory: str) -> None:
    rows = _fly(rb.cells_for((vehicle,), ((scenario, trajectory),), rb.VARIANTS, (1,)))
    for r in rows:
        assert r["rms_pos_err_m"] is not None, r
    (v,) = rb.verdicts(rows)
    assert not v["failed"], (v, rows)


@pytest.mark.timeout(120)
def test_quiet_hover_settles_below_2_mm_on_every_class() -> None:
    rows = _fly(rb.cells_for(rb.VEHICLES, (("quiet", "hover"),), ("holder",), (1,)))
    for r in rows:
        assert r["rms_pos_err_m"] is not None and r["rms_pos_err_m"] < rb.SETTLED_M, r


def test_saved_runs_are_judged_together_and_a_flight_counts_once(tmp_path: Path) -> None:
    """``--judge``: the seeds of two saved runs are averaged per cell; the same flight in a later
    file replaces the earlier one, and a file that is not a run is named."""
    import json

    def row(seed: int, variant: str, rms: float) -> dict:
        return {"vehicle": "micro", "scenario": "wind", "trajectory": "hover", "variant": variant,
                "seed": seed, "rms_pos_err_m": rms}  # fmt: skip

    a, b, bad = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "bad.json"
    a.write_text(json.dumps({"cells": [row(1, "holder", 0.02), row(1, "no_eso", 0.03)]}))
    b.write_text(json.dumps({"cells": [row(2, "holder", 0.00), row(2, "no_eso", 0.05)]}))
    (v,) = rb.verdicts(rb.saved_rows([a, b]))
    assert v["holder_rms_m"] == pytest.approx(0.01) and v["vs_no_eso"] == pytest.approx(0.25)
    assert v["failed"] == []  # 0.01 <= 0.5 * 0.04, where seed 1 alone fails
    assert rb.verdicts(rb.saved_rows([a]))[0]["failed"] == ["half of no_eso"]
    again = tmp_path / "again.json"  # seed 1's holder flight flown again
    again.write_text(json.dumps({"cells": [row(1, "holder", 0.04)]}))
    (v,) = rb.verdicts(rb.saved_rows([a, b, again]))
    assert v["holder_rms_m"] == pytest.approx(0.02) and len(rb.saved_rows([a, b, again])) == 4
    bad.write_text("{}")
    with pytest.raises(ValueError, match="bad.json: not a robustness.json"):
        rb.saved_rows([bad])
