"""``eso-offboard calibrate LOGS... [--class NAME] --out vehicle.yaml``: a vehicle config from
flight logs.

The logs are read with the replay's readers (``.tlog``, ``.bin``, ``.ulg``) and gated as the
replay gates a recorded flight; a ``.tlog`` is read a second time for what the samples do not
carry: each position's arrival (its record's stamp), the TIMESYNC exchanges that put the
vehicle's clock on the companion's, and the companion's own ``SET_ATTITUDE_TARGET`` stream at
its send times. The estimates (:mod:`eso_offboard.calibrate.estimate`) go through the class's
gain rule (:mod:`eso_offboard.calibrate.rule`) into a config the runner loads with
``--config``; the report goes to stdout (and ``--report FILE``), a plot to ``--plot FILE``
where matplotlib is installed. The disturbance each flight felt is the replay's sigma^ with the
class config.

Exit status: 0 written; 2 usage or config error; 3 the logs cannot support a config (no log
gives a hover thrust: the reasons are printed, the report is still written); 4 a log cannot be
read; 5 the config cannot be written.
"""

from __future__ import annotations

import argparse
import logging
import math
import struct
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="estimate hover thrust, lags, latency and noise from flight logs and write a vehicle config",
    )
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help=".tlog, .bin or .ulg flight logs")
    p.add_argument("--class", dest="vehicle_class", default="default", metavar="NAME",
                   help="the bundled class config to start from (default: the 2 kg class)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="the vehicle config to write (YAML)")
    p.add_argument("--report", type=Path, help="also write the text report here")
    p.add_argument("--plot", type=Path, help="a PNG of the evidence (needs matplotlib: the plots extra)")
    p.add_argument("--sysid", type=int, help="the vehicle's system id in a tlog")
    p.set_defaults(func=_run)


# ---------------------------------------------------------------------------------------------
# reading a log into a FlightSeries


def load_series(path: Path, sysid: int | None = None) -> Any:
    """The log at ``path`` as a :class:`~eso_offboard.calibrate.series.FlightSeries` (gated as
    the replay gates a recorded flight). ``LogError`` when it cannot be read."""
    import numpy as np

    from eso_offboard.autopilot import lookup
    from eso_offboard.calibrate.series import FlightSeries
    from eso_offboard.config import load_config
    from eso_offboard.replay.engine import mass_for
    from eso_offboard.replay.readers import read_log
    from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, SampleGate, ThrustSample

    cfg = load_config("default")
    data = read_log(path, sysid)
    gate = SampleGate(cfg.gate, recorded=cfg.replay.jumps)
    pos: list[tuple[int, tuple[float, ...]]] = []
    kept: list[int] = []  # index of each kept position among the log's positions
    att: list[tuple[int, tuple[float, ...]]] = []
    thr: list[tuple[int, float, tuple[float, ...]]] = []
    modes: list[tuple[int, bool, bool]] = []  # (time, armed, engaged: our setpoints are flown)
    n_pos = 0
    for s in data.samples:
        if isinstance(s, PositionSample):
            if gate.check(s).accepted:
                pos.append((s.time_boot_ms, (*s.pos_ned_m, *s.vel_ned_m_s)))
                kept.append(n_pos)
            n_pos += 1
        elif isinstance(s, AttitudeSample):
            att.append((s.time_boot_ms, s.q_wxyz))
        elif isinstance(s, ThrustSample):
            if math.isfinite(s.thrust):
                thr.append((s.time_boot_ms, s.thrust, s.q_wxyz or (math.nan,) * 4))
        elif isinstance(s, ModeSample):
            module = lookup(s.autopilot)
            modes.append((s.time_boot_ms, s.armed, module is None or module.is_engaged(s)))
    info = data.info
    mass, mass_src = mass_for(info, cfg)
    series = FlightSeries(
        name=path.name,
        fmt=info.format,
        pos_t=np.array([t for t, _ in pos], dtype=float) * 1e-3,
        pos=np.array([v[:3] for _, v in pos], dtype=float).reshape(-1, 3),
        vel=np.array([v[3:] for _, v in pos], dtype=float).reshape(-1, 3),
        att_t=np.array([t for t, _ in att], dtype=float) * 1e-3,
        att_q=np.array([q for _, q in att], dtype=float).reshape(-1, 4),
        cmd_t=np.array([t for t, _, _ in thr], dtype=float) * 1e-3,
        cmd_thrust=np.array([x for _, x, _ in thr], dtype=float),
        cmd_q=np.array([q for _, _, q in thr], dtype=float).reshape(-1, 4),
        armed_t=np.array([t for t, _, _ in modes], dtype=float) * 1e-3,
        armed=np.array([a for _, a, _ in modes], dtype=bool),
        engaged_t=np.array([t for t, _, _ in modes], dtype=float) * 1e-3,
        engaged=np.array([e for _, _, e in modes], dtype=bool),
        cmd_engaged_only=info.thrust_source.startswith("SET_ATTITUDE_TARGET"),
        thrust_source=info.thrust_source,
        thrust_meaning=info.thrust_meaning,
        mass_kg=mass if mass_src.startswith("log") else None,
        mass_source=mass_src.removeprefix("log ").strip(),
    )
    if info.format == "tlog" and info.source is not None:
        _tlog_timing(path, info.source, series, np.array(kept, dtype=int))
    return series


_SYS_STATUS, _LOCAL_POSITION_NED, _SET_ATTITUDE_TARGET, _TIMESYNC = 1, 32, 82, 111


def _tlog_timing(path: Path, source: tuple[int, int], s: Any, kept: Any) -> None:
    """Arrivals, TIMESYNC, the battery voltage (``SYS_STATUS``) and the companion's own
    setpoints from a ``.tlog``'s record stamps:
    with a clock exchange the vehicle's samples move onto the companion's clock (offset of the
    shortest round trip) and each position gets its age at arrival; the companion's
    ``SET_ATTITUDE_TARGET`` stream (if any) is the command, at its send times."""
    import numpy as np

    from eso_offboard.replay.readers.tlog_framing import decoder, iter_tlog

    mav = decoder()
    want = frozenset((_SYS_STATUS, _LOCAL_POSITION_NED, _SET_ATTITUDE_TARGET, _TIMESYNC))
    arrivals: list[tuple[int, int]] = []  # (record offset, time_boot_ms)
    requests: dict[int, int] = {}  # ts1 -> record offset
    replies: list[tuple[int, int, int]] = []  # (record offset, ts1, tc1)
    setpoints: list[tuple[int, float, tuple[float, ...]]] = []
    volts: list[tuple[int, float]] = []  # (record offset, battery V)
    with path.open("rb") as f:
        for rec, frame in iter_tlog(f, lambda _issue: None, want):
            off, _, _, msgid, sysid, compid = rec
            if frame is None:
                continue
            own = (sysid, compid) == source
            if msgid == _LOCAL_POSITION_NED and own:
                arrivals.append((off, struct.unpack_from("<I", frame, 10 if frame[0] == 0xFD else 6)[0]))
                continue
            try:
                m = mav.decode(bytearray(frame))
            except Exception:  # noqa: BLE001 - CRC-valid but undecodable: the replay reports it
                continue
            if msgid == _SYS_STATUS:
                if own and 0 < m.voltage_battery < 65535:  # mV; UINT16_MAX: not sent
                    volts.append((off, m.voltage_battery * 1e-3))
            elif msgid == _TIMESYNC:
                if m.tc1 == 0 and not own:
                    requests[m.ts1] = off
                elif m.tc1 != 0 and own:
                    replies.append((off, m.ts1, m.tc1))
            elif msgid == _SET_ATTITUDE_TARGET and not own and m.target_system == source[0]:
                if not m.type_mask & 64:
                    setpoints.append((off, float(m.thrust), tuple(float(x) for x in m.q)))
        stamps: dict[int, float] = {}
        offsets = [o for o, _ in arrivals] + list(requests.values()) + [o for o, _, _ in replies]
        offsets += [o for o, _, _ in setpoints] + [o for o, _ in volts]
        for o in sorted(set(offsets)):
            f.seek(o)
            stamps[o] = struct.unpack(">Q", f.read(8))[0] * 1e-6
    if not arrivals:
        return
    arr = np.array([stamps[o] for o, _ in arrivals])[kept[kept < len(arrivals)]]
    tb = np.array([t for _, t in arrivals], dtype=float)[kept[kept < len(arrivals)]] * 1e-3
    best: tuple[float, float] | None = None  # (round trip, offset)
    for off, ts1, tc1 in replies:
        sent = requests.get(ts1)
        if sent is None:
            continue
        rtt = stamps[off] - stamps[sent]
        if rtt < 0 or rtt > 1.0:
            continue
        offset = 0.5 * (stamps[off] + stamps[sent]) - tc1 * 1e-9
        if best is None or rtt < best[0]:
            best = (rtt, offset)
    if best is None:
        # no clock exchange: the least-delayed position stands for a zero age (ArduPilot stamps
        # LOCAL_POSITION_NED with its send time, so for it that is nearly exact); the ages above
        # it are the jitter, the latency itself stays unknown
        offset = float(np.min(arr - tb))
        s.arrival_excess_s = (arr - tb) - offset
        s.notes.append("no TIMESYNC exchange: latency unknown, commands dated by the least-delayed position")
    else:
        offset = best[1]
        s.latency_s = arr - (tb + offset)
        s.notes.append(f"vehicle clock from TIMESYNC (shortest round trip {1e3 * best[0]:.2f} ms)")
    if volts:
        s.volt_t = np.array([stamps[o] for o, _ in volts]) - offset
        s.volt = np.array([v for _, v in volts])
    if setpoints:  # the companion's command stream, moved onto the vehicle clock
        s.cmd_t = np.array([stamps[o] for o, _, _ in setpoints]) - offset
        s.cmd_thrust = np.array([x for _, x, _ in setpoints])
        s.cmd_q = np.array([q for _, _, q in setpoints], dtype=float).reshape(-1, 4)
        s.thrust_source = "SET_ATTITUDE_TARGET (companion, send times)"
        s.cmd_engaged_only = True  # flown only in OFFBOARD / GUIDED


# ---------------------------------------------------------------------------------------------


def _run(args: argparse.Namespace) -> int:
    import yaml

    from eso_offboard.calibrate.estimate import calibrate, combine
    from eso_offboard.calibrate.report import text_report
    from eso_offboard.calibrate.rule import rule_inputs, vehicle_mapping
    from eso_offboard.commands import CommandError
    from eso_offboard.config import BUNDLED, ConfigError, bundled_configs, load_config, yaml_load
    from eso_offboard.replay.readers import LogError

    if args.vehicle_class not in bundled_configs():
        raise CommandError(
            f"--class {args.vehicle_class!r}: no such bundled config ({', '.join(bundled_configs())})", 2
        )
    base = load_config(args.vehicle_class)
    from importlib import resources

    base_yaml = yaml_load(
        (resources.files(BUNDLED) / f"{args.vehicle_class}.yaml").read_text(encoding="utf-8")
    )
    parts = []
    disturbance: dict[str, Any] = {}
    series = []
    for path in args.logs:
        try:
            s = load_series(path, args.sysid)
        except LogError as err:
            raise CommandError(str(err) if str(path) in str(err) else f"{path}: {err}", 4) from None
        series.append(s)
        parts.append((path.name, calibrate(s)))
        disturbance[path.name] = _disturbance(path, base, args.sysid)
    combined = combine([c for _, c in parts])
    inputs = rule_inputs(combined, base)
    report = text_report(parts, combined, inputs, args.vehicle_class, disturbance, str(args.out))
    print(report, end="")
    if args.report:
        _write(args.report, report)
    if args.plot:
        _plot(args.plot, series)
    if not combined.hover_thrust.ok:
        raise CommandError(
            f"no config written: no log supports a hover thrust ({combined.hover_thrust.refused})", 3
        )
    mapping = vehicle_mapping(base_yaml, base, inputs, args.vehicle_class)
    header = (
        f"# Calibrated by eso-offboard calibrate from {', '.join(p.name for p in args.logs)}\n"
        f"# on class {args.vehicle_class!r}: the gain rule of the bundled classes "
        "(eso_offboard/calibrate/rule.py);\n"
        + "".join(f"# {f}: {getattr(inputs, f)[0]:.4g} from the {getattr(inputs, f)[1]}\n"
                  for f in inputs.__dataclass_fields__)
    )  # fmt: skip
    text = header + yaml.safe_dump(mapping, sort_keys=False, default_flow_style=False)
    _write(args.out, text)
    try:
        load_config(args.out)
    except ConfigError as err:  # pragma: no cover - the rule's output is a valid config
        raise CommandError(f"{args.out}: the written config does not load: {err}", 5) from None
    return 0


def _disturbance(path: Path, cfg: Any, sysid: int | None) -> dict[str, Any]:
    """The replay's disturbance statistics of the armed flight (empty where it has none)."""
    from eso_offboard.replay.engine import replay
    from eso_offboard.replay.readers import read_log

    try:
        result = replay(read_log(path, sysid), cfg)
    except Exception as err:  # noqa: BLE001 - the disturbance is a summary: say why it is missing
        log.warning("%s: no disturbance summary (%s)", path, err)
        return {}
    armed = (result.summary.get("disturbance") or {}).get("armed")
    return dict(armed) if armed else {}


def _write(path: Path, text: str) -> None:
    from eso_offboard.commands import CommandError

    tmp = path.with_name(f".{path.name}.part")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise CommandError(f"{path}: cannot write ({err.strerror or err})", 5) from None


def _plot(path: Path, series: list[Any]) -> None:
    """Height and commanded thrust of each log against time (skipped without matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log.warning("--plot %s: matplotlib is not installed (pip install eso-offboard[plots])", path)
        return
    fig, axes = plt.subplots(len(series), 1, figsize=(9, 3 * len(series)), squeeze=False)
    for ax, s in zip(axes[:, 0], series, strict=True):
        ax.plot(s.pos_t, -s.pos[:, 2], label="height (m)")
        ax.set_title(s.name)
        if s.cmd_t.size:
            ax2 = ax.twinx()
            ax2.plot(s.cmd_t, s.cmd_thrust, color="tab:red", lw=0.6, label="thrust cmd")
            ax2.set_ylabel("thrust")
        ax.set_xlabel("s")
        ax.legend(loc="upper left")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.part.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)
