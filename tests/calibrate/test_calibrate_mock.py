"""``eso-offboard calibrate`` where the truth is known: flights recorded on the mock in
simulated time (a hover, up, down and three steps) with profiles whose numbers are known, the
classes (quad2kg, hexa8kg, quad250, micro: 25 to 90 ms motors) and one whose every number
differs from its class (2.6 kg on the 2 kg motors, 100 ms motor lag, 0.15 s attitude lag,
40 ms + 0-10 ms latency, 1.5 cm / 8 cm/s noise), calibrated: each estimate within its
tolerance (hover thrust 2 %, lag and latency 20 %, noise 25 %), and the helix flown on that
profile with the calibrated config within 10 % of the config the rule makes from the profile
itself. Measured (``scripts/benchmarks/calibrate_real_logs.py --mock``): docs/calibrate.md.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from benchmarks.calibrate_real_logs import (
    PROFILES,
    TOLERANCE,
    _config,
    _profiles,
    calibrated_config,
    fly_rms,
    record,
    truth,
    truth_config,
)

from eso_offboard.calibrate.estimate import calibrate
from eso_offboard.cli import main
from eso_offboard.commands.calibrate import load_series
from eso_offboard.config import load_config

pytestmark = pytest.mark.flight  # flies the mock (pytest -m flight)


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[str, object, Path]]:
    """Each profile's recorded flight, recorded once for the module (on first use)."""

    class Flights(dict):  # type: ignore[type-arg]
        def __missing__(self, name: str) -> tuple[str, object, Path]:
            class_name, prof = _profiles()[name]
            tlog = record(truth_config(class_name, prof), prof, tmp_path_factory.mktemp(name))
            self[name] = (class_name, prof, tlog)
            return self[name]

    return Flights()


@pytest.fixture(scope="module")
def odd_flight(flights) -> tuple[str, object, Path]:
    return flights["quad2kg_odd"]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", PROFILES)
def test_the_estimates_land_within_their_tolerances_and_the_config_flies_as_the_truth(flights, name) -> None:
    class_name, prof, tlog = flights[name]
    cal = calibrate(load_series(tlog))
    t = truth(prof)
    for key, tol in TOLERANCE.items():
        e = getattr(cal, key)
        assert e.ok, (key, e.refused)
        assert abs(e.value - t[key]) <= tol * t[key], (key, e.value, t[key])
        assert math.isfinite(e.uncertainty) and e.evidence, key
    assert not cal.mass.ok  # the mock's logs carry no mass parameter: refused, with the reason
    calibrated = fly_rms(calibrated_config(class_name, cal, prof.mass_kg), prof)
    made = fly_rms(truth_config(class_name, prof), prof)
    assert calibrated <= 1.10 * made, (calibrated, made)


@pytest.mark.timeout(120)
def test_under_the_paper_disturbance_the_thrust_lag_is_refused_not_guessed(tmp_path: Path) -> None:
    """The paper's disturbance varies as fast as the steps excite the thrust: the fit cannot
    tell it from the command (both halves go to the end of its range), and says so."""
    class_name, prof = _profiles()["quad2kg"]
    tlog = record(truth_config(class_name, prof), prof, tmp_path, disturbance="paper")
    e = calibrate(load_series(tlog)).thrust_lag
    assert not e.ok or abs(e.value - 0.05) <= 0.2 * 0.05, e
    if not e.ok:
        assert "does not determine" in e.refused


def test_the_command_writes_a_config_the_runner_loads(odd_flight, tmp_path: Path) -> None:
    class_name, _, tlog = odd_flight
    out, report = tmp_path / "vehicle.yaml", tmp_path / "report.txt"
    assert (
        main(["calibrate", str(tlog), "--class", class_name, "--out", str(out), "--report", str(report)]) == 0
    )
    cfg = load_config(out)
    assert cfg.vehicle.hover_thrust == pytest.approx(0.65, rel=0.02)
    assert cfg.observer.holder.input_delay_s == pytest.approx(0.045, rel=0.2)
    text = report.read_text(encoding="utf-8")
    assert "hover_thrust" in text and "refused: no mass parameter" in text


@pytest.mark.parametrize("name", ["micro", "quad250", "racer", "quad2kg", "hexa8kg"])
def test_the_rule_given_a_profile_s_numbers_is_the_class_config(name: str) -> None:
    """The calibration's rule is the bundled classes' rule: fed the profile's true numbers it
    gives the class config's gains (``tests/core/test_robust_configs.py`` checks the classes)."""
    from eso_offboard_sitl.profile import load_profile

    made = _config(truth_config(name, load_profile(name)))
    cls = load_config(name)
    for key in ("k1", "k2", "k3", "ball_m", "input_lag_s", "input_delay_s"):
        assert getattr(made.observer.holder, key) == pytest.approx(
            getattr(cls.observer.holder, key), rel=2e-3
        ), key
    assert made.observer.linear.bandwidth_rad_s == pytest.approx(
        cls.observer.linear.bandwidth_rad_s, rel=2e-3
    )
    assert made.loop.velocity_blend_rad_s == pytest.approx(cls.loop.velocity_blend_rad_s, rel=2e-3)
    assert made.loop.sample_latency_s == pytest.approx(cls.loop.sample_latency_s, rel=2e-3)
    assert made.vehicle.hover_thrust == pytest.approx(cls.vehicle.hover_thrust, rel=2e-3)
    assert made.controller == cls.controller  # P and lambda: the class's, not a rule's


def test_a_log_without_thrust_or_position_is_refused_with_the_reason(tmp_path: Path, capsys) -> None:
    data = Path(__file__).resolve().parents[1] / "data"
    out = tmp_path / "v.yaml"
    assert main(["calibrate", str(data / "ardusub_no_position_cut.tlog"), "--out", str(out)]) == 3
    err = capsys.readouterr()
    assert "no config written" in err.err and "no thrust in the log" in err.err
    assert "refused: fewer than" in err.out
    assert not out.exists()
