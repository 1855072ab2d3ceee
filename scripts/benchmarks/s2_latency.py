"""S2: latency LOCAL_POSITION_NED datagram in -> SET_ATTITUDE_TARGET datagram out, loopback
against the mock (docs/quality.md S2: p50 <= 0.3 ms, p99 <= 2 ms).

The mock runs as its own process, a timestamping relay process sits between it and the runner
(in this process), and the runner hovers engaged. The relay times each position datagram it
forwards to the first attitude setpoint the runner sends back. The runner answers a fresh sample
inside the datagram callback; its fixed-rate timer is set to 20 Hz here so that a timer tick
rarely lands between a sample and its answer (a 250 Hz tick would within 0.3 ms about 7 % of the
time and bias the figure low); the sample path does not depend on the timer rate. On the wall
clock, on the loop ``eso-offboard run`` uses (``eso_offboard.clock.run_realtime``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from live_mock import free_udp_port, hover_and_measure, percentile, start_mock  # noqa: E402


def run(quick: bool) -> dict[str, float]:
    pv, pr = free_udp_port(), free_udp_port()
    relay = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("_relay.py")), str(pv), str(pr)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert relay.stdout is not None and relay.stdout.readline().strip() == "ready"
    mock = start_mock(pv)
    try:
        from eso_offboard.clock import run_realtime

        out = run_realtime(
            hover_and_measure(f"udpout://127.0.0.1:{pr}", 5.0 if quick else 20.0, {"runner.rate_hz": 20.0})
        )
    finally:
        mock.terminate()
        relay.terminate()
        text, _ = relay.communicate(timeout=10)
        mock.wait(timeout=10)
    lat = [x * 1e3 for x in json.loads(text.strip().splitlines()[-1])]
    return {
        "s2_samples": float(len(lat)),
        "s2_latency_ms_p50": round(percentile(lat, 0.5), 3),
        "s2_latency_ms_p99": round(percentile(lat, 0.99), 3),
        "s2_latency_ms_max": round(max(lat), 3),
        "s2_exit_code": float(out["exit_code"]),
    }


if __name__ == "__main__":
    print(run("--quick" in sys.argv))
