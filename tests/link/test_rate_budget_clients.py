"""The rate budget in every client of a session (issue 26 item 3): ``eso-offboard proxy`` and
:func:`eso_offboard.connect` refuse the rates a serial vehicle link cannot carry, in the same one
line as ``eso-offboard run`` (:func:`eso_offboard.link.budget.apply_rate_budget` decides for all
three), before the port is opened; with ``runner.rate_budget=fit`` they fly the fitted rates."""

from __future__ import annotations

import pytest

import eso_offboard
from eso_offboard.cli import main
from eso_offboard.link.budget import UNUSED_STREAMS

SLOW = "serial:///dev/does-not-exist:57600"
PROXY = ["proxy", "--vehicle-timeout", "0.3"]


def test_the_proxy_refuses_a_serial_vehicle_link_too_slow_for_its_rates(capsys) -> None:
    assert main([*PROXY, "--connect", SLOW]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "cannot open" not in err  # refused before the port is opened
    (line,) = [x for x in err.splitlines() if "rate budget" in x]
    assert (
        "250 Hz" in line and "serial at 57600 carries 57.6 kbaud" in line and "runner.rate_hz <= 50" in line
    )
    # fitted, it goes on to open the port (which does not exist)
    assert main([*PROXY, "--set", "runner.rate_budget=fit", "--connect", SLOW]) == 2
    assert "cannot open serial:///dev/does-not-exist:57600" in capsys.readouterr().err


def test_connect_refuses_the_same_and_flies_the_fitted_rates_with_fit() -> None:
    with pytest.raises(ValueError, match=r"rate budget: 250 Hz .* serial at 57600 carries 57\.6 kbaud"):
        eso_offboard.connect(SLOW)
    cfg = eso_offboard.load_config("default", {"runner.rate_budget": "fit"})
    vehicle = eso_offboard.connect(SLOW, cfg)
    assert (vehicle.cfg.runner.rate_hz, vehicle.cfg.runner.position_rate_hz) == (50.0, 20.0)
    assert vehicle.runner.stop_streams == tuple(UNUSED_STREAMS.values())
    assert eso_offboard.connect("udpin://127.0.0.1:0").runner.stop_streams == ()  # unlimited: untouched
