"""The robustness matrix's serial set (issue 26 item 3): the 2 kg class over the mock's serial
port (a pseudo-terminal pair paced as a UART) at the rates the rate budget picks, in simulated
time, each row the same as ``scripts/benchmarks/robustness.py --serial`` flies.

The flight: the gusts helix at 57600 baud, the Hölder ESO and no ESO at the same budgeted
rates; the ESO must beat no ESO over that link. The serial rows' separation from the UDP
matrix's verdicts is tested on synthetic rows, without flights.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from benchmarks import robustness as rb

from eso_offboard.config import load_config
from eso_offboard.link.budget import Rates, plan_rates, serial_capacity_bytes_s

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.flight
@pytest.mark.timeout(120)
def test_over_serial_at_57600_the_eso_beats_no_eso_at_the_rates_the_budget_picks() -> None:
    """The 2 kg gusts helix over the pty at 57600: both variants fly the rates the budget fits
    (the class config's 250 / 100 / 100 Hz do not fit 5.76 kB/s), nothing overflows, and the
    ESO's RMS is below no ESO's (measured at seed 1, b3cf1aa: 6.8 cm against 10.7 cm)."""
    rc = load_config(ROOT / "configs" / "quad2kg.yaml").runner
    configured = Rates(
        rc.rate_hz, rc.position_rate_hz, rc.attitude_rate_hz, rc.gcs_rate_hz, rc.send_on_sample
    )
    cap = serial_capacity_bytes_s(57600)
    assert not plan_rates(configured, cap).ok  # refused as configured: the set flies with fit
    fitted = plan_rates(configured, cap, policy="fit").rates
    assert fitted is not None
    want = [fitted.rate_hz, fitted.position_rate_hz, fitted.attitude_rate_hz, fitted.gcs_rate_hz]
    cells = [c for c in rb.serial_cells() if c.link == "serial57600" and c.scenario == "gusts"]
    assert {c.variant for c in cells} == {"holder", "no_eso"}
    rows = [rb.fly_one(c) for c in cells]
    for r in rows:
        assert r["rms_pos_err_m"] is not None, r
        assert r["rates_hz"] == want, r
        assert r["serial"]["overflow_out"] == r["serial"]["overflow_in"] == 0, r
    (v,) = rb.serial_verdicts(rows)
    assert v["failed"] == [], (v, rows)
    assert v["holder_rms_m"] < v["no_eso_rms_m"]


def _row(variant: str, rms: float | None, link: str = "udp", **kw: object) -> dict:
    row = {"vehicle": "quad2kg", "scenario": "gusts", "trajectory": "helix", "variant": variant,
           "seed": 1, "mismatch": "none", "link": link, "rms_pos_err_m": rms, "saturated_fraction": None,
           "commit": "a" * 40, "dirty": False}  # fmt: skip
    row.update(kw)
    return row


def test_serial_rows_are_judged_apart_from_the_udp_matrix(tmp_path: Path) -> None:
    """The UDP cell's verdict is the same with the serial rows beside it; the serial cells are
    judged ESO against no ESO on their own link, and their ratios against 921600 and UDP are
    reported; a saved run with both is one flight per link, not the same flight twice."""
    udp = [_row("holder", 0.02), _row("no_eso", 0.085)]
    serial = [
        _row("holder", 0.02, "serial921600"),
        _row("no_eso", 0.084, "serial921600"),
        _row("holder", 0.07, "serial57600"),
        _row("no_eso", 0.06, "serial57600"),  # no ESO better: the cell fails
    ]
    assert rb.verdicts(udp + serial) == rb.verdicts(udp)
    v921, v576 = rb.serial_verdicts(udp + serial)
    assert v921["link"] == "serial921600" and v921["failed"] == []
    assert v576["link"] == "serial57600" and v576["failed"] == ["below no_eso"]
    assert v576["holder_vs_921600"] == pytest.approx(3.5) and v576["holder_vs_udp"] == pytest.approx(3.5)
    assert v576["no_eso_vs_921600"] == pytest.approx(0.06 / 0.084)
    assert "serial57600" in rb.serial_md(udp + serial) and "below no_eso" in rb.serial_md(udp + serial)
    path = tmp_path / "run.json"
    path.write_text(json.dumps({"cells": udp + serial}))
    assert len(rb.saved_rows([path])) == 6
    failed = rb.serial_verdicts([_row("holder", 0.07, "serial57600"), _row("no_eso", None, "serial57600")])
    assert failed[0]["failed"] == ["no_eso flight failed"]


def test_the_serial_set_is_the_quick_matrixs_2_kg_cells_at_two_bauds() -> None:
    cells = rb.serial_cells()
    assert len(cells) == len(set(cells)) == 8
    assert {(c.scenario, c.trajectory) for c in cells} == set(rb.QUICK)
    assert {c.link for c in cells} == {"serial921600", "serial57600"} and {c.vehicle for c in cells} == {
        "quad2kg"
    }
    assert not set(cells) & set(rb.quick_cells())  # an extra set: the UDP rows stay as they were
    assert all(c.link == "udp" for c in rb.quick_cells() + rb.full_cells())
