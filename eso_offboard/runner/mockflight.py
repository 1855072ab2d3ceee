"""One flight of the live runner against the in-process mock vehicle, scored with its true state.

This is the harness behind ``eso-offboard demo``, the benchmarks and the closed-loop tests: the
runner talks to the mock over real UDP on 127.0.0.1 exactly as it would to PX4 SITL (or over the
mock's serial port, a pseudo-terminal pair paced as a UART: ``serial_baud``); only the
scoring reads the mock's true state (:meth:`eso_offboard_sitl.MockVehicle.snapshot`), sampled every 20 ms
against the runner's reference for the same instant.

The mock runs on the same event loop as the runner, on its clock (``MockVehicle.start(loop)``):
under :func:`eso_offboard.clock.run_simulated` the flight is in simulated time, lockstep,
repeatable and as fast as the processor allows; under :func:`~eso_offboard.clock.run_realtime`
(or ``asyncio.run``) it is the same flight on the wall clock.

Paper phase. The paper's disturbance ``tau_d(t)`` and helix ``eta_d(t)`` share one clock. The
mock's disturbance clock starts at arming, the runner's trajectory when it starts tracking, so
their relative phase would be arbitrary; it matters: the feed-forward alone needs 32-44 degrees
of tilt depending on it (35 allowed). ``align_paper_phase`` holds the hover until the mock's
disturbance clock is at the paper's phase relative to the (ramped) helix, then starts it.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from eso_offboard.autopilot import autopilot_for
from eso_offboard.config import Config
from eso_offboard.runner.assemble import build_link, tracking_duration_s
from eso_offboard.runner.runner import Runner

PAPER_PHASE_RAD = -0.2  # disturbance minus helix phase after the ramp (32.3 deg worst tilt)


@dataclass
class FlightResult:
    exit_code: int
    autopilot: str
    rms_pos_err_m: float  # over the second half of the trajectory
    max_pos_err_m: float
    steady_offset_m: float  # |mean error vector| over the last 5 s (Q3)
    rms_sigma_err_m_s2: float  # ESO error |sigma^ - sigma| over the second half (0 without ESO)
    # (trajectory time s, |e| m, e = true - reference, NED m)
    errors: list[tuple[float, float, tuple[float, float, float]]] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    runner: Runner | None = None
    mock: Any = None

    def summary(self) -> dict[str, float]:
        return {"rms_pos_err_m": round(self.rms_pos_err_m, 4), "max_pos_err_m": round(self.max_pos_err_m, 4)}


async def fly_mock(
    cfg: Config,
    *,
    autopilot: str = "px4",
    profile: str = "realistic",
    disturbance: Any = "paper",
    params: dict[str, float] | None = None,
    faults: Sequence[Any] = (),
    seed: int = 0,
    setpoint: str = "attitude",
    align_paper_phase: bool = True,
    record_dir: Path | None = None,
    during: Callable[[Runner, Any], Any] | None = None,
    link_factory: Callable[[str], Any] | None = None,
    runner_kw: dict[str, Any] | None = None,
    serial_baud: int | None = None,
) -> FlightResult:
    """Start a mock on the running loop, fly ``cfg`` (engage auto, auto-arm) over UDP, stop the
    mock, score it.

    ``serial_baud``: over the mock's serial port instead (a pseudo-terminal pair paced as a UART
    at that baud, ``eso_offboard_sitl.serial_link``), as ``eso-offboard run --connect
    serial://PTY:BAUD`` flies it: ``cfg`` after the link's rate budget
    (:func:`~eso_offboard.link.budget.apply_rate_budget`, ``runner.rate_budget`` deciding;
    ``ValueError`` when it refuses), the autopilot's default streams the runner does not read
    stopped (:func:`~eso_offboard.link.budget.stop_streams`). The runner's ``cfg`` is the one
    flown.

    ``during(runner, mock)``: an optional coroutine function run alongside (fault injection).
    ``link_factory(cfg, url)`` builds the link (default: :func:`~eso_offboard.runner.assemble.build_link`).
    ``runner_kw``: extra :class:`Runner` arguments (e.g. ``exit_on_disengage=False``).
    """
    from eso_offboard_sitl import MockVehicle

    params = {**autopilot_for(autopilot).required_params, **(params or {})}
    tlog = record_dir / "flight.tlog" if record_dir else None
    loop = asyncio.get_running_loop()
    if serial_baud is not None:
        from eso_offboard.link.budget import apply_rate_budget, stop_streams

        mock = MockVehicle(
            autopilot=autopilot,
            profile=profile,
            serial="",
            baud=serial_baud,
            seed=seed,
            params=params,
            disturbance=disturbance,
            faults=list(faults),
            record_dir=record_dir,
        ).start(loop)  # the pty's path names the link
        url = f"serial://{mock.serial_path}:{serial_baud}"
        try:
            cfg = apply_rate_budget(cfg, url, signed=False)
        except ValueError:
            mock.stop()
            raise
        link = build_link(cfg, url, tlog_path=tlog) if link_factory is None else link_factory(cfg, url)
    else:
        if link_factory is None:
            link = build_link(cfg, "udpin://127.0.0.1:0", tlog_path=tlog)
            await link.open()
            port = link.transport.local_address[1]
        else:
            port = _free_udp_port()
            link = link_factory(cfg, f"udpin://127.0.0.1:{port}")
        mock = MockVehicle(
            autopilot=autopilot,
            profile=profile,
            targets=[("127.0.0.1", port)],
            seed=seed,
            params=params,
            disturbance=disturbance,
            faults=list(faults),
            record_dir=record_dir,  # truth.csv and mock.tlog beside the runner's records
        )
    ramp = cfg.loop.ramp_s

    def gate(now: float) -> bool:
        d0 = mock.snapshot().dist_t_s
        return (d0 - (PAPER_PHASE_RAD - 0.5 * ramp)) % (2.0 * math.pi) < 0.05

    runner = Runner(
        cfg,
        link,
        setpoint=setpoint,
        record_dir=record_dir,
        track_gate=gate if align_paper_phase and disturbance == "paper" else None,
        **(runner_kw or {}),
    )
    if serial_baud is not None:  # the default streams it does not read, stopped as `run` does
        runner.stop_streams = stop_streams(cfg, url)
    errors: list[tuple[float, float, tuple[float, float, float]]] = []
    sigma_errors: list[float] = []

    async def score() -> None:
        while True:
            await asyncio.sleep(0.02)
            sup = runner.supervisor
            t0 = sup.track_start_s if sup is not None else None
            if t0 is None or not sup.tracking:
                continue
            snap = mock.snapshot()
            # the instant the true state belongs to (the physics runs in whole steps: not "now")
            now = snap.clock_s
            ref = runner.reference_at(now)
            true = snap.pos_ned_m
            if ref is not None:
                e = (true[0] - ref[0], true[1] - ref[1], true[2] - ref[2])
                errors.append((now - t0, math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2), e))
                sigma_errors.append(math.dist(snap.sigma_m_s2, runner.loop.sigma_m_s2))

    mock.start(loop)  # started already over serial (start is idempotent)
    tasks = [loop.create_task(score())]
    if during is not None:
        tasks.append(loop.create_task(during(runner, mock)))
    try:
        code = await runner.run()
    finally:
        for t in tasks:
            t.cancel()
        mock.stop()
    dur = tracking_duration_s(cfg)
    half = [e for t, e, _ in errors if t >= 0.5 * dur]
    last = [v for t, _, v in errors if t >= dur - 5.0]
    rms = math.sqrt(sum(e * e for e in half) / len(half)) if half else math.nan
    if last:
        mean = [sum(v[i] for v in last) / len(last) for i in range(3)]
        offset = math.sqrt(sum(m * m for m in mean))
    else:
        offset = math.nan
    sup = runner.supervisor
    n = len(half)
    sig = sigma_errors[-n:] if n else []
    sig_rms = math.sqrt(sum(x * x for x in sig) / len(sig)) if sig else math.nan
    return FlightResult(
        code,
        autopilot,
        rms,
        max(half, default=math.nan),
        offset,
        sig_rms,
        errors,
        list(sup.messages) if sup else [],
        runner,
        mock,
    )


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
