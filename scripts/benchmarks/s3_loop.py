"""S3: the fixed-rate loop at 250 Hz for 60 s (quick: 10 s) against the mock, engaged and hovering
(docs/quality.md S3: period jitter p99 <= 1 ms, no gap over 2 periods, CPU <= 15 % of one core).

Jitter is ``|period - 4 ms|`` between consecutive timer ticks as the event loop runs them; CPU
is this process's (the runner's loop: timer and sample ticks) over the window; the mock runs as
its own process. The runner runs on ``eso_offboard.clock.run_realtime``, as ``eso-offboard run``
does.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from live_mock import hover_and_measure, percentile, start_mock  # noqa: E402


def run(quick: bool) -> dict[str, float]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from eso_offboard.config import load_config
    from eso_offboard.runner.assemble import build_link

    async def go() -> dict:
        link = build_link(load_config("default"), "udpin://127.0.0.1:0")
        await link.open()
        mock = start_mock(link.transport.local_address[1])
        try:
            over = {
                "runner.rate_hz": 250.0,
                "runner.realtime_priority": int(os.environ.get("ESO_RT_PRIORITY", "0")),
            }
            return await hover_and_measure("", 10.0 if quick else 60.0, over, link=link)
        finally:
            mock.terminate()
            mock.wait(timeout=10)

    from eso_offboard.clock import run_realtime

    out = run_realtime(go())  # the loop eso-offboard run uses
    runner = out["runner"]
    ticks = list(runner.timer_ticks)[out["ticks_from"] : out["ticks_to"]]
    period = 1.0 / 250.0
    periods = [b - a for a, b in zip(ticks, ticks[1:], strict=False)]
    jitter = [abs(p - period) * 1e3 for p in periods]
    return {
        "s3_ticks": float(len(ticks)),
        "s3_rate_hz": round((len(ticks) - 1) / (ticks[-1] - ticks[0]), 2),
        "s3_jitter_ms_p50": round(percentile(jitter, 0.5), 3),
        "s3_jitter_ms_p99": round(percentile(jitter, 0.99), 3),
        "s3_max_gap_periods": round(max(periods) / period, 2),
        "s3_cpu_percent": round(100.0 * out["cpu_s"] / out["wall_s"], 1),
        "s3_timer_missed": float(runner._timer.missed if runner._timer else 0),
    }


if __name__ == "__main__":
    print(run("--quick" in sys.argv))
