"""Offline point mass with motor lag, attitude lag and sample delay, flown through the core loop.

No mock, no sockets, no real time: a 3-D point mass (normalised thrust along a lagged body z)
integrated at 1 kHz, sampled at ``sample_hz`` and delivered ``delay_samples`` sample periods
late, driven through the control loop in the runner's call order:

- an attitude message (the true attitude, undelayed, as the mock streams ATTITUDE_QUATERNION)
  -> ``on_attitude``;
- a position sample arrives -> ``on_sample``, a setpoint with the observer update deferred, then
  ``update_observer`` (the runner's sample tick);
- the fixed-rate timer -> a setpoint (the runner's timer tick).

The setpoint (attitude + normalised thrust) is held until the next one. The plant's thrust is
``thrust_norm * tw * g`` per unit mass (thrust-to-weight ``tw``, linear motor curve), realised
through a first-order lag ``tau_m_s`` on the magnitude and a first-order lag ``tau_att_s`` on
the body z direction (renormalised). The controller's config may believe a different hover
thrust than ``1 / tw`` (``hover_error``).

``run(quick)`` prints the issue-9 reproduction table: RMS z error over [6, 12] s of a hover
started 1 cm low, no noise, no disturbance, for each observer.
"""

import math
import random
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from eso_offboard.config import Config, load_config  # noqa: E402
from eso_offboard.samples import PositionSample  # noqa: E402

CONFIG = ROOT / "configs" / "default.yaml"


@dataclass(frozen=True)
class PointMass:
    """The plant: lags, delay, rates, and an optional disturbance acceleration ``sigma(t, vel)``."""

    tau_m_s: float = 0.04
    tau_att_s: float = 0.0
    delay_samples: float = 0.0
    tw: float = 2.0
    sample_hz: float = 50.0
    timer_hz: float = 250.0
    physics_hz: float = 1000.0
    g: float = 9.8
    pos_noise_m: float = 0.0  # standard deviation per axis of the samples
    vel_noise_m_s: float = 0.0
    seed: int = 0


@dataclass
class Flight:
    t_s: list[float]
    err_ned_m: list[tuple[float, float, float]]
    saturated: int
    ticks: int
    thrust_scale: float = 1.0  # what the loop learned by the end (``loop.hover_thrust_tau_s``)

    def rms(self, t0: float, t1: float, axis: int | None = None) -> float:
        sel = [e for t, e in zip(self.t_s, self.err_ned_m, strict=True) if t0 <= t <= t1]
        if not sel:
            return math.nan
        if axis is None:
            return math.sqrt(sum(x * x + y * y + z * z for x, y, z in sel) / len(sel))
        return math.sqrt(sum(e[axis] ** 2 for e in sel) / len(sel))

    def max(self, t0: float, t1: float) -> float:
        sel = [e for t, e in zip(self.t_s, self.err_ned_m, strict=True) if t0 <= t <= t1]
        return max((math.sqrt(x * x + y * y + z * z) for x, y, z in sel), default=math.nan)


def _build_loop(cfg: Config) -> Any:
    """The runner's control loop from ``cfg``."""
    from eso_offboard.factory import build_loop

    return build_loop(cfg)


