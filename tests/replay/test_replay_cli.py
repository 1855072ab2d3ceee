"""``eso-offboard replay``: outputs, exit statuses, many files, ``--jobs``, bit-for-bit output."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from eso_offboard.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"
ALL = [
    DATA / n
    for n in (
        "dronekit_flight_cut.tlog",
        "ardusub_small_cut.tlog",
        "ardusub_no_position_cut.tlog",
        "px4_events_topics.ulg",
        "copter_sitl_cut.BIN",
    )
]


def _files(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def test_help_documents_every_exit_status(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    out = capsys.readouterr().out
    for line in (
        "0  every log replayed",
        "2  usage error",
        "3  at least one log has no usable position",
        "4  at least one file could not be read",
        "5  an output could not be written",
    ):
        assert line in out


def test_all_shared_logs_in_one_call_with_a_summary_table(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    code = main(["replay", *map(str, ALL), "--out", str(out), "--no-plot", "--no-progress"])
    cap = capsys.readouterr()
    assert code == 3  # the ArduSub log without position
    assert "ardusub_no_position_cut.tlog: no usable position samples" in cap.err
    table = cap.out.splitlines()
    assert table[0].split()[:3] == ["log", "format", "status"]
    assert [line.split()[0] for line in table[1:6]] == [p.name for p in ALL]
    summary = json.loads((out / "summary.json").read_text())
    assert [Path(s["file"]).name for s in summary["logs"]] == [p.name for p in ALL]
    assert [s["status"] for s in summary["logs"]] == ["ok", "ok", "no_position", "ok", "ok"]
    assert summary["replay_config"]["gate"]["gap_reset_s"] == 1.0
    names = set(_files(out))
    assert names == {"summary.json"} | {f"{p.stem}.csv" for p in ALL if "no_position" not in p.name}
    header = (out / "dronekit_flight_cut.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["time_boot_ms", "time_s", "elapsed_s", "boot", "segment", "event"]
    assert {"sigma_n_m_s2", "force_dist_d_N", "pos_residual_e_m", "mode", "input"} <= set(header)


def test_missing_file_is_status_4_and_the_others_still_replay(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    code = main(["replay", str(ALL[1]), str(tmp_path / "nope.tlog"), "--out", str(out), "--no-plot"])
    assert code == 4
    assert "nope.tlog: cannot open" in capsys.readouterr().err
    assert (out / "ardusub_small_cut.csv").is_file()


def test_bad_config_is_status_2_naming_the_key(tmp_path, capsys) -> None:
    code = main(["replay", str(ALL[1]), "--out", str(tmp_path / "o"), "--set", "replay.gap_rest_s=2"])
    assert code == 2 and "replay.gap_rest_s: unknown key" in capsys.readouterr().err
    code = main(["replay", str(ALL[1]), "--out", str(tmp_path / "o"), "--set", "gate.gap_reset_s=-1"])
    assert code == 2 and "gate.gap_reset_s" in capsys.readouterr().err
    assert main(["replay", str(ALL[1]), "--out", str(tmp_path / "o"), "--jobs", "0"]) == 2


def test_same_input_same_bytes_and_jobs_do_not_change_the_output(tmp_path) -> None:
    logs = [str(ALL[0]), str(ALL[3]), str(ALL[0])]  # a repeated stem gets -2
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert main(["replay", *logs, "--out", str(a), "--no-progress"]) == 0
    assert main(["replay", *logs, "--out", str(b), "--no-progress"]) == 0
    assert main(["replay", *logs, "--out", str(c), "--no-progress", "--jobs", "2"]) == 0
    fa = _files(a)
    assert set(fa) == {
        "summary.json",
        "dronekit_flight_cut.csv",
        "dronekit_flight_cut.png",
        "dronekit_flight_cut-2.csv",
        "dronekit_flight_cut-2.png",
        "px4_events_topics.csv",
        "px4_events_topics.png",
    }
    assert fa == _files(b) == _files(c)
    assert fa["dronekit_flight_cut.csv"] == fa["dronekit_flight_cut-2.csv"]
    assert fa["dronekit_flight_cut.png"][:8] == b"\x89PNG\r\n\x1a\n"


def test_output_does_not_depend_on_the_working_copy_location(tmp_path) -> None:
    """Only the file's own bytes matter (the path is recorded as given)."""
    copy = tmp_path / "elsewhere" / ALL[3].name
    copy.parent.mkdir()
    shutil.copy(ALL[3], copy)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["replay", str(ALL[3]), "--out", str(a), "--no-plot"]) == 0
    assert main(["replay", str(copy), "--out", str(b), "--no-plot"]) == 0
    assert (a / "px4_events_topics.csv").read_bytes() == (b / "px4_events_topics.csv").read_bytes()


def test_progress_bars_go_to_stderr_when_asked(tmp_path, capsys) -> None:
    assert (
        main(["replay", str(ALL[1]), str(ALL[3]), "--out", str(tmp_path / "o"), "--no-plot", "--progress"])
        == 0
    )
    cap = capsys.readouterr()
    assert "logs: 100%" in cap.err and "sample" in cap.err and "sample" not in cap.out
    assert main(["replay", str(ALL[1]), "--out", str(tmp_path / "o"), "--no-plot"]) == 0
    assert "sample/s" not in capsys.readouterr().err  # not a TTY, not asked
