"""Replay at scale: streaming framing equals whole-file framing, format told by content, DataFlash
noise summarised, argument ranges, outputs never half-written (issue: replay a fleet's archive)."""

from __future__ import annotations

import errno
import io
import json
import random
from pathlib import Path

import pytest

from eso_offboard.cli import main
from eso_offboard.replay import outputs
from eso_offboard.replay.clock import flag_time_outliers, time_outliers
from eso_offboard.replay.readers import detect_format, read_log
from eso_offboard.replay.readers.tlog_framing import frame_tlog, iter_tlog
from eso_offboard.samples import PositionSample

DATA = Path(__file__).resolve().parents[1] / "data"
TLOGS = [
    DATA / n for n in ("dronekit_flight_cut.tlog", "ardusub_small_cut.tlog", "ardusub_no_position_cut.tlog")
]


@pytest.mark.parametrize("path", TLOGS, ids=lambda p: p.stem)
def test_windowed_framing_equals_framing_the_whole_file(path) -> None:
    """Damage (flipped bytes, inserted garbage longer than the window) anywhere relative to the
    window edges: the 4 KiB window gives the same records and damage offsets as one buffer."""
    buf = path.read_bytes()
    rng = random.Random(len(buf))
    for trial in range(12):
        b = bytearray(buf)
        if trial:
            for _ in range(rng.randint(1, 6)):
                b[rng.randrange(len(b))] ^= rng.randrange(1, 256)
            at = rng.randrange(len(b))
            b[at:at] = rng.randbytes(rng.choice((3, 700, 20_000)))
        whole = frame_tlog(bytes(b))
        issues: list[object] = []
        windowed = [rec for rec, _ in iter_tlog(io.BytesIO(bytes(b)), issues.append, None, chunk=4096)]
        assert (windowed, issues) == whole, trial


def test_streamed_time_outlier_flags_match_the_whole_list() -> None:
    rng = random.Random(4)
    times = [1000 + 100 * i for i in range(400)]
    for i in rng.sample(range(1, 399), 12):
        times[i] = rng.choice((900_000, -500_000))
    samples = [PositionSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) for t in times]
    flagged = {i for i, (_, bad) in enumerate(flag_time_outliers(samples, 2000, max_pending=3)) if bad}
    assert flagged == time_outliers(samples, 2000) and len(flagged) >= 10


def test_format_comes_from_the_content_not_the_suffix(tmp_path) -> None:
    renamed = tmp_path / "really_a_tlog.bin"
    renamed.write_bytes(TLOGS[0].read_bytes())
    ulog_as_tlog = tmp_path / "px4.tlog"
    ulog_as_tlog.write_bytes((DATA / "px4_events_topics.ulg").read_bytes())
    assert detect_format(renamed) == "tlog" and detect_format(ulog_as_tlog) == "ulog"
    out = tmp_path / "out"
    assert main(["replay", str(renamed), "--out", str(out), "--no-plot", "--no-progress"]) == 0
    s = json.loads((out / "summary.json").read_text())["logs"][0]
    assert s["format"] == "tlog" and s["position_samples"]["used"] == 339
    # a damaged start: the DataFlash magic first seen inside the first block
    damaged = tmp_path / "damaged_start.bin"
    damaged.write_bytes(b"\x00" * 300 + (DATA / "copter_sitl_cut.BIN").read_bytes())
    assert detect_format(damaged) == "dataflash"


def test_random_bytes_are_unreadable_fast_and_quiet(tmp_path, capfd) -> None:
    rng = random.Random(9)
    noise = tmp_path / "noise.bin"
    noise.write_bytes(rng.randbytes(3_000_000))
    out = tmp_path / "out"
    assert main(["replay", str(noise), "--out", str(out), "--no-progress"]) == 4
    err = capfd.readouterr().err.splitlines()
    assert len(err) <= 3 and "no MAVLink tlog, DataFlash or ULog content" in err[0]
    s = json.loads((out / "summary.json").read_text())["logs"][0]
    assert s["status"] == "unreadable" and s["integrity"]["issues"][0]["length"] == 3_000_000


