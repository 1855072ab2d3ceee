"""scripts/benchmarks/sitl_log_compare.py run short (one seed, 8 s of the circle instead of 30):
it flies its three rows on the mock's ArduPilot personality with the fitted profile, to the end
(the first with the log's code, a git archive of its revision in a subprocess), and prints the
log's figure, the mock's and their ratio. The 30 s figures are in its own run (its docstring);
this checks the script, not the ratio."""

from __future__ import annotations

import math

import pytest
from benchmarks import sitl_log_compare as slc

pytestmark = pytest.mark.flight


def test_the_comparison_runs_short_and_reports_both_figures(capsys) -> None:
    out = slc.main(["--seeds", "1", "--duration", "8"])
    text = capsys.readouterr().out
    assert "log eso_circle_calm: own RMS 0.0957 m" in text and "ratio mock / log" in text
    assert len(out["rows"]) == 3 and slc.LOG_CODE in out["rows"][0]["flight"]
    for row in out["rows"]:
        assert row["exit"] == [0], row
        assert 0.0 < row["mock_own_rms_m"] and math.isfinite(row["ratio"]), row
    for row in out["rows"][1:]:  # today's code (the log's flies its dating bug: 0.32 m on this seed)
        assert row["mock_own_rms_m"] < 0.1, row
