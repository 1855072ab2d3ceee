"""The library examples of docs/library.md and the README run as printed and do what they claim."""

import contextlib
import io
import math
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "library.md"


def _library_blocks():
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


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


def test_loop_example_runs():
    code = _library_blocks()[1]
    ns: dict = {}
    exec(compile(code, "docs/library.md:loop-example", "exec"), ns)
    sp = ns["sp"]
    assert sp.valid and abs(math.sqrt(sum(x * x for x in sp.q_wxyz)) - 1.0) < 1e-12
    assert 0.0 <= sp.thrust <= 1.0


def test_the_readme_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", (DOC.parents[1] / "README.md").read_text(), re.S)
    (code,) = [b for b in blocks if "build_loop" in b]  # the API block is examples/fly_waypoints.py
    ns: dict = {}
    exec(compile(code, "README.md:example", "exec"), ns)
    assert ns["sp"].valid
