"""``eso-offboard paper``: reproduce Section V of Wang & Sanyal (figures 1-3 and metrics.json)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from eso_offboard.commands import CommandError, add_config_options


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "paper",
        help="reproduce the paper's Section V simulation (fig1-3.png, metrics.json)",
        description=(
            "Simulate plant (6) under controller (23) with and without the Hölder ESO (8), print a "
            "table and write DIR/fig1.png, fig2.png, fig3.png and DIR/metrics.json. Integrator and "
            "initial conditions: see eso_offboard/paper_sim.py and the README."
        ),
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--duration",
        type=float,
        default=20.0,
        metavar="S",
        help="simulated time (default 20 s; metrics over [10, 20] s, or the second half if shorter)",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=0.001,
        metavar="S",
        help="control period, whole ms up to 50 (default 1 ms)",
    )
    p.add_argument("--no-figures", action="store_true", help="write metrics.json only")
    add_config_options(p, "paper", "controller.eps_e_m=0.01")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import json

    from eso_offboard.config import load_config, parse_overrides
    from eso_offboard.paper_sim import PaperSetup, run_paper

    cfg = load_config(args.config, parse_overrides(args.set))
    window = (10.0, 20.0) if args.duration >= 20.0 else (args.duration / 2, args.duration)
    try:
        setup = PaperSetup(duration_s=args.duration, dt_s=args.dt, window_s=window)
    except ValueError as err:
        raise CommandError(f"--dt/--duration: {err}", 2) from None
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise CommandError(f"--out {out}: {err.strerror or err}", 2) from None
    runs, metrics = run_paper(cfg, setup)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if not args.no_figures:
        from eso_offboard.extras import available, hint

        if available("matplotlib"):
            from eso_offboard.paper_plots import write_figures

            write_figures(runs, window, out)
        else:
            note = hint("matplotlib", "the figures")
            print(f"eso-offboard paper: {note}; wrote the metrics only", file=sys.stderr)
    w, wo = metrics["with_eso"], metrics["without_eso"]
    print(
        f"Section V, plant (6), dt {args.dt * 1e3:g} ms, metrics over t in [{window[0]:g}, {window[1]:g}] s"
    )
    print(f"{'':24s}{'without ESO':>14s}{'with ESO':>14s}{'ratio':>10s}")
    rows = (
        ("RMS position error (m)", "rms_pos_err_m"),
        ("max position error (m)", "max_pos_err_m"),
        ("RMS velocity err (m/s)", "rms_vel_err_m_s"),
        ("RMS |sigma~| (m/s^2)", "rms_sigma_err_m_s2"),
    )
    for label, key in rows:
        ratio = w[key] / wo[key] if wo[key] > 0 else float("nan")
        print(f"{label:24s}{wo[key]:14.3e}{w[key]:14.3e}{ratio:10.4f}")
    q1_pos = w["rms_pos_err_m"] <= wo["rms_pos_err_m"] / 20.0
    q1_sig = w["rms_sigma_err_m_s2"] <= 0.2
    print(
        f"Q1: RMS position error ratio <= 1/20: {'pass' if q1_pos else 'FAIL'}; "
        f"RMS |sigma~| <= 0.2 m/s^2: {'pass' if q1_sig else 'FAIL'}"
    )
    print(f"wrote {out / 'metrics.json'}" + ("" if args.no_figures else ", fig1.png, fig2.png, fig3.png"))
    return 0 if (q1_pos and q1_sig) else 1
