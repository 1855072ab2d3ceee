"""Configuration loading and validation (docs/quality.md R12)."""

from pathlib import Path

import pytest

from eso_offboard.config import Config, ConfigError, load_config

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.yaml"


def test_defaults_and_paper_file_load():
    assert isinstance(load_config(None), Config)
    c = load_config(PAPER)
    assert c.observer.holder.alpha == 0.8 and c.observer.holder.k3 == 100.0
    assert c.controller.p_diag == (12.0, 12.0, 12.0) and c.controller.lam == 1.8
    assert c.vehicle.mass_kg == 2.0 and c.trajectory.kind == "helix"


def _write(tmp_path, text):
    p = tmp_path / "x.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        ("observer:\n  holder:\n    alpha: 1.2\n", "observer.holder.alpha", "0.5 < alpha < 1, got 1.2"),
        ("observer:\n  holder:\n    alpha: 0.5\n", "observer.holder.alpha", "0.5 < alpha < 1"),
        ("observer:\n  holder:\n    k2: -3\n", "observer.holder.k2", "0 < k2, got -3"),
        ("controller:\n  lam: 0\n", "controller.lam", "0 < lam"),
        ("controller:\n  p_diag: [1, -2, 3]\n", "controller.p_diag", "element 1"),
        ("controller:\n  p_diag: [1, 2]\n", "controller.p_diag", "expected 3 values"),
        ("vehicle:\n  mass: 2\n", "vehicle.mass", "unknown key"),
        ("bogus: {}\n", "bogus", "unknown key"),
        ("vehicle:\n  mass_kg: heavy\n", "vehicle.mass_kg", "expected a number, got 'heavy'"),
        ("vehicle:\n  mass_kg: true\n", "vehicle.mass_kg", "expected a number"),
        ("controller:\n  use_disturbance_estimate: 1\n", "controller.use_disturbance_estimate", "true or"),
        ("observer:\n  kind: kalman\n", "observer.kind", "must be one of"),
        ("observer: 3\n", "observer", "expected a mapping"),
        ("vehicle:\n  thrust_min: 0.9\n  thrust_max: 0.5\n", "vehicle.thrust_min", "below thrust_max"),
        ("trajectory:\n  kind: waypoints\n", "trajectory.points_ned_m", "at least one point"),
        ("observer:\n  holder:\n    max_substeps: 2.5\n", "observer.holder.max_substeps", "integer"),
    ],
)
def test_bad_values_are_refused_with_file_key_and_reason(tmp_path, text, key, reason):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: {key}: "), msg
    assert reason in msg
    assert info.value.key == key


def test_yaml_syntax_error_names_line(tmp_path):
    p = _write(tmp_path, "vehicle:\n  mass_kg: [1,\n")
    with pytest.raises(ConfigError, match=r"x.yaml: invalid YAML at line"):
        load_config(p)


def test_overrides_nested_and_dotted_and_exponent_strings(tmp_path):
    c = load_config(PAPER, {"controller.use_disturbance_estimate": False, "observer": {"holder": {"k3": 50}}})
    assert c.controller.use_disturbance_estimate is False and c.observer.holder.k3 == 50.0
    c = load_config(_write(tmp_path, "controller:\n  eps_e_m: 1e-2\n"))
    assert c.controller.eps_e_m == 0.01
    with pytest.raises(ConfigError, match="overrides: observer.holder.alpha"):
        load_config(None, {"observer.holder.alpha": 2})


def test_waypoints_from_yaml(tmp_path):
    p = _write(tmp_path, "trajectory:\n  kind: waypoints\n  points_ned_m: [[0, 0, -1], [2, 0, -1]]\n")
    c = load_config(p)
    assert c.trajectory.points_ned_m == ((0.0, 0.0, -1.0), (2.0, 0.0, -1.0))


def test_parse_overrides_yaml_values_and_bad_items():
    from eso_offboard.config import parse_overrides

    assert parse_overrides(["runner.rate_hz=100", "limits.max_thrust_n=null", "a.b=[1, 2]"]) == {
        "runner.rate_hz": 100,
        "limits.max_thrust_n": None,
        "a.b": [1, 2],
    }
    with pytest.raises(ConfigError, match="--set: expected KEY=VALUE, got 'rate_hz'"):
        parse_overrides(["rate_hz"])
    with pytest.raises(ConfigError, match="--set: x: invalid YAML value"):
        parse_overrides(["x=[1,"])
