"""``eso-offboard demo`` / ``run`` command plumbing (the flights themselves are tested in
test_flight_*.py): table, ``--json`` shape, files written, option to config mapping."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import eso_offboard.runner.mockflight as mockflight
from eso_offboard.cli import main
from eso_offboard.commands.run import overrides_from
from eso_offboard.runner.mockflight import FlightResult


def fake_result(rms: float) -> FlightResult:
    errors = [(t * 0.1, rms, (rms, 0.0, 0.0)) for t in range(200)]
    return FlightResult(0, "px4", rms, 1.5 * rms, 0.0, 0.5, errors)


def test_demo_json_is_exactly_the_documented_object(monkeypatch, tmp_path: Path, capsys) -> None:
    seen = []

    async def fake(cfg, **kw):  # type: ignore[no-untyped-def]
        tuned = kw["params"] is not None
        seen.append((cfg.controller.use_disturbance_estimate, kw["setpoint"], tuned, kw["align_paper_phase"]))
        rms = {(True, "attitude"): 0.02, (False, "attitude"): 0.2, (True, "position"): 2.0}[seen[-1][:2]]
        return fake_result(rms / 10.0 if tuned else rms)

    monkeypatch.setattr(mockflight, "fly_mock", fake)
    assert main(["demo", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {
        "with_eso": {"rms_pos_err_m": 0.02, "max_pos_err_m": 0.03},
        "without_eso": {"rms_pos_err_m": 0.2, "max_pos_err_m": 0.3},
        "cascade": {"rms_pos_err_m": 2.0, "max_pos_err_m": 3.0},
        "cascade_tuned": {"rms_pos_err_m": 0.2, "max_pos_err_m": 0.3},
        "autopilot": "px4",
        "phase": "as flown",
    }
    # the tuned row flies the autopilot's controller with parameters; nothing aligns the phase
    assert seen == [
        (True, "attitude", False, False),
        (False, "attitude", False, False),
        (True, "position", False, False),
        (True, "position", True, False),
    ]
    assert (tmp_path / "errors.png").stat().st_size > 1000
    assert json.loads((tmp_path / "metrics.json").read_text())["cascade_tuned"]["rms_pos_err_m"] == 0.2


def test_demo_table(monkeypatch, tmp_path: Path, capsys) -> None:
    async def fake(cfg, **kw):  # type: ignore[no-untyped-def]
        return fake_result(0.02 if cfg.controller.use_disturbance_estimate else 0.2)

    monkeypatch.setattr(mockflight, "fly_mock", fake)
    assert main(["demo", "--no-cascade", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "FTS + Hölder ESO" in text and "10.0x lower RMS" in text


def test_run_options_map_to_config_keys() -> None:
    args = argparse.Namespace(
        set=["runner.rate_hz=100", "limits.max_tilt_deg=30"],
        trajectory="circle",
        duration=12.0,
        auto_arm=True,
        engage=None,
        handback="land",
        no_eso=True,
    )
    assert overrides_from(args) == {
        "runner.rate_hz": 100,
        "limits.max_tilt_deg": 30,
        "trajectory.kind": "circle",
        "supervisor.duration_s": 12.0,
        "supervisor.auto_arm": True,
        "supervisor.engage": "auto",
        "supervisor.handback": "land",
        "controller.use_disturbance_estimate": False,
    }
