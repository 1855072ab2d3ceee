"""``eso-offboard mock`` / ``python -m eso_offboard_sitl`` as a subprocess: listens, answers, stops.

The mock in another process runs its own thread on the monotonic clock, which no event loop here
can step: the tests that talk to it (and time how soon it stops) run on the wall clock."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

from eso_offboard_sitl.client import MiniClient


def _spawn(args: list[str]) -> tuple[subprocess.Popen, tuple[str, int]]:
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    m = re.match(r"listening udp ([\d.]+):(\d+) ", line)
    assert m, (
        f"unexpected first line {line!r}; stderr: {proc.stderr.read() if proc.poll() is not None else ''}"
    )
    return proc, (m.group(1), int(m.group(2)))


@pytest.mark.wallclock
def test_eso_offboard_mock_subprocess_talks_records_and_stops_on_sigterm(tmp_path) -> None:
    with MiniClient() as cli:
        proc, addr = _spawn(
            [
                sys.executable,
                "-m",
                "eso_offboard.cli",
                "mock",
                "--autopilot",
                "ardupilot",
                "--target",
                f"127.0.0.1:{cli.address[1]}",
                "--param",
                "GUID_OPTIONS=8",
                "--record",
                str(tmp_path),
                "--fault",
                "heartbeat_stop@30",
            ]
        )
        try:
            hb = cli.wait_for("HEARTBEAT", 5.0)
            assert hb.autopilot == 3 and cli.peer == addr
            cli.send(cli.mav.param_request_read_encode(1, 1, b"GUID_OPTIONS", -1))
            assert cli.wait_for("PARAM_VALUE", 2.0).param_value == 8.0
            assert cli.command(400, 1.0).result == 0
            cli.pump(0.3)
        finally:
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            rc = proc.wait(timeout=5.0)
    assert rc == 0 and time.monotonic() - t0 < 2.0
    assert (tmp_path / "mock.tlog").stat().st_size > 0
    assert (tmp_path / "truth.csv").read_text().count("\n") > 25  # 100 Hz rows for >= 0.3 s


@pytest.mark.wallclock
def test_python_m_sitl_listens_where_asked_and_stops_on_sigint() -> None:
    with MiniClient() as cli:
        proc, addr = _spawn(
            [
                sys.executable,
                "-m",
                "eso_offboard_sitl",
                "--target",
                f"127.0.0.1:{cli.address[1]}",
                "--profile",
                "ideal",
            ]
        )
        try:
            assert cli.wait_for("HEARTBEAT", 5.0).autopilot == 12
            # a second peer that talks to the mock gets answers too
            with MiniClient(sysid=250) as other:
                other.peer = addr
                assert other.command(520, 1.0).target_system == 250
        finally:
            proc.send_signal(signal.SIGINT)
            rc = proc.wait(timeout=5.0)
    assert rc == 0


def test_bad_profile_and_fault_are_refused_with_the_reason() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "eso_offboard_sitl", "--profile", "nope.yaml"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert out.returncode == 2 and "nope.yaml" in out.stderr
    out = subprocess.run(
        [sys.executable, "-m", "eso_offboard_sitl", "--fault", "packet_loss:probability=3"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert out.returncode == 2 and "probability" in out.stderr


def test_sitl_never_imports_eso_offboard() -> None:
    """The mock is an independent implementation: a frame or sign error must show as a failed flight."""
    import ast
    from pathlib import Path

    import eso_offboard_sitl as sitl

    for path in Path(sitl.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            assert not any(n.split(".")[0] == "eso_offboard" for n in names), f"{path.name} imports {names}"


def test_bad_bind_target_and_record_give_one_line_and_exit_2() -> None:
    """Each is refused before "listening" is printed, with one line naming what was wrong."""
    import socket

    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    cases = {
        ("--bind", f"127.0.0.1:{port}"): f"127.0.0.1:{port}",
        ("--target", ":70000"): "70000",
        ("--record", "/proc/x"): "/proc/x",
    }
    try:
        for argv, named in cases.items():
            out = subprocess.run(
                [sys.executable, "-m", "eso_offboard_sitl", *argv], capture_output=True, text=True, timeout=20
            )
            assert out.returncode == 2, (argv, out)
            assert "listening" not in out.stdout, (argv, out.stdout)
            lines = out.stderr.strip().splitlines()
            assert len(lines) == 1 and named in lines[0] and "Traceback" not in out.stderr, (argv, out.stderr)
    finally:
        busy.close()