def _quat_from_body_z(b: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """The yaw-free rotation taking NED z to ``b`` (unit), as (w, x, y, z)."""
    bx, by, bz = b
    w = math.sqrt(max(0.0, 0.5 * (1.0 + bz)))
    if w < 1e-9:
        return (0.0, 1.0, 0.0, 0.0)
    return (w, -by / (2.0 * w), bx / (2.0 * w), 0.0)


def fly(
    cfg: Config,
    plant: PointMass,
    duration_s: float = 12.0,
    start_offset_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.01),
    sigma: Callable[[float, tuple[float, float, float]], tuple[float, float, float]] | None = None,
    trajectory: Any = None,
    ramp_s: float = 3.0,
) -> Flight:
    """Fly a hover at the origin (or ``trajectory``, anchored there) from ``start_offset_ned_m``."""
    loop = _build_loop(cfg)
    rng = random.Random(plant.seed)
    g, tw = plant.g, plant.tw
    dt = 1.0 / plant.physics_hz
    n_sample = round(plant.physics_hz / plant.sample_hz)
    n_timer = round(plant.physics_hz / plant.timer_hz)
    n_delay = round(plant.delay_samples * n_sample)
    pos = list(start_offset_ned_m)
    vel = [0.0, 0.0, 0.0]
    thrust = 1.0 / tw  # normalised, realised
    bz = (0.0, 0.0, 1.0)  # body z in NED (thrust acts along -bz)
    thr_sp, bz_sp = thrust, bz
    pending: list[tuple[int, PositionSample]] = []
    origin = (0.0, 0.0, 0.0)
    started = False
    saturated = ticks = 0
    out = Flight([], [], 0, 0)
    steps = round(duration_s * plant.physics_hz)

    def apply(cmd: Any) -> None:
        nonlocal thr_sp, bz_sp, saturated, ticks
        from eso_offboard.core.setpoint import body_z_ned

        thr_sp, bz_sp = cmd.thrust, body_z_ned(cmd.q_wxyz)
        ticks += 1
        f, fs = cmd.force_ned_n, cmd.force_sat_ned_n
        if math.dist(f, fs) > 1e-6 * (1.0 + math.hypot(*f)):
            saturated += 1

    for k in range(steps + 1):
        t = k * dt
        if k % n_sample == 0:
            # the true state at t, measured now and delivered n_delay ms later
            pn, vn = plant.pos_noise_m, plant.vel_noise_m_s
            p_m = tuple(x + rng.gauss(0.0, pn) for x in pos) if pn > 0 else tuple(pos)
            v_m = tuple(x + rng.gauss(0.0, vn) for x in vel) if vn > 0 else tuple(vel)
            pending.append((k + n_delay, PositionSample(int(round(t * 1000)), p_m, v_m)))  # type: ignore[arg-type]
            loop.on_attitude(_quat_from_body_z(bz), t)
        while pending and pending[0][0] <= k:
            _, s = pending.pop(0)
            sp = loop.on_sample(s, t, restart=not started, defer_observer=True)
            if not started:
                if trajectory is None:
                    loop.hold(origin, 0.0)
                else:
                    loop.track(trajectory, origin, t, 0.0, ramp_s=ramp_s)
                loop.start_estimation()
                started = True
                sp = loop.on_timer(t)
            if sp.valid:
                apply(sp)
            loop.update_observer()
        if started and k % n_timer == 0:
            sp = loop.on_timer(t)
            if sp.valid:
                apply(sp)
        if started and k % 10 == 0:
            ref = loop.trajectory.sample(t).pos_ned_m
            out.t_s.append(t)
            out.err_ned_m.append((pos[0] - ref[0], pos[1] - ref[1], pos[2] - ref[2]))
        # physics: lags towards the held setpoint, then semi-implicit Euler
        a_m = min(1.0, dt / plant.tau_m_s) if plant.tau_m_s > 0 else 1.0
        thrust += (thr_sp - thrust) * a_m
        if plant.tau_att_s > 0:
            a_a = min(1.0, dt / plant.tau_att_s)
            b = tuple(bz[i] + (bz_sp[i] - bz[i]) * a_a for i in range(3))
            nb = math.sqrt(sum(x * x for x in b))
            bz = (b[0] / nb, b[1] / nb, b[2] / nb)
        else:
            bz = bz_sp
        sg = sigma(t, tuple(vel)) if sigma is not None else (0.0, 0.0, 0.0)  # type: ignore[arg-type]
        f = thrust * tw * g
        acc = (sg[0] - f * bz[0], sg[1] - f * bz[1], sg[2] + g - f * bz[2])
        for i in range(3):
            vel[i] += acc[i] * dt
            pos[i] += vel[i] * dt
    out.saturated, out.ticks, out.thrust_scale = saturated, ticks, loop.thrust_scale
    return out


def config(kind: str = "holder", overrides: dict[str, Any] | None = None, path: Path = CONFIG) -> Config:
    """``configs/default.yaml`` with the observer ``kind`` (holder | linear | none) and overrides."""
    over: dict[str, Any] = {"observer.kind": kind}
    if kind == "none":
        over["controller.use_disturbance_estimate"] = False
    over.update(overrides or {})
    return load_config(path, over)


# configs/default.yaml before issue 9 (the issue's tables were measured with it), as overrides on
# the 2 kg class config (same vehicle and limits)
FORMER_DEFAULT: dict[str, Any] = {
    "observer.holder.k1": 5.0,
    "observer.holder.k2": 15.0,
    "observer.holder.k3": 50.0,
    "observer.holder.ball_m": 0.0,
    "observer.holder.input_lag_s": 0.0,
    "observer.holder.input_delay_s": 0.0,
    "observer.linear.bandwidth_rad_s": 10.0,
    "controller.lam": 1.5,
    "controller.eps_e_m": 1e-3,
    "controller.eps_s": 1e-3,
    "loop.ref_lead_s": 0.1,
    "loop.sample_latency_s": 0.0,
}

ISSUE_ROWS = [(0.040, 0.0), (0.040, 1.0), (0.072, 0.0), (0.072, 1.0)]


def table(
    overrides: dict[str, Any] | None = None,
    rows: list[tuple[float, float]] = ISSUE_ROWS,
    path: Path = CONFIG,
) -> list[dict[str, float]]:
    """The issue-9 point-mass table (hover from 1 cm low, RMS |z error| over [6, 12] s, m)."""
    res = []
    for tau_m, d in rows:
        row: dict[str, float] = {"tau_m_s": tau_m, "delay_samples": d}
        for kind in ("holder", "linear", "none"):
            f = fly(config(kind, overrides, path), PointMass(tau_m_s=tau_m, delay_samples=d))
            row[kind] = f.rms(6.0, 12.0, axis=2)
        res.append(row)
    return res


def run(quick: bool) -> dict[str, float]:
    """The issue-9 rows with the former default and with the 2 kg class config (same plant)."""
    figures: dict[str, float] = {}
    for label, over in (("former", FORMER_DEFAULT), ("class", {})):
        for row in table(over, path=ROOT / "configs" / "quad2kg.yaml"):
            key = f"pm_{label}_tau{int(row['tau_m_s'] * 1000)}ms_d{int(row['delay_samples'])}"
            for kind in ("holder", "linear", "none"):
                figures[f"{key}_{kind}_rms_cm"] = round(100.0 * row[kind], 3)
    return figures


if __name__ == "__main__":
    for label, over in (("former configs/default.yaml", FORMER_DEFAULT), ("configs/quad2kg.yaml", {})):
        print(label)
        for row in table(over, path=ROOT / "configs" / "quad2kg.yaml"):
            cm = " | ".join(f"{100 * row[k]:.2f} cm" for k in ("holder", "linear", "none"))
            print(f"| {1000 * row['tau_m_s']:g} ms | {row['delay_samples']:g} | {cm} |")
