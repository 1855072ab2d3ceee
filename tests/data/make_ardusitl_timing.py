"""Extract the link timing of the recorded ESO circle for the sample-dating tests (see NOTICE).

Run by hand from the repository root:
``.venv/bin/python tests/data/make_ardusitl_timing.py DIR`` with ``DIR`` the folder of the logs
(``../shared/data/logs/ardupilot_sitl``). It reads ``eso_circle_calm.eso-offboard.tlog``,
eso-offboard's own record of its link to ArduCopter SITL (each frame with the time it was sent or
received), and writes ``tests/data/ardusitl_timing.json``: from the first TIMESYNC request on,
for ``SECONDS`` of the flight, every LOCAL_POSITION_NED from the vehicle as
``[arrival_us, time_boot_ms]`` and every TIMESYNC exchange eso-offboard made as
``[sent_us, received_us, tc1_ns]``, times in microseconds from the first request on the
companion's clock (the tlog's). Only timing: no position, no other message.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pymavlink import mavutil

HERE = Path(__file__).parent
SECONDS = 12.0
VEHICLE = (1, 1)  # ArduCopter's system / component; eso-offboard sent as component 191


def timing(tlog: Path) -> dict:
    m = mavutil.mavlink_connection(str(tlog))
    t0: float | None = None
    sent: dict[int, float] = {}
    samples: list[list[int]] = []
    exchanges: list[list[int]] = []
    while True:
        msg = m.recv_match(type=["TIMESYNC", "LOCAL_POSITION_NED"])
        if msg is None:
            break
        t = m.timestamp
        vehicle = (msg.get_srcSystem(), msg.get_srcComponent()) == VEHICLE
        if msg.get_type() == "TIMESYNC":
            if not vehicle and msg.tc1 == 0:
                t0 = t if t0 is None else t0
                sent[msg.ts1] = t
            elif vehicle and msg.tc1 != 0 and msg.ts1 in sent:
                s = sent.pop(msg.ts1)
                exchanges.append([round((s - t0) * 1e6), round((t - t0) * 1e6), int(msg.tc1)])
        elif vehicle and t0 is not None:
            samples.append([round((t - t0) * 1e6), int(msg.time_boot_ms)])
        if t0 is not None and t - t0 > SECONDS:
            break
    return {
        "source": f"{tlog.name} (ArduCopter SITL, ArduPilot master 90700977c553), first {SECONDS:g} s",
        "position": samples,
        "timesync": exchanges,
    }


def main(logs: Path) -> None:
    data = timing(logs / "eso_circle_calm.eso-offboard.tlog")
    (HERE / "ardusitl_timing.json").write_text(json.dumps(data, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
