"""docs/quality.md Q1: the paper's Section V reproduced (full 20 s run at 1 kHz, ~1 s per scheme)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from eso_offboard.config import load_config
from eso_offboard.paper_sim import PaperSetup, run_paper

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def paper_metrics():
    return run_paper(load_config(ROOT / "configs" / "paper.yaml"), PaperSetup())


def test_q1_eso_beats_baseline_by_20x_and_estimates_within_0_2(paper_metrics):
    _, m = paper_metrics
    w, wo = m["with_eso"], m["without_eso"]
    assert m["window_s"] == [10.0, 20.0]
    assert w["rms_pos_err_m"] <= wo["rms_pos_err_m"] / 20.0
    assert w["rms_sigma_err_m_s2"] <= 0.2
    # the baseline really is disturbed (a broken plant would make both tiny)
    assert wo["rms_pos_err_m"] > 1e-3


def test_disturbance_estimate_tracks_the_true_lumped_disturbance(paper_metrics):
    runs, _ = paper_metrics
    r = runs["with_eso"]
    sel = r.t_s >= 10.0
    true_rms = float((r.sigma_true_m_s2[sel] ** 2).sum(axis=1).mean() ** 0.5)
    assert true_rms > 2.0  # tau_d / M is a few m/s^2
    # the estimate explains at least 95 % of it
    err_rms = float((r.sigma_err_m_s2[sel] ** 2).sum(axis=1).mean() ** 0.5)
    assert err_rms < 0.05 * true_rms


def test_paper_command_writes_figures_and_metrics(tmp_path):
    out = tmp_path / "paper"
    proc = subprocess.run(
        [sys.executable, "-m", "eso_offboard.cli", "paper", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Q1" in proc.stdout and "pass" in proc.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) == {"window_s", "with_eso", "without_eso"}
    keys = {"rms_pos_err_m", "max_pos_err_m", "rms_vel_err_m_s", "rms_sigma_err_m_s2"}
    for scheme in ("with_eso", "without_eso"):
        assert set(m[scheme]) == keys and all(math.isfinite(v) for v in m[scheme].values())
    for name in ("fig1.png", "fig2.png", "fig3.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_eps_s_rule_removes_velocity_chatter_of_a_50_hz_loop():
    """At 50 Hz the default eps_s (1e-3) makes the s-term's linear rate x dt ~ 4: velocity chatter.
    eps_s_for_period (rate x dt = 1) removes it; at 1 kHz the default is already below the rule."""
    from eso_offboard.core.controller import eps_s_for_period

    cfg = load_config(ROOT / "configs" / "paper.yaml")
    assert eps_s_for_period(cfg.controller, 0.001) < cfg.controller.eps_s
    setup = PaperSetup(dt_s=0.02)
    _, chatter = run_paper(cfg, setup)
    eps = eps_s_for_period(cfg.controller, 0.02)
    assert eps == pytest.approx(0.0801, rel=1e-2)
    _, calm = run_paper(load_config(ROOT / "configs" / "paper.yaml", {"controller.eps_s": eps}), setup)
    assert chatter["with_eso"]["rms_vel_err_m_s"] > 5 * calm["with_eso"]["rms_vel_err_m_s"]
    assert calm["with_eso"]["rms_pos_err_m"] <= calm["without_eso"]["rms_pos_err_m"] / 20.0
