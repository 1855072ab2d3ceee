"""Figures 1-3 of Wang & Sanyal Section V from :mod:`eso_offboard.paper_sim` runs (matplotlib Agg).

Each figure shows the full run on the left and the evaluation window (default [10, 20] s) on the
right, where the steady errors are visible.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eso_offboard.paper_sim import SimResult  # noqa: E402

_AXES = ("x (N)", "y (E)", "z (D)")


def _panel(ax: plt.Axes, t: np.ndarray, y: np.ndarray, sel: np.ndarray, ylabel: str, title: str) -> None:
    for i, name in enumerate(_AXES):
        ax.plot(t[sel], y[sel, i], lw=1.0, label=name)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)


def _error_figure(res: SimResult, window_s: tuple[float, float], title: str, path: Path) -> None:
    t = res.t_s
    full = np.ones_like(t, dtype=bool)
    win = (t >= window_s[0]) & (t <= window_s[1])
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex="col")
    w = f"{window_s[0]:g}-{window_s[1]:g} s"
    _panel(axes[0, 0], t, res.pos_err_m, full, "e_eta (m)", "position error")
    _panel(axes[0, 1], t, res.pos_err_m, win, "e_eta (m)", f"position error, {w}")
    _panel(axes[1, 0], t, res.vel_err_m_s, full, "e_mu (m/s)", "velocity error")
    _panel(axes[1, 1], t, res.vel_err_m_s, win, "e_mu (m/s)", f"velocity error, {w}")
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_figures(runs: dict[str, SimResult], window_s: tuple[float, float], out_dir: Path) -> list[Path]:
    """fig1 (baseline tracking errors), fig2 (with ESO), fig3 (ESO error sigma~); returns paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "fig1.png", out_dir / "fig2.png", out_dir / "fig3.png"]
    _error_figure(
        runs["without_eso"], window_s, "Fig. 1: tracking error without the ESO (sigma^ = 0)", paths[0]
    )
    _error_figure(
        runs["with_eso"],
        window_s,
        "Fig. 2: tracking error, controller (23) with the Hölder ESO (8)",
        paths[1],
    )
    res = runs["with_eso"]
    t = res.t_s
    win = (t >= window_s[0]) & (t <= window_s[1])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    _panel(
        axes[0], t, res.sigma_err_m_s2, np.ones_like(t, dtype=bool), "sigma~ (m/s^2)", "ESO estimation error"
    )
    _panel(axes[1], t, res.sigma_err_m_s2, win, "sigma~ (m/s^2)", f"{window_s[0]:g}-{window_s[1]:g} s")
    for ax in axes:
        ax.set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle("Fig. 3: ESO estimation error sigma - sigma^")
    fig.tight_layout()
    fig.savefig(paths[2], dpi=110)
    plt.close(fig)
    return paths
