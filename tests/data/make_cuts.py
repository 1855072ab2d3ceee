"""Regenerate the small cuts of the shared real logs in this directory (see NOTICE).

Run once by hand from the repository root: ``.venv/bin/python tests/data/make_cuts.py DIR`` with
``DIR`` the shared log directory. The tests only read the cuts, never the originals. Every cut is
made of whole records of the original (byte ranges that start at record boundaries), so each
quirk is the original's, not a synthetic one.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

from eso_offboard.replay.readers.tlog_framing import frame_tlog

HERE = Path(__file__).parent


def _tlog_ranges(src: Path, dst: Path, ranges_s: list[tuple[float, float | None]]) -> None:
    """Keep the records whose host timestamp lies in one of ``ranges_s`` (s from the first record;
    ``None`` = to the end of the file, including a truncated tail)."""
    buf = src.read_bytes()
    records, _ = frame_tlog(buf)
    t0 = int.from_bytes(buf[0:8], "big")
    out = bytearray()
    for a, b in ranges_s:
        starts = [r[0] for r in records if (int.from_bytes(buf[r[0] : r[0] + 8], "big") - t0) * 1e-6 >= a]
        lo = starts[0]
        if b is None:
            hi = len(buf)
        else:
            later = [r[0] for r in records if (int.from_bytes(buf[r[0] : r[0] + 8], "big") - t0) * 1e-6 >= b]
            hi = later[0]
        out += buf[lo:hi]
    dst.write_bytes(bytes(out))


def _tlog_filter(src: Path, dst: Path, names: set[str], ranges_s: tuple[float, float]) -> None:
    """Keep the records of the message types ``names`` whose host timestamp lies in
    ``ranges_s`` (s from the first record), whole, in order."""
    from eso_offboard.replay.readers.tlog_framing import NAME_TO_ID

    ids = {NAME_TO_ID[n] for n in names}
    buf = src.read_bytes()
    records, _ = frame_tlog(buf)
    t0 = int.from_bytes(buf[0:8], "big")
    out = bytearray()
    for start, _, end, msgid, _, _ in records:
        t = (int.from_bytes(buf[start : start + 8], "big") - t0) * 1e-6
        if msgid in ids and ranges_s[0] <= t < ranges_s[1]:
            out += buf[start:end]
    dst.write_bytes(bytes(out))


def _tlog_head(src: Path, dst: Path, max_bytes: int) -> None:
    """The records that start before ``max_bytes`` (cut at a record boundary)."""
    buf = src.read_bytes()
    records, _ = frame_tlog(buf)
    end = max(r[2] for r in records if r[2] <= max_bytes)
    dst.write_bytes(buf[:end])


def _dataflash_filter(src: Path, dst: Path, keep: set[str]) -> None:
    """Keep FMT/FMTU/UNIT/MULT and the message types in ``keep``, whole messages, in order."""
    buf = src.read_bytes()
    lengths = {0x80: 89}
    names = {0x80: "FMT"}
    out = bytearray()
    p = 0
    while p + 3 <= len(buf):
        if buf[p] != 0xA3 or buf[p + 1] != 0x95 or buf[p + 2] not in lengths:
            p += 1
            continue
        t = buf[p + 2]
        n = lengths[t]
        msg = buf[p : p + n]
        if t == 0x80:
            ftype, flen = msg[3], msg[4]
            name = struct.unpack("4s", msg[5:9])[0].rstrip(b"\0").decode()
            lengths[ftype], names[ftype] = flen, name
        if names[t] in keep or names[t] in ("FMT", "FMTU", "UNIT", "MULT"):
            out += msg
        p += n
    dst.write_bytes(bytes(out))


def main(shared: Path) -> None:
    sitl = shared / "ardupilot_sitl"
    _dataflash_filter(
        sitl / "loiter_handback.BIN", HERE / "loiter_handback_cut.BIN", {"XKF1", "MODE", "ARM", "EV", "MSG"}
    )
    _tlog_filter(
        sitl / "loiter_handback.tlog", HERE / "loiter_handback_cut.tlog", {"HEARTBEAT", "LOCAL_POSITION_NED"},
        (60.0, 84.0),
    )
    _tlog_ranges(
        shared / "dronekit-python__flight.tlog",
        HERE / "dronekit_flight_cut.tlog",
        [(225.0, 262.0), (455.0, 600.0), (1357.0, None)],
    )
    _tlog_head(shared / "ardusub_log_tools__small.tlog", HERE / "ardusub_small_cut.tlog", 400_000)
    _tlog_head(
        shared / "ardusub_log_tools__2023-04-18_11-03-34.tlog", HERE / "ardusub_no_position_cut.tlog", 250_000
    )
    from pyulog import ULog

    topics = ["vehicle_local_position", "vehicle_attitude", "vehicle_thrust_setpoint", "vehicle_status",
              "hover_thrust_estimate", "vehicle_land_detected"]  # fmt: skip
    ULog(str(shared / "pyulog__sample_px4_events.ulg"), topics).write_ulog(
        str(HERE / "px4_events_topics.ulg")
    )
    _dataflash_filter(
        shared / "autonomous-uavs-simulation-analysis__00000019.BIN",
        HERE / "copter_sitl_cut.BIN",
        {"XKF1", "XKQ", "ATT", "CTUN", "MODE", "ARM", "EV", "PARM", "MSG"},
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
