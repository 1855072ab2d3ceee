"""docs/quality.md R11: truncated, corrupted and garbage-tailed tlogs. Every complete message is kept,
damage is reported with its byte offset, the exit status is documented (0: damage is a warning)."""

from __future__ import annotations

import json
import os
import random
from pathlib import Path

import pytest

from eso_offboard.cli import main
from eso_offboard.replay.readers.tlog_framing import frame_tlog

DATA = Path(__file__).resolve().parents[1] / "data"
SMALL = DATA / "ardusub_small_cut.tlog"  # MAVLink 2, 4 bad-CRC frames
DRONEKIT = DATA / "dronekit_flight_cut.tlog"  # MAVLink 1, bad CRCs, truncated tail


@pytest.fixture(scope="module")
def logs():
    out = {}
    for path in (SMALL, DRONEKIT):
        buf = path.read_bytes()
        records, issues = frame_tlog(buf)
        out[path.name] = (buf, records, issues)
    return out


def test_framing_keeps_exactly_the_messages_mavutil_decodes(logs) -> None:
    """Independent check: pymavlink's own robust parser finds the same complete messages."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    for path in (SMALL, DRONEKIT):
        _, records, issues = logs[path.name]
        conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
        good = bad = 0
        while (msg := conn.recv_msg()) is not None:
            if msg.get_type() == "BAD_DATA":
                bad += 1
            else:
                good += 1
        assert len(records) == good
        assert sum(1 for i in issues if i.kind == "bad_crc") == bad
    _, _, issues = logs[DRONEKIT.name]
    assert issues[-1].kind == "truncated" and issues[-1].offset + issues[-1].length == DRONEKIT.stat().st_size
    assert all(i.detail.startswith("bad CRC: msgid 142 from 255:0") for i in issues[:-1])


@pytest.mark.parametrize("name", [SMALL.name, DRONEKIT.name])
def test_fifty_random_truncations_keep_every_complete_record(logs, name) -> None:
    buf, records, issues = logs[name]
    starts = {r[0] for r in records} | {i.offset for i in issues}
    spans = sorted([(r[0], r[2]) for r in records] + [(i.offset, i.offset + i.length) for i in issues])
    rng = random.Random(11 if name == SMALL.name else 12)
    cuts = [rng.randrange(1, len(buf)) for _ in range(48)] + [spans[5][0], spans[5][0] + 3]
    for cut in cuts:
        r2, i2 = frame_tlog(buf[:cut])
        assert r2 == [r for r in records if r[2] <= cut], cut
        expected = [i for i in issues if i.offset + i.length <= cut]
        if cut not in starts:
            straddling = next(a for a, b in spans if a < cut < b)
            assert i2[-1].kind == "truncated" and i2[-1].offset == straddling, cut
            assert i2[-1].length == cut - straddling
            i2 = i2[:-1]
        assert i2 == expected, cut


def test_corrupted_bytes_lose_only_the_damaged_frames(logs) -> None:
    buf, records, _ = logs[SMALL.name]
    good = {(r[0], r[2]) for r in records}
    rng = random.Random(5)
    for _ in range(40):
        damaged = bytearray(buf)
        hits = sorted(rng.randrange(len(buf)) for _ in range(rng.randint(1, 4)))
        for h in hits:
            damaged[h] ^= rng.randrange(1, 256)
        r2, i2 = frame_tlog(bytes(damaged))
        kept = {(r[0], r[2]) for r in r2}
        for off, end in good:
            touched = any(off + 8 <= h < end for h in hits)
            if touched:
                assert (off, end) not in kept
                h = next(h for h in hits if off + 8 <= h < end)
                assert any(i.offset <= h < i.offset + i.length for i in i2), (off, h)
            else:  # untouched frame (a damaged timestamp alone does not lose the message)
                assert (off, end) in kept, (off, hits)
        assert kept <= good


def test_trailing_garbage_is_reported_at_its_offset_and_nothing_is_lost(logs) -> None:
    buf, records, issues = logs[SMALL.name]
    rng = random.Random(9)
    tails = [bytes(rng.randrange(256) for _ in range(rng.randint(1, 3000))) for _ in range(12)]
    tails += [
        b"\0" * 700,
        b"\xfd" * 40,
        buf[records[7][0] : records[7][0] + 20],
    ]  # zeros, magics, a cut record
    for tail in tails:
        r2, i2 = frame_tlog(buf + tail)
        assert r2 == records
        new = i2[len(issues) :]
        assert i2[: len(issues)] == issues
        assert new and new[0].offset == len(buf) and new[0].kind in ("garbage", "truncated")
        assert new[-1].offset + new[-1].length == len(buf) + len(tail)


def _replay_cli(tmp_path: Path, data: bytes, capsys) -> tuple[int, str, dict]:
    path = tmp_path / "damaged.tlog"
    path.write_bytes(data)
    out = tmp_path / "out"
    code = main(["replay", str(path), "--out", str(out), "--no-plot", "--no-progress"])
    err = capsys.readouterr().err
    return code, err, json.loads((out / "summary.json").read_text())["logs"][0]


def test_cli_names_the_byte_offset_and_exits_0_for_a_truncated_log(tmp_path, logs, capsys) -> None:
    buf, records, _ = logs[SMALL.name]
    last, _, last_end = records[-1][:3]
    code, err, summary = _replay_cli(tmp_path, buf[: last + 20], capsys)
    assert code == 0
    assert f"1 x truncated (first at byte offset {last}" in err
    assert summary["status"] == "ok"
    assert summary["integrity"]["issues"][-1] == {
        "kind": "truncated",
        "offset": last,
        "length": 20,
        "detail": f"last record cut off (needs {last_end - last} bytes)",
    }
    assert summary["messages"] == len(records) - 1


def test_cli_names_the_byte_offset_of_garbage(tmp_path, logs, capsys) -> None:
    buf, records, _ = logs[SMALL.name]
    mid = records[500][0]
    data = buf[:mid] + b"\x55" * 333 + buf[mid:]
    code, err, summary = _replay_cli(tmp_path, data, capsys)
    assert code == 0 and f"1 x garbage (first at byte offset {mid}" in err
    assert summary["messages"] == len(records)
