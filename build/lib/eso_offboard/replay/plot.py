"""``<stem>.png`` for a replayed log: position and the estimated disturbance force per axis, with
the flight modes shaded, observer restarts dashed and reboots in red.

Uses matplotlib's Agg canvas directly (no pyplot, no global backend state); the PNG carries no
timestamp or version metadata, so the same result gives the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from eso_offboard.replay.engine import AXES, ReplayResult

_AXIS_COLOURS = ("tab:blue", "tab:orange", "tab:green")
_MODE_COLOURS = ("#e8f1fb", "#fdf0e1", "#e9f6e8", "#f9e6e6", "#efe9f7", "#f5efe9", "#fbe9f5", "#eeeeee",
                 "#e6f7f7", "#f7f7e1")  # fmt: skip
_DISARMED = "#f2f2f2"


def _broken(x: list[float], y: list[float], seg: list[int]) -> tuple[list[float], list[float]]:
    """Insert NaN between observer segments so lines do not bridge gaps and reboots."""
    xs, ys = [], []
    for i in range(len(x)):
        if i and seg[i] != seg[i - 1]:
            xs.append(math.nan)
            ys.append(math.nan)
        xs.append(x[i])
        ys.append(y[i])
    return xs, ys


def _armed_range(values: list[list[float]], armed: list[object]) -> tuple[float, float] | None:
    """y-limits covering the armed samples (ground contact while disarmed reads as a large
    "disturbance", -M g, and would flatten the rest), or None if too few are armed."""
    vals = [v[i] for v in values for i in range(len(armed)) if armed[i] == 1 and math.isfinite(v[i])]
    if len(vals) < 10:
        return None
    lo, hi = min(vals), max(vals)
    pad = 0.1 * (hi - lo) + 0.1
    return lo - pad, hi + pad


def write_png(result: ReplayResult, path: Path, title: str) -> None:
    c = result.columns
    t, seg = c["elapsed_s"], c["segment"]
    fig = Figure(figsize=(12, 7), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax_pos, ax_f = fig.subplots(2, 1, sharex=True)
    for k, a in enumerate(AXES):
        colour, label = _AXIS_COLOURS[k], a.upper()
        ax_pos.plot(*_broken(t, c[f"pos_m_{a}"], seg), color=colour, lw=1.0, label=label)
        ax_f.plot(*_broken(t, c[f"force_dist_n_{a}"], seg), color=colour, lw=1.0, label=label)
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
    ylim = _armed_range([c[f"force_dist_n_{a}"] for a in AXES], c["armed"])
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
    fig.savefig(path, format="png", metadata={"Software": None})
