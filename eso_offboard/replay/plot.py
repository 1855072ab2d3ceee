"""``<stem>.png`` for a replayed log: position and the estimated disturbance force per axis, with
the flight modes shaded, observer restarts dashed and reboots in red.

Uses matplotlib's Agg canvas directly (no pyplot, no global backend state); the PNG carries no
timestamp or version metadata, so the same result gives the same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from eso_offboard.replay.engine import AXES, ReplayResult
from eso_offboard.replay.outputs import commit_bytes

_AXIS_COLOURS = ("tab:blue", "tab:orange", "tab:green")
_MODE_COLOURS = ("#e8f1fb", "#fdf0e1", "#e9f6e8", "#f9e6e6", "#efe9f7", "#f5efe9", "#fbe9f5", "#eeeeee",
                 "#e6f7f7", "#f7f7e1")  # fmt: skip
_DISARMED = "#f2f2f2"


def _broken(x: Sequence[float], y: Sequence[float], seg: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Insert NaN between observer segments so lines do not bridge gaps and reboots."""
    xa, ya, sa = (np.asarray(v, dtype=float) for v in (x, y, seg))
    cut = np.flatnonzero(sa[1:] != sa[:-1]) + 1
    return np.insert(xa, cut, np.nan), np.insert(ya, cut, np.nan)


def _armed_range(values: list[Sequence[float]], armed: Sequence[object]) -> tuple[float, float] | None:
    """y-limits covering the armed samples (ground contact while disarmed reads as a large
    "disturbance", -M g, and would flatten the rest), or None if too few are armed."""
    mask = np.array([a == 1 for a in armed], dtype=bool)
    vals = np.concatenate([np.asarray(v, dtype=float)[mask] for v in values]) if len(mask) else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if len(vals) < 10:
        return None
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.1 * (hi - lo) + 0.1
    return lo - pad, hi + pad


def write_png(
    result: ReplayResult, path: Path, title: str, columns: Mapping[str, Sequence[float]] | None = None
) -> None:
    """Draw ``columns`` (default ``result.columns``: at least those of
    :data:`~eso_offboard.replay.sinks.PLOT_COLUMNS`) to ``path``, through a temporary file."""
    c = result.columns if columns is None else columns
    t, seg = c["elapsed_s"], c["segment"]
    fig = Figure(figsize=(12, 7), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax_pos, ax_f = fig.subplots(2, 1, sharex=True)
    for k, a in enumerate(AXES):
        colour, label = _AXIS_COLOURS[k], a.upper()
        ax_pos.plot(*_broken(t, c[f"pos_{a}_m"], seg), color=colour, lw=1.0, label=label)
        ax_f.plot(*_broken(t, c[f"force_dist_{a}_N"], seg), color=colour, lw=1.0, label=label)
    colours: dict[str, str] = {}
    for start, end, mode in result.mode_spans:
        if mode.endswith("(disarmed)") or mode == "unknown":
            colour = colours.setdefault("disarmed / unknown", _DISARMED)
        else:
            colour = colours.setdefault(mode, _MODE_COLOURS[len(colours) % len(_MODE_COLOURS)])
        for ax in (ax_pos, ax_f):
            ax.axvspan(start, end, color=colour, lw=0, zorder=0)
    for when, why in result.restarts:
        if why == "gap":
            for ax in (ax_pos, ax_f):
                ax.axvline(when, color="0.5", lw=0.8, ls="--", zorder=1)
    for when in result.reboots:
        for ax in (ax_pos, ax_f):
            ax.axvline(when, color="tab:red", lw=1.5, zorder=1)
    ylim = _armed_range([c[f"force_dist_{a}_N"] for a in AXES], c["armed"])
    ax_f.set_ylabel("disturbance force M sigma^ (N)" + ("\n(y range: armed samples)" if ylim else ""))
    if ylim is not None:
        ax_f.set_ylim(*ylim)
    ax_pos.set_ylabel("position NED (m)")
    ax_f.set_xlabel("time since log start (s, vehicle clock; reboots joined)")
    ax_pos.set_title(title, fontsize=10, loc="left")
    for ax in (ax_pos, ax_f):
        ax.grid(True, lw=0.3)
        ax.margins(x=0)
    handles = [Patch(color=col, label=mode) for mode, col in colours.items()]
    if result.reboots:
        handles.append(Line2D([], [], color="tab:red", lw=1.5, label="reboot"))
    if any(why == "gap" for _, why in result.restarts):
        handles.append(Line2D([], [], color="0.5", lw=0.8, ls="--", label="observer reset (gap)"))
    legend = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": 8, "title_fontsize": 8}
    ax_pos.legend(title="axis", **legend)
    ax_f.legend(handles=handles, title="flight mode", **legend)
    commit_bytes(path, lambda part: fig.savefig(part, format="png", metadata={"Software": None}))
