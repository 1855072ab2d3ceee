"""Measure the mock: ``python scripts/benchmarks/mock_cost.py [--seconds 20] [--profile realistic]``.

1. Cost and timing of one real-time mock: runs ``python -m eso_offboard_sitl`` as a subprocess, streams
   position setpoints at 50 Hz to it in OFFBOARD (PX4), and reports the subprocess's CPU use
   (from /proc, Linux), the LOCAL_POSITION_NED inter-arrival jitter seen by the client and the
   COMMAND_LONG -> COMMAND_ACK round trip.
2. The built-in PX4-style cascade on the profile's plant in simulated time (no sockets): helix
   (24) shifted to start at (5, 0, -5) with position, velocity and acceleration feed-forward,
   the profile's disturbance and sensor; RMS position error over the second half.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import subprocess
import sys
import time
from collections.abc import Sequence

from eso_offboard_sitl.autopilot import Estimate
from eso_offboard_sitl.cascade import CascadeSetpoint
from eso_offboard_sitl.plant import Plant, hover_thrust
from eso_offboard_sitl.profile import load_profile
from eso_offboard_sitl.px4 import PX4


def _proc_cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def realtime_cost(seconds: float, profile: str) -> dict[str, float]:
    from .client import MiniClient

    with MiniClient() as cli:
        args = [
            sys.executable,
            "-m",
            "eso_offboard_sitl",
            "--profile",
            profile,
            "--target",
            f"127.0.0.1:{cli.address[1]}",
        ]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout is not None
            proc.stdout.readline()
            cli.wait_for("HEARTBEAT", 5.0)
            cli.command(400, 1.0)
            mask = 0b110111111000  # position only
            end = time.monotonic() + 1.2
            while time.monotonic() < end:
                cli.position_target((0.0, 0.0, -3.0), type_mask=mask)
                cli.pump(0.02)
            cli.command(176, 1.0, 6.0)
            cli.received["LOCAL_POSITION_NED"].clear()
            c0, t0 = _proc_cpu_s(proc.pid), time.monotonic()
            while time.monotonic() < t0 + seconds:
                cli.position_target((0.0, 0.0, -3.0), type_mask=mask)
                cli.pump(0.02)
            c1, t1 = _proc_cpu_s(proc.pid), time.monotonic()
            arrivals = [t for t, _ in cli.received["LOCAL_POSITION_NED"]]
            rtt = []
            for _ in range(200):  # request/answer latency while flying
                a = time.perf_counter()
                cli.command(520, 1.0)
                rtt.append((time.perf_counter() - a) * 1e3)
            rtt.sort()
        finally:
            proc.terminate()
            proc.wait(timeout=5.0)
    gaps = sorted((b - a) * 1e3 for a, b in zip(arrivals, arrivals[1:], strict=False))
    return {
        "cpu_percent_one_core": 100.0 * (c1 - c0) / (t1 - t0),
        "position_rate_hz": len(arrivals) / (t1 - t0),
        "gap_p50_ms": gaps[len(gaps) // 2],
        "gap_p1_ms": gaps[len(gaps) // 100],
        "gap_p99_ms": gaps[len(gaps) * 99 // 100],
        "gap_max_ms": gaps[-1],
        "ack_rtt_p50_ms": rtt[len(rtt) // 2],
        "ack_rtt_p99_ms": rtt[len(rtt) * 99 // 100],
    }


def cascade_helix(profile_name: str, duration_s: float = 40.0, seed: int = 0) -> float:
    """RMS position error (m) of the PX4-style cascade on helix (24) over the second half."""
    prof = load_profile(profile_name)
    plant = Plant(prof, seed)
    hover = hover_thrust(prof, prof.motor_quadratic_factor)
    ap = PX4(
        hover,
        prof.tilt_limit_deg,
        prof.motor_quadratic_factor,
        prof.offboard_min_stream_s,
    )
    ap.armed, ap.mode, ap.ctrl = True, "OFFBOARD", "position"
    s = plant.state
    s.pos_ned_m, s.on_ground, s.thrust_n = (5.0, 0.0, -5.0), False, prof.mass_kg * prof.gravity_m_s2
    rng = random.Random(seed)
    dt, sample_dt = 1.0 / prof.physics_rate_hz, 1.0 / prof.sensor.rate_hz
    next_sample, sq, n = 0.0, 0.0, 0
    for k in range(int(duration_s / dt)):
        t = k * dt
        if t >= next_sample - 1e-9:
            next_sample += sample_dt
            pos = tuple(x + rng.gauss(0.0, prof.sensor.pos_noise_m) for x in s.pos_ned_m)
            vel = tuple(x + rng.gauss(0.0, prof.sensor.vel_noise_m_s) for x in s.vel_ned_m_s)
            ref = (5.0 * math.cos(t), 5.0 * math.sin(t), -5.0 - 0.5 * t)
            ap.cascade_sp = CascadeSetpoint(
                ref,
                (-5.0 * math.sin(t), 5.0 * math.cos(t), -0.5),
                (-5.0 * math.cos(t), -5.0 * math.sin(t), 0.0),
            )
            ap.on_estimate(Estimate(t, pos, vel), sample_dt, t)  # type: ignore[arg-type]
            if t >= duration_s / 2:
                sq += sum((a - b) ** 2 for a, b in zip(s.pos_ned_m, ref, strict=True))
                n += 1
        plant.step(dt, ap.q_sp, None, ap.thrust, t)
    return math.sqrt(sq / n)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python scripts/benchmarks/mock_cost.py", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--profile", default="realistic")
    args = parser.parse_args(argv)
    rt = realtime_cost(args.seconds, args.profile)
    sys.stdout.write(
        f"real-time mock ({args.profile}, PX4 OFFBOARD, position setpoints at 50 Hz, {args.seconds:.0f} s):\n"
        f"  CPU {rt['cpu_percent_one_core']:.1f} % of one core;"
        f" LOCAL_POSITION_NED {rt['position_rate_hz']:.1f} Hz,"
        f" inter-arrival p1/p50/p99/max {rt['gap_p1_ms']:.2f}/{rt['gap_p50_ms']:.2f}/{rt['gap_p99_ms']:.2f}/"
        f"{rt['gap_max_ms']:.2f} ms\n"
        f"  COMMAND_LONG -> COMMAND_ACK round trip p50/p99"
        f" {rt['ack_rtt_p50_ms']:.2f}/{rt['ack_rtt_p99_ms']:.2f} ms\n"
    )
    rms = cascade_helix(args.profile)
    sys.stdout.write(
        f"PX4-style cascade, helix (24), simulated 40 s: RMS position error (20-40 s) {rms:.3f} m\n"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
