"""docs/quality.md S1: one control tick against pymavlink I/O, measured in the same run.

The tick is :meth:`ControlLoop.on_sample <eso_offboard.core.loop.ControlLoop.on_sample>` (the
loop the runner, the replay and the paper simulation all drive): sample dating, the input mean,
Hölder ESO (8) over one period (4 ms, 250 Hz: one sub-step with the default 5 ms rule),
controller (23), saturation, force-to-setpoint, helix (24) reference; the bundled ``paper`` gains
on a 2 kg vehicle with the default thrust range and a 35 deg tilt limit. Inputs follow the helix
with a 1 cm / 5 cm/s offset pattern so every branch is realistic.

The baseline: pymavlink 2.4 (MAVLink 2) decoding one LOCAL_POSITION_NED frame
(``MAVLink.parse_buffer``, robust parsing on) plus building and packing one
SET_ATTITUDE_TARGET. Also timed, as extra figures: the live runner's own ticks
(the same loop with the bundled ``default`` config, as the runner builds it): a *sample tick*
(attitude in, accepted 50 Hz sample in, setpoint out, ESO advanced over the 20 ms interval) and a
*timer tick* (state predicted to now, setpoint out). All are timed per call with
``time.perf_counter_ns`` (the ~50 ns timer
overhead is in both), in interleaved blocks so machine load affects both alike.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _tick_fn(dt_s: float):
    from eso_offboard.config import load_config
    from eso_offboard.factory import build_loop
    from eso_offboard.samples import PositionSample

    cfg = load_config("paper", {"observer.holder.max_substep_s": 0.005, "loop.eso_input": "command"})
    loop = build_loop(cfg)
    dt_ms = round(dt_s * 1000)
    samples = []
    for k in range(1000):
        t = k * dt_s
        off = 0.01 * math.sin(7.0 * t)
        pos = (5 * math.cos(t) + off, 5 * math.sin(t) - off, -0.5 * t)
        vel = (-5 * math.sin(t), 5 * math.cos(t) + 5 * off, -0.5)
        samples.append((t, PositionSample(k * dt_ms, pos, vel)))
    loop.on_sample(samples[0][1], 0.0, restart=True)
    state = {"k": 0, "base_ms": 0}

    def tick() -> int:
        k = state["k"] = state["k"] + 1
        if k % len(samples) == 0:  # wrap around: the helix again, time still increasing
            state["base_ms"] += len(samples) * dt_ms
        t, s = samples[k % len(samples)]
        s = PositionSample(s.time_boot_ms + state["base_ms"], s.pos_ned_m, s.vel_ned_m_s)
        on_sample = loop.on_sample
        t0 = time.perf_counter_ns()
        on_sample(s, t)
        return time.perf_counter_ns() - t0

    return tick


def _runner_fns():
    from eso_offboard.config import load_config
    from eso_offboard.core.vec3 import Vec3
    from eso_offboard.runner.assemble import build_live_loop
    from eso_offboard.samples import PositionSample

    loop = build_live_loop(load_config("default"))
    loop.hold((5.0, 0.0, -2.0), 0.0)
    q = (0.9998, 0.01, -0.015, 0.005)
    state = {"k": 0}

    def sample(k: int) -> tuple[float, PositionSample]:
        t = 0.02 * k
        off = 0.01 * math.sin(7.0 * t)
        pos: Vec3 = (5.0 + off, -off, -2.0 + 0.5 * off)
        vel: Vec3 = (0.05 * math.cos(7.0 * t), -0.05 * math.cos(7.0 * t), 0.0)
        return t, PositionSample(1000 + 20 * k, pos, vel)

    t, s = sample(0)
    loop.on_sample(s, t, restart=True)
    loop.start_estimation()
    loop.on_timer(t)

    def sample_tick() -> int:
        k = state["k"] = state["k"] + 1
        t, s = sample(k)
        t0 = time.perf_counter_ns()
        loop.on_attitude(q, t)
        loop.on_sample(s, t, defer_observer=True)
        loop.update_observer()
        return time.perf_counter_ns() - t0

    def timer_tick() -> int:
        now = 0.02 * state["k"] + 0.008
        t0 = time.perf_counter_ns()
        loop.on_timer(now)
        return time.perf_counter_ns() - t0

    return sample_tick, timer_tick


def _io_fn():
    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import common as mavlink

    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = tx.local_position_ned_encode(123456, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3).pack(tx)
    rx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    rx.robust_parsing = True
    out = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    q = [0.9998, 0.01, -0.015, 0.005]

    def io() -> int:
        t0 = time.perf_counter_ns()
        msgs = rx.parse_buffer(frame)
        m = msgs[0]
        out.set_attitude_target_encode(m.time_boot_ms, 1, 1, 7, q, 0.0, 0.0, 0.0, 0.52).pack(out)
        return time.perf_counter_ns() - t0

    assert rx.parse_buffer(frame)[0].get_type() == "LOCAL_POSITION_NED"
    return io


def _measure(fn, n: int) -> list[int]:
    return [fn() for _ in range(n)]


def run(quick: bool = False) -> dict[str, float]:
    blocks, per_block = (10, 1000) if quick else (40, 2500)
    tick250, tick50, io = _tick_fn(0.004), _tick_fn(0.02), _io_fn()
    rsample, rtimer = _runner_fns()
    for fn in (tick250, tick50, io, rsample, rtimer):  # warm-up
        _measure(fn, 2000)
    t250: list[int] = []
    t50: list[int] = []
    tio: list[int] = []
    trs: list[int] = []
    trt: list[int] = []
    for _ in range(blocks):
        t250 += _measure(tick250, per_block)
        tio += _measure(io, per_block)
        t50 += _measure(tick50, per_block // 4)
        trs += _measure(rsample, per_block // 4)
        trt += _measure(rtimer, per_block // 4)
    med = statistics.median(t250) / 1e3
    p99 = sorted(t250)[int(0.99 * len(t250))] / 1e3
    io_med = statistics.median(tio) / 1e3
    return {
        "tick_us_median": round(med, 3),
        "tick_us_p99": round(p99, 3),
        "tick_50hz_us_median": round(statistics.median(t50) / 1e3, 3),
        "pymavlink_io_us_median": round(io_med, 3),
        "tick_vs_io_ratio": round(med / io_med, 3),
        "runner_sample_tick_us_median": round(statistics.median(trs) / 1e3, 3),
        "runner_timer_tick_us_median": round(statistics.median(trt) / 1e3, 3),
    }