def test_dataflash_with_a_garbage_tail_reports_offsets_without_printing_each_byte(tmp_path, capfd) -> None:
    good = (DATA / "copter_sitl_cut.BIN").read_bytes()
    path = tmp_path / "tail.bin"
    path.write_bytes(good + random.Random(2).randbytes(400_000))
    out = tmp_path / "out"
    code = main(["replay", str(path), "--out", str(out), "--no-plot", "--no-progress"])
    err = capfd.readouterr().err.splitlines()
    assert code == 0 and len(err) < 20, err[:5]
    s = json.loads((out / "summary.json").read_text())["logs"][0]
    assert s["position_samples"]["used"] >= 635  # every message before the damage is kept
    tail = [i for i in s["integrity"]["issues"] if i["offset"] + i["length"] == path.stat().st_size]
    assert tail and tail[0]["kind"] == "garbage" and tail[0]["offset"] >= len(good) - 600


@pytest.mark.parametrize("value", ["0", "-1", "256", "1e20", "x"])
def test_sysid_out_of_range_is_a_usage_error(tmp_path, capsys, value) -> None:
    code = main(["replay", str(TLOGS[1]), "--out", str(tmp_path / "o"), "--sysid", value])
    assert code == 2 and "--sysid must be" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_sysid_in_range_is_used(tmp_path) -> None:
    data = read_log(TLOGS[1], 1)
    assert data.info.source == (1, 1)


def _fail_after(monkeypatch, name: str, budget: int) -> None:
    """Writes to files called ``.name.part`` fail with ENOSPC once ``budget`` bytes are written."""
    real = outputs.AtomicFile.write
    written = {"n": 0}

    def write(self, text: str) -> None:
        if self.path.name == name:
            written["n"] += len(text)
            if written["n"] > budget:
                self.discard()
                raise outputs.OutputError(errno.ENOSPC, f"cannot write {self.path}: No space left on device")
        real(self, text)

    monkeypatch.setattr(outputs.AtomicFile, "write", write)


def test_a_log_that_cannot_be_written_is_status_5_and_leaves_no_part(tmp_path, monkeypatch, capsys) -> None:
    _fail_after(monkeypatch, "dronekit_flight_cut.csv", 10_000)
    out = tmp_path / "out"
    code = main(["replay", str(TLOGS[0]), str(TLOGS[1]), "--out", str(out), "--no-plot", "--no-progress"])
    assert code == 5 and "No space left on device" in capsys.readouterr().err
    logs = json.loads((out / "summary.json").read_text())["logs"]
    assert logs[0]["status"] == "unwritable" and logs[0]["exit_status"] == 5
    assert logs[0]["integrity"]["issue_counts"] == {"bad_crc": 193, "truncated": 1}  # damage still reported
    assert logs[1]["status"] == "ok" and logs[1]["exit_status"] == 0
    assert sorted(p.name for p in out.iterdir()) == ["ardusub_small_cut.csv", "summary.json"]


def test_summary_is_complete_or_absent_with_a_message(tmp_path, monkeypatch, capsys) -> None:
    out = tmp_path / "out"
    assert main(["replay", str(TLOGS[1]), "--out", str(out), "--no-plot", "--no-progress"]) == 0
    before = (out / "summary.json").read_bytes()
    _fail_after(monkeypatch, "summary.json", 100)
    assert main(["replay", str(TLOGS[1]), "--out", str(out), "--no-plot", "--no-progress"]) == 5
    err = capsys.readouterr().err
    assert "summary.json not written" in err and "No space left on device" in err
    assert (out / "summary.json").read_bytes() == before  # the old one, whole; no part left
    assert not list(out.glob(".*.part"))
