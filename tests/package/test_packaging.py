"""The wheel: only names of ours, the bundled configs inside, and a short mock flight flown from a
fresh venv outside the checkout with the packaged defaults (in simulated time, as the tests fly:
the packaged ``eso_offboard.clock`` steps the mock and the runner together)."""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OURS = {"eso_offboard", "eso_offboard_sitl"}

FLIGHT = """
import json, eso_offboard
from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import fly_mock
cfg = load_config("default", {"supervisor.engage": "auto", "supervisor.auto_arm": True,
                              "trajectory.kind": "hover", "supervisor.duration_s": 4.0})
r = run_simulated(fly_mock(cfg, disturbance="none"))
print(json.dumps({"file": eso_offboard.__file__, "exit": r.exit_code, "rms": r.rms_pos_err_m,
                  "flight_gains": cfg.controller != load_config(None).controller}))
"""

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


@pytest.mark.timeout(300)
def test_wheel_installs_into_a_fresh_venv_and_flies_with_the_packaged_defaults(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(dist),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = dist.glob("eso_offboard-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == OURS, top
    assert {"eso_offboard/configs/default.yaml", "eso_offboard/configs/paper.yaml"} <= set(names)

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    # the dependencies come from this environment's site-packages (a plain path: its .pth files,
    # and so the editable install of the checkout, are not processed)
    site = Path(
        subprocess.check_output(
            [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True
        ).strip()
    )
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", str(wheel)],
        check=True,
        capture_output=True,
    )
    work = tmp_path / "elsewhere"
    work.mkdir()
    listed = subprocess.run(
        [venv / "bin" / "eso-offboard", "configs"], cwd=work, capture_output=True, text=True
    )
    assert listed.returncode == 0 and "default" in listed.stdout and "paper" in listed.stdout
    out = subprocess.run([py, "-c", FLIGHT], cwd=work, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["file"].startswith(str(venv)), res
    assert res["flight_gains"]  # the bundled default's gains, not the dataclass (paper) defaults
    assert res["exit"] == 0 and res["rms"] < 0.05, res
