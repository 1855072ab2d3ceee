"""What the link's protections cost on the sample-to-setpoint path, measured in the same run.

Per LOCAL_POSITION_NED datagram from the pinned vehicle, answered with one SET_ATTITUDE_TARGET
(the runner's send-on-sample path, without the control tick): ``VehicleLink._on_bytes`` with
signing off (the fast struct paths) and on (pymavlink's parser and packer, SHA-256 both ways);
and the cost of one datagram of hostile traffic from another source (a valid spoofed frame, and
3-byte ``FD FF 00``), which is what a flood costs the event loop. Ratios are against the
unsigned vehicle datagram. No sockets: the datagrams go straight into the receive path.

    .venv/bin/python scripts/benchmarks/link_security.py
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
os.environ.setdefault("MAVLINK20", "1")


def _per_datagram_us(feed, frames, repeats: int, reset=None) -> float:  # type: ignore[no-untyped-def]
    runs = []
    for _ in range(repeats):
        if reset is not None:
            reset()
        t0 = time.perf_counter()
        for f in frames:
            feed(f)
        runs.append((time.perf_counter() - t0) / len(frames) * 1e6)
    return statistics.median(runs)


def run(quick: bool = False) -> dict[str, float]:
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    from eso_offboard.link.guard import SetpointGuard
    from eso_offboard.link.mavlink import VehicleLink
    from eso_offboard.link.signing import enable_signing, passphrase_to_key

    n, repeats = (500, 3) if quick else (2000, 7)
    vehicle, other = ("udp", "127.0.0.1", 14580), ("udp", "127.0.0.1", 40000)
    out: dict[str, float] = {}
    for key in (None, passphrase_to_key("bench")):
        link = VehicleLink(
            "udpin://127.0.0.1:0", guard=SetpointGuard(), identify_window_s=0.0, signing_key=key
        )
        ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        if key is not None:
            enable_signing(ap, key, sign_outgoing=True)
        link._on_bytes(ap.heartbeat_encode(2, 12, 0, 0, 0).pack(ap), vehicle)
        frames = [
            ap.local_position_ned_encode(1000 + i, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3).pack(ap) for i in range(n)
        ]
        link.on_position = lambda s, t, link=link: link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        parser = link.parser(vehicle)
        name = "signed" if key else "unsigned"
        out[f"vehicle_{name}_us"] = _per_datagram_us(
            lambda d, link=link: link._on_bytes(d, vehicle),
            frames,
            repeats,
            reset=parser.mav.signing.stream_timestamps.clear,  # the same signed frames again
        )
        assert link.stats.setpoints_sent == n * repeats
        if key is None:
            spoof = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
            spoofed = [spoof.local_position_ned_encode(i, 9.0, 0, 0, 0, 0, 0).pack(spoof) for i in range(n)]
            out["foreign_frame_us"] = _per_datagram_us(
                lambda d, link=link: link._on_bytes(d, other), spoofed, repeats
            )
            out["foreign_partial_us"] = _per_datagram_us(
                lambda d, link=link: link._on_bytes(d, other), [b"\xfd\xff\x00"] * n, repeats
            )
    base = out["vehicle_unsigned_us"]
    out["signed_ratio"] = out["vehicle_signed_us"] / base
    out["foreign_frame_ratio"] = out["foreign_frame_us"] / base
    out["foreign_partial_ratio"] = out["foreign_partial_us"] / base
    return out


if __name__ == "__main__":
    import logging

    logging.disable(logging.WARNING)  # the ignored traffic is logged; not the point here
    for k, v in run("--quick" in sys.argv).items():
        print(f"  {k:28s} {v:8.2f}")
