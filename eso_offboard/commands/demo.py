"""``eso-offboard demo``: the main job on one machine.

Starts the mock vehicle (PX4 personality, realistic profile, the paper's disturbance), flies the
paper's helix (24) with the ESO and then with the same gains without it, back to back over UDP
exactly as against PX4 SITL, then (unless ``--no-cascade``) the same helix as position setpoints
for the mock autopilot's own position controller, twice: with the autopilot's default gains
(``cascade``) and tuned for the vehicle within the autopilot's documented ranges
(``cascade_tuned``, ``eso_offboard_sitl.tuning``). Every flight is scored on the same window:
RMS of the true position minus the reference over the second half of the trajectory. Prints a
table, writes ``errors.png``, ``metrics.json`` and a flight record per flight into ``--out``.

The helix starts when the vehicle is ready, at whatever phase the disturbance then has, as a
deployment would fly it; ``--paper-phase`` starts it at the disturbance phase the paper's figures
imply (``eso_offboard.runner.mockflight``), the paper reproduction.

The flights run in simulated time (the mock and the runner in lockstep on one event loop,
:mod:`eso_offboard.clock`): a few seconds each, the same figures on any machine, however busy.
``--real-time`` flies them on the wall clock instead, as against a real autopilot.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from eso_offboard.autopilot import names as autopilot_names
from eso_offboard.commands import CommandError, add_config_options

PROFILE = "realistic"  # the mock's 2 kg quad, the one the default config is made for


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="fly the paper helix against the mock with and without the ESO")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    add_config_options(p, "default", "observer.kind=linear")
    p.add_argument("--autopilot", choices=autopilot_names(), default="px4")
    p.add_argument("--duration", type=float, default=20.0, help="tracking time per flight, s (default 20)")
    p.add_argument("--seed", type=int, default=0, help="mock sensor-noise seed")
    p.add_argument("--no-cascade", action="store_true", help="skip the autopilot-controller baseline flights")
    p.add_argument(
        "--paper-phase",
        action="store_true",
        help="start the helix at the paper's disturbance phase (the paper reproduction; default: as flown)",
    )
    p.add_argument("--json", action="store_true", help="print only one JSON object with the figures")
    p.add_argument(
        "--real-time", action="store_true", help="fly on the wall clock (default: simulated time, lockstep)"
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from eso_offboard.clock import run
    from eso_offboard.config import load_config, parse_overrides
    from eso_offboard.runner.mockflight import fly_mock

    base = {
        **parse_overrides(args.set),
        "supervisor.engage": "auto",
        "supervisor.auto_arm": True,
        "supervisor.duration_s": args.duration,
    }
    flights: list[tuple[str, str, dict[str, object], dict[str, float] | None]] = [
        ("with_eso", "attitude", {}, None),
        ("without_eso", "attitude", {"controller.use_disturbance_estimate": False}, None),
    ]
    if not args.no_cascade:
        from eso_offboard_sitl.profile import load_profile
        from eso_offboard_sitl.tuning import tuned_params

        tuned = tuned_params(args.autopilot, load_profile(PROFILE))
        flights += [("cascade", "position", {}, None), ("cascade_tuned", "position", {}, tuned)]
    say = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    results = {}
    for name, setpoint, over, params in flights:
        cfg = load_config(args.config, {**base, **over})
        rec = args.out / name
        rec.mkdir(parents=True, exist_ok=True)
        clock = "wall clock" if args.real_time else "simulated time"
        what = f"{args.duration:g} s helix, mock {args.autopilot}, {clock}"
        say(f"flying {name.replace('_', ' ')} ({what}) ...")
        flight = fly_mock(
            cfg,
            autopilot=args.autopilot,
            profile=PROFILE,
            seed=args.seed,
            setpoint=setpoint,
            params=params,
            align_paper_phase=args.paper_phase,
            record_dir=rec,
        )
        res = run(flight, simulated=not args.real_time)
        if res.exit_code != 0 or not res.errors:
            raise CommandError(f"flight {name} failed (exit {res.exit_code}): {res.messages}", 1)
        results[name] = res
    metrics = {
        name: {**r.summary(), "rms_sigma_err_m_s2": round(r.rms_sigma_err_m_s2, 3)}
        for name, r in results.items()
    }
    window = [args.duration / 2, args.duration]
    phase = "paper" if args.paper_phase else "as flown"
    (args.out / "metrics.json").write_text(
        json.dumps({"window_s": window, "autopilot": args.autopilot, "phase": phase, **metrics}, indent=2)
    )
    plotted = _plot(results, args.out / "errors.png", args.duration)
    w, wo = results["with_eso"], results["without_eso"]
    if args.json:
        figures = {name: r.summary() for name, r in results.items()}
        print(json.dumps({**figures, "autopilot": args.autopilot, "phase": phase}))
        return 0
    print(
        f"\nPaper helix (24) + paper disturbance ({phase} phase), mock {args.autopilot} ({PROFILE} profile), "
        f"error = |true position - reference| over t in [{window[0]:g}, {window[1]:g}] s"
    )
    print(f"{'scheme':<36}{'RMS (m)':>10}{'max (m)':>10}")
    labels = {
        "with_eso": "FTS + Hölder ESO",
        "without_eso": "FTS, same gains, no ESO",
        "cascade": f"{args.autopilot} position ctl, default gains",
        "cascade_tuned": f"{args.autopilot} position ctl, tuned",
    }
    for name, r in results.items():
        print(f"{labels[name]:<36}{r.rms_pos_err_m:>10.4f}{r.max_pos_err_m:>10.4f}")
    print(
        f"ESO improvement: {wo.rms_pos_err_m / w.rms_pos_err_m:.1f}x lower RMS; "
        f"ESO estimation error RMS {w.rms_sigma_err_m_s2:.2f} m/s^2"
    )
    wrote = f"{args.out / 'errors.png'}, " if plotted else ""
    print(f"wrote {wrote}{args.out / 'metrics.json'} and flight records in {args.out}/*/")
    return 0


def _plot(results: dict, path: Path, duration: float) -> bool:
    """The error plot at ``path``; False (and a note why) without the ``plots`` extra."""
    from eso_offboard.extras import available, hint

    if not available("matplotlib"):
        print(f"eso-offboard demo: {hint('matplotlib', 'the error plot')}", file=sys.stderr)
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    for name, r in results.items():
        ts = [t for t, _, _ in r.errors]
        es = [e for _, e, _ in r.errors]
        ax.plot(ts, es, label=name.replace("_", " "))
    ax.axvspan(duration / 2, duration, color="0.9", zorder=0, label="scored window")
    ax.set_yscale("log")
    ax.set_xlabel("trajectory time (s)")
    ax.set_ylabel("|true position - reference| (m)")
    ax.set_title("Paper helix against the mock vehicle (realistic profile, paper disturbance)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
