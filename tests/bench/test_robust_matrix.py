"""A reduced robustness matrix against the mock, each cell asserted as issue 9 point 2 states it.

Flies ``scripts/benchmarks/robustness.py`` cells (PX4 personality, the class config per vehicle,
no paper-phase alignment), each in simulated time on an event loop of its own (``rb.fly_one``),
so a row is the same as the benchmark's for that cell: the Hölder ESO at most half the error of the same
controller without it where a disturbance is present, below the mock's PX4-style cascade, within
10 % of the class's linear ESO, and below 2 mm RMS in the quiet hover.

The verdict criteria (the tuned cascade, mismatch cells against their matched cells), the
provenance of the rows and ``--judge``'s refusals are tested on synthetic rows, without flights.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from benchmarks import robustness as rb

ROOT = Path(__file__).resolve().parents[2]


def _fly(cells: list[rb.Cell]) -> list[dict]:
    """One after the other, each on its own simulated-time loop (its row depends on its cell only)."""
    return [rb.fly_one(c) for c in cells]


FLOWN = ("holder", "no_eso", "linear", "cascade")  # the tuned cascade: the matrix judges it


@pytest.mark.flight
@pytest.mark.timeout(150)
@pytest.mark.parametrize(
    ("vehicle", "scenario", "trajectory"),
    [("micro", "gusts", "helix"), ("hexa8kg", "payload", "hover")],
)
def test_disturbed_cell_beats_every_baseline(vehicle: str, scenario: str, trajectory: str) -> None:
    rows = _fly(rb.cells_for((vehicle,), ((scenario, trajectory),), FLOWN, (1,)))
    for r in rows:
        assert r["rms_pos_err_m"] is not None, r
    (v,) = rb.verdicts(rows)
    assert not v["failed"], (v, rows)


@pytest.mark.flight
@pytest.mark.timeout(120)
def test_quiet_hover_settles_below_2_mm_on_every_class() -> None:
    rows = _fly(rb.cells_for(rb.VEHICLES, (("quiet", "hover"),), ("holder",), (1,)))
    for r in rows:
        assert r["rms_pos_err_m"] is not None and r["rms_pos_err_m"] < rb.SETTLED_M, r


def _row(
    variant: str,
    rms: float | None,
    *,
    seed: int = 1,
    mismatch: str = "none",
    scenario: str = "wind",
    trajectory: str = "hover",
    commit: str | None = "a" * 40,
    vehicle: str = "micro",
) -> dict:
    return {"vehicle": vehicle, "scenario": scenario, "trajectory": trajectory, "variant": variant,
            "seed": seed, "mismatch": mismatch, "rms_pos_err_m": rms, "saturated_fraction": None,
            "commit": commit, "dirty": False}  # fmt: skip


def _save(path: Path, rows: list[dict]) -> Path:
    path.write_text(json.dumps({"cells": rows}))
    return path


def test_saved_runs_of_one_commit_are_judged_together(tmp_path: Path) -> None:
    """``--judge``: the seeds of two saved runs of one commit are averaged per cell; a file
    that is not a run is named."""
    a = _save(tmp_path / "a.json", [_row("holder", 0.02), _row("no_eso", 0.03)])
    b = _save(tmp_path / "b.json", [_row("holder", 0.00, seed=2), _row("no_eso", 0.05, seed=2)])
    (v,) = rb.verdicts(rb.saved_rows([a, b]))
    assert v["holder_rms_m"] == pytest.approx(0.01) and v["vs_no_eso"] == pytest.approx(0.25)
    assert v["failed"] == []  # 0.01 <= 0.5 * 0.04, where seed 1 alone fails
    assert rb.verdicts(rb.saved_rows([a]))[0]["failed"] == ["half of no_eso"]
    old = [{k: x for k, x in r.items() if k != "mismatch"} for r in json.loads(a.read_text())["cells"]]
    assert rb.verdicts(old)[0]["mismatch"] == "none"  # rows from before the mismatch field are matched
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match="bad.json: not a robustness.json"):
        rb.saved_rows([bad])


def test_judge_refuses_the_same_flight_twice(tmp_path: Path) -> None:
    """A flight flown again is not spliced over the earlier one: both files are named."""
    a = _save(tmp_path / "a.json", [_row("holder", 0.02), _row("no_eso", 0.03)])
    again = _save(tmp_path / "again.json", [_row("holder", 0.04)])
    with pytest.raises(ValueError, match=r"a\.json and .*again\.json") as exc:
        rb.saved_rows([a, again])
    assert "'variant': 'holder'" in str(exc.value) and "'seed': 1" in str(exc.value)
    twice = _save(tmp_path / "twice.json", [_row("holder", 0.02), _row("holder", 0.02)])
    with pytest.raises(ValueError, match="twice.json twice"):
        rb.saved_rows([twice])
    other = _save(tmp_path / "other.json", [_row("holder", 0.02, mismatch="lag_x2")])
    assert len(rb.saved_rows([a, other])) == 3  # another mismatch is another flight


def test_judge_refuses_rows_of_different_commits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _save(tmp_path / "a.json", [_row("holder", 0.02)])
    b = _save(tmp_path / "b.json", [_row("holder", 0.02, seed=2, commit="b" * 40)])
    with pytest.raises(ValueError, match="different commits") as exc:
        rb.saved_rows([a, b])
    msg = str(exc.value)
    assert f"a.json: {'a' * 40}" in msg and f"b.json: {'b' * 40}" in msg
    unknown = _save(tmp_path / "unknown.json", [_row("holder", 0.02, seed=3, commit=None)])
    with pytest.raises(ValueError, match="unknown.json: no commit"):
        rb.saved_rows([a, unknown])
    assert rb.main(["--judge", str(a), str(b), "--out", str(tmp_path / "out")]) == 2
    assert "different commits" in capsys.readouterr().err


def test_every_run_stamps_its_commit_and_dirty_flag() -> None:
    prov = rb.provenance()
    assert len(prov["commit"]) == 40 and int(prov["commit"], 16) >= 0
    assert isinstance(prov["dirty"], bool)
    (row,) = rb.stamped([_row("holder", 0.01, commit=None)], prov)
    assert row["commit"] == prov["commit"] and row["dirty"] == prov["dirty"]


def _cell(rms: dict[str, float], **kw) -> list[dict]:
    return [_row(var, x, **kw) for var, x in rms.items()]


def test_verdicts_hold_every_criterion_per_cell() -> None:
    base = {"no_eso": 0.03, "linear": 0.0095, "cascade": 0.05, "cascade_tuned": 0.02}
    (v,) = rb.verdicts(_cell({"holder": 0.01, **base}))
    assert v["failed"] == [] and v["vs_cascade_tuned"] == pytest.approx(0.5)
    (v,) = rb.verdicts(_cell({"holder": 0.0161, **base}))  # above half of no ESO and 1.1x linear
    assert v["failed"] == ["half of no_eso", "within 10 % of linear"]
    (v,) = rb.verdicts(_cell({"holder": 0.01, **base, "cascade_tuned": 0.0099}))
    assert v["failed"] == ["below cascade_tuned"]
    (v,) = rb.verdicts(_cell({"holder": 0.01, **base, "cascade": 0.0099}))
    assert v["failed"] == ["below cascade"]
    (v,) = rb.verdicts(_cell({"holder": 0.01, **base, "cascade_tuned": None}))  # failed flight
    assert v["failed"] == [] and "vs_cascade_tuned" not in v
    quiet = {"holder": 0.0025, "no_eso": 0.003, "linear": 0.003, "cascade": 0.01, "cascade_tuned": 0.01}
    (v,) = rb.verdicts(_cell(quiet, scenario="quiet"))  # no disturbance: no ESO is no bar
    assert v["failed"] == ["quiet hover < 2 mm"]
    (v,) = rb.verdicts(_cell({**quiet, "holder": 0.0015, "linear": 0.001}, scenario="quiet"))
    assert v["failed"] == []  # settled: ratios of noise against noise are not judged
    (v,) = rb.verdicts(_cell({"holder": None, **base}))
    assert v["failed"] == ["holder flight failed"]


def test_a_mismatch_cell_is_judged_against_its_matched_cell() -> None:
    base = {"no_eso": 0.03, "linear": 0.02, "cascade": 0.05, "cascade_tuned": 0.04}
    matched = _cell({"holder": 0.01, **base})
    mm = dict(mismatch="lag_x2")
    ok = rb.verdicts(matched + _cell({"holder": 0.014, **base, "no_eso": 0.02}, **mm))
    (v,) = [c for c in ok if c["mismatch"] == "lag_x2"]
    assert v["failed"] == [] and v["vs_matched"] == pytest.approx(1.4)  # 0.7x no ESO: below it is enough
    worse = rb.verdicts(matched + _cell({"holder": 0.016, **base, "no_eso": 0.015}, **mm))
    (v,) = [c for c in worse if c["mismatch"] == "lag_x2"]
    assert v["failed"] == ["below no_eso", "within 1.5x of matched"]
    alone = rb.verdicts(_cell({"holder": 0.016, **base}, **mm))  # matched cell not flown: no ratio
    assert alone[0]["failed"] == [] and "vs_matched" not in alone[0]
    summary = rb.summary_md(matched + _cell({"holder": 0.016, **base, "no_eso": 0.015}, **mm))
    assert "cells with every check passed: 1 of 2" in summary
    assert "fails: micro wind hover [lag_x2]: below no_eso, within 1.5x of matched" in summary
    table = rb.table_md(matched)
    assert "cascade_tuned" in table.splitlines()[0] and "| micro | wind | hover | none |" in table


def test_mismatch_perturbs_the_plant_and_keeps_the_config() -> None:
    nominal = rb.plant_profile("quad2kg")
    heavy = rb.plant_profile("quad2kg", "mass_x1.3")
    assert heavy.mass_kg == pytest.approx(1.3 * nominal.mass_kg)
    assert heavy.max_thrust_n == pytest.approx(nominal.max_thrust_n)  # same motors: hover thrust 1.3x
    assert rb.plant_profile("quad2kg", "lag_x2").thrust_time_constant_s == pytest.approx(0.1)
    late = rb.plant_profile("quad2kg", "latency_x1.5").sensor
    assert (late.latency_s, late.latency_jitter_s) == pytest.approx((0.03, 0.015))
    noisy = rb.plant_profile("quad2kg", "noise_x2").sensor
    assert (noisy.pos_noise_m, noisy.vel_noise_m_s) == pytest.approx((0.02, 0.1))
    cell = rb.Cell("quad2kg", "wind", "helix", "holder", 1, "mass_x1.3")
    assert rb._config(cell, 16.0) == rb._config(dataclasses.replace(cell, mismatch="none"), 16.0)
    hexa = rb.Cell("hexa8kg", "gusts", "helix", "holder", 1, "neighbour")
    cfg, own, theirs = (
        rb._config(hexa, 16.0),
        rb._config(dataclasses.replace(hexa, mismatch="none"), 16.0),
        None,
    )
    theirs = rb._config(rb.Cell("quad2kg", "gusts", "helix", "holder", 1), 16.0)
    assert cfg.observer == theirs.observer and cfg.vehicle == theirs.vehicle
    assert cfg.trajectory == own.trajectory  # the matched cell's trajectory
    assert rb._profile(hexa).mass_kg == pytest.approx(8.0)


def test_the_quick_matrix_stays_small_and_covers_every_variant_and_mismatch() -> None:
    cells = rb.quick_cells()
    assert len(cells) <= 96 and len(set(cells)) == len(cells)
    assert {c.variant for c in cells} == set(rb.VARIANTS)
    assert {c.vehicle for c in cells} == set(rb.VEHICLES)
    assert {c.mismatch for c in cells} == set(rb.MISMATCHES)
    for c in cells:  # every mismatch cell has its matched cell
        if c.mismatch != "none":
            assert dataclasses.replace(c, mismatch="none") in cells
    full = rb.full_cells()
    assert len(full) == len(set(full)) and {c.mismatch for c in full} == set(rb.MISMATCHES)
