"""The README's library example runs as printed and does what it claims."""

import contextlib
import io
import math
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _library_blocks():
    text = README.read_text()
    section = text[text.index("### Library") :]
    section = section[: section.index("<!-- /section:usage -->")]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_simulator_loop_example_tracks_the_helix_and_estimates_the_wind():
    code = _library_blocks()[0]
    ns: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md:library-example", "exec"), ns)
    assert "position error" in out.getvalue()
    assert ns["err_m"] < 0.01
    wind_accel = tuple(w / ns["mass"] for w in ns["wind_n"])
    assert ns["eso"].sigma_m_s2 == pytest.approx(wind_accel, abs=1e-3)


def test_pipeline_example_runs(monkeypatch):
    monkeypatch.chdir(README.parent)
    code = _library_blocks()[1]
    ns: dict = {}
    exec(compile(code, "README.md:pipeline-example", "exec"), ns)
    out = ns["out"]
    assert abs(math.sqrt(sum(x * x for x in out.q_wxyz)) - 1.0) < 1e-12 and 0.0 <= out.thrust_norm <= 1.0
