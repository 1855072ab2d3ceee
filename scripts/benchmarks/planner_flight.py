"""A planner script flown against the in-process mock, directly or through the proxy, scored with
the mock's true state: the harness of the proxy's tests and of ``scripts/benchmarks/proxy.py``.

The planner script is a coroutine function ``script(url, on_target)`` (e.g.
``examples/mavsdk_offboard_position.py``'s ``fly``) that calls ``on_target(i, (n, e, d, yaw_deg))``
when it sends target ``i``. Directly, the mock sends to the planner's port and its own cascade
flies the targets; through the proxy, the mock sends to the proxy, which serves the planner.
Each target is scored over the last ``window_s`` of its hold: mean and max distance of the true
position from the target, and the mean yaw error. ``controls`` says who flew the mock all along:
its personality's control mode (``attitude``: our SET_ATTITUDE_TARGET; ``position``: its own
cascade; ``ground``, ``idle``, ``climb``, ...).
"""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

from eso_offboard.config import Config
from eso_offboard.proxy.server import Proxy

Target = tuple[float, float, float, float]
Script = Callable[[str, Callable[[int, Target], None]], Awaitable[None]]


@dataclass
class TargetScore:
    target: Target
    mean_err_m: float
    max_err_m: float
    yaw_err_deg: float


@dataclass
class PlannerFlight:
    via_proxy: bool
    scores: list[TargetScore]
    trace: list[tuple[float, int, tuple[float, float, float], str]] = field(default_factory=list)
    # (the loop's clock, target index or -1 before the first, the mock's control mode, its mode)
    controls: list[tuple[float, int, str, str]] = field(default_factory=list)
    proxy: Proxy | None = None
    mock: Any = None
    error: BaseException | None = None

    @property
    def mean_err_m(self) -> float:
        return sum(s.mean_err_m for s in self.scores) / len(self.scores) if self.scores else math.nan


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _yaw_deg(q: tuple[float, float, float, float]) -> float:
    w, x, y, z = q
    return math.degrees(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


async def fly_planner(
    script: Script,
    cfg: Config,
    *,
    via_proxy: bool,
    disturbance: Any = "none",
    seed: int = 0,
    autopilot: str = "px4",
    params: dict[str, float] | None = None,
    hold_s: float,
    window_s: float = 3.0,
    timeout_s: float = 120.0,
    after: Callable[[Proxy | None, Any], Awaitable[None]] | None = None,
    prepare_mock: Callable[[Any], Awaitable[None]] | None = None,
    proxy_kw: dict[str, Any] | None = None,
) -> PlannerFlight:
    """Fly ``script`` against a new mock; ``after(proxy, mock)`` runs once the script returned,
    before the proxy is stopped (more checks on the live system). ``await prepare_mock(mock)``
    runs once the mock has started, before the proxy or the script (e.g. provisioning
    a signing key); ``proxy_kw`` goes to :class:`Proxy` (e.g. ``signing_key``,
    ``serve_signing_key``)."""
    from eso_offboard_sitl import MockVehicle

    planner_port = free_udp_port()
    vehicle_port = free_udp_port()
    mock = MockVehicle(
        autopilot=autopilot,
        targets=[("127.0.0.1", vehicle_port if via_proxy else planner_port)],
        disturbance=disturbance,
        seed=seed,
        params=params,
    )
    current: dict[str, Any] = {}
    sent: dict[int, Target] = {}
    trace: list[tuple[float, int, tuple[float, float, float], str]] = []
    yaws: list[tuple[int, float, float]] = []
    controls: list[tuple[float, int, str, str]] = []

    loop = asyncio.get_running_loop()

    def on_target(i: int, target: Target) -> None:
        sent[i] = target
        current.update(i=i, t0=loop.time())

    async def sample() -> None:
        while True:
            await asyncio.sleep(0.02)
            s = mock.snapshot()
            controls.append((loop.time(), current.get("i", -1), str(mock.ap.ctrl), s.mode))
            if "i" in current:
                tau = s.clock_s - current["t0"]
                trace.append((tau, current["i"], s.pos_ned_m, s.mode))
                yaws.append((current["i"], tau, _yaw_deg(s.q_wxyz)))

    proxy = None
    mock.start(loop)
    tasks = [loop.create_task(sample())]
    error: BaseException | None = None
    try:
        if prepare_mock is not None:
            await prepare_mock(mock)
        if via_proxy:
            proxy = Proxy(
                cfg,
                f"udpin://127.0.0.1:{vehicle_port}",
                [f"udpout://127.0.0.1:{planner_port}"],
                **(proxy_kw or {}),
            )
            tasks.append(loop.create_task(proxy.run()))
        try:
            await asyncio.wait_for(script(f"udpin://127.0.0.1:{planner_port}", on_target), timeout_s)
        except Exception as exc:  # scored as far as it got; the caller decides
            error = exc
        if after is not None:
            await after(proxy, mock)
    finally:
        if proxy is not None:
            proxy.request_stop("flight over")
            await asyncio.sleep(0.8)
        for t in tasks:
            t.cancel()
        mock.stop()
    scores: list[TargetScore] = []
    for i, target in sorted(sent.items()):
        lo, hi = hold_s - window_s, hold_s
        pts = [p for tau, j, p, _ in trace if j == i and lo <= tau <= hi]
        ys = [y for j, tau, y in yaws if j == i and lo <= tau <= hi]
        if not pts:
            scores.append(TargetScore(target, math.nan, math.nan, math.nan))
            continue
        errs = [math.dist(p, target[:3]) for p in pts]
        yaw_errs = [abs((y - target[3] + 180.0) % 360.0 - 180.0) for y in ys]
        scores.append(
            TargetScore(target, sum(errs) / len(errs), max(errs), sum(yaw_errs) / max(1, len(yaw_errs)))
        )
    return PlannerFlight(via_proxy, scores, trace, controls, proxy, mock, error)
