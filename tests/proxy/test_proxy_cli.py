"""``eso-offboard proxy`` refuses bad input with one line and the usage status."""

from __future__ import annotations

import socket

import pytest
from proxy_helpers import proxy_argv

from eso_offboard.cli import main


def test_a_malformed_serve_url_is_refused_naming_the_flag(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["proxy", "--serve", "bogus://x", "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--serve bogus://x" in err[0] and "unknown scheme" in err[0]


def test_a_bad_config_key_is_refused(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["proxy", "--set", "reference.timeout_s=-1", "--no-record"]) == 2
    assert "reference.timeout_s" in capsys.readouterr().err


@pytest.mark.wallclock  # the command line's own loop (run_realtime), as a user runs it
def test_no_vehicle_within_the_timeout_exits_2(capsys) -> None:  # type: ignore[no-untyped-def]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(proxy_argv(port, 0.5)) == 2
    assert "0 planner targets flown" in capsys.readouterr().err
