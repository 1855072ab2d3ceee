"""Synthetic replay inputs made from the test cuts in ``tests/data`` (nothing downloaded).

- :func:`big_tlog`: the two tlog cuts concatenated again and again up to a size, each copy's
  record timestamps shifted past the previous copy's (the vehicle's ``time_boot_ms`` inside the
  frames is left alone, so each copy reads as a reboot: the payload and its CRC are unchanged);
- :func:`big_dataflash`: the DataFlash cut repeated (DataFlash has no file header: a repeated
  log is a valid log whose clock goes back, i.e. a reboot);
- :func:`big_ulog`: the ULog cut's data messages repeated (the same samples again: duplicates);
- :func:`archive`: a folder of ``n`` logs cycling over all the cuts (tlog, bin, ulg), each a
  copy under its own name.
"""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
TLOGS = (DATA / "dronekit_flight_cut.tlog", DATA / "ardusub_small_cut.tlog")
CUTS = (
    *TLOGS,
    DATA / "copter_sitl_cut.BIN",
    DATA / "px4_events_topics.ulg",
    DATA / "ardusub_no_position_cut.tlog",
)


def _restamped(buf: bytes, shift_us: int) -> tuple[bytes, int]:
    """``buf`` with every CRC-valid record's timestamp moved by ``shift_us``; (bytes, last ts)."""
    from eso_offboard.replay.readers.tlog_framing import frame_tlog

    records, _ = frame_tlog(buf)
    out = bytearray(buf)
    last = 0
    for off, *_ in records:
        ts = int.from_bytes(buf[off : off + 8], "big") + shift_us
        out[off : off + 8] = ts.to_bytes(8, "big")
        last = max(last, ts)
    return bytes(out), last


def big_tlog(path: Path, size_bytes: int) -> Path:
    """Write a tlog of at least ``size_bytes`` made of restamped copies of the tlog cuts."""
    parts = [p.read_bytes() for p in TLOGS]
    shift = 0
    written = 0
    with path.open("wb") as f:
        k = 0
        while written < size_bytes:
            chunk, last = _restamped(parts[k % len(parts)], shift)
            # cut at the last whole record: a truncated tail belongs at the end of the file only
            from eso_offboard.replay.readers.tlog_framing import frame_tlog

            records, _ = frame_tlog(chunk)
            chunk = chunk[: records[-1][2]]
            f.write(chunk)
            written += len(chunk)
            shift = last + 1_000_000 - int.from_bytes(parts[(k + 1) % len(parts)][:8], "big")
            k += 1
    return path


def big_dataflash(path: Path, size_bytes: int) -> Path:
    part = (DATA / "copter_sitl_cut.BIN").read_bytes()
    with path.open("wb") as f:
        for _ in range(-(-size_bytes // len(part))):
            f.write(part)
    return path


def big_ulog(path: Path, size_bytes: int) -> Path:
    """The ULog cut with its data messages (after the first ``D``) repeated up to a size: the
    same samples again and again (duplicates to the replay), for what reading costs."""
    import struct

    buf = (DATA / "px4_events_topics.ulg").read_bytes()
    o = 16  # file header
    while o < len(buf):
        size, typ = struct.unpack_from("<HB", buf, o)
        if typ == ord("D"):
            break
        o += 3 + size
    data = buf[o:]
    with path.open("wb") as f:
        f.write(buf)
        for _ in range(max(0, (size_bytes - len(buf)) // len(data) + 1)):
            f.write(data)
    return path


def archive(folder: Path, n: int) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(n):
        src = CUTS[i % len(CUTS)]
        dst = folder / f"log{i:04d}{src.suffix}"
        shutil.copyfile(src, dst)
        out.append(dst)
    return out
