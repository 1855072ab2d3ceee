"""A companion-board install needs only what flight needs: the package's own dependencies are
numpy, pymavlink, mavsdk and pyyaml; the flight path imports nothing else; without the extras the
replay still replays (no plot, no progress bar) and a PX4 log is refused with the extra to install."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

from eso_offboard.extras import EXTRA_OF

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parents[1] / "data"
CORE = {"numpy", "pymavlink", "mavsdk", "pyyaml"}

# blocks every optional module, as on a machine where only `pip install eso-offboard` ran
BLOCK = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {extras}:
            raise ModuleNotFoundError(f"No module named {{name!r}}")
        return None
sys.meta_path.insert(0, Block())
"""


def _name(req: str) -> str:
    for sep in "<>=!~[; ":
        req = req.split(sep)[0]
    return req.lower()


def test_the_package_depends_on_the_flight_packages_only_and_each_optional_module_has_its_extra() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert {_name(r) for r in project["dependencies"]} == CORE
    extras = project["optional-dependencies"]
    for module, extra in EXTRA_OF.items():
        assert module in {_name(r) for r in extras[extra]}, (module, extra)


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_the_flight_path_imports_no_optional_module() -> None:
    code = (
        "import sys, json\n"
        "import eso_offboard.cli, eso_offboard.api, eso_offboard.runner.session, eso_offboard.proxy.server\n"
        "import eso_offboard.link.mavlink, eso_offboard.runner.mockflight, eso_offboard_sitl.vehicle\n"
        "from eso_offboard.cli import main\n"
        "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {sorted(EXTRA_OF)!r})))\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_without_the_extras_a_tlog_replays_without_its_plot_and_a_ulog_names_the_extra(
    tmp_path: Path,
) -> None:
    files = [str(DATA / "dronekit_flight_cut.tlog"), str(DATA / "px4_events_topics.ulg")]
    code = BLOCK.format(extras=set(EXTRA_OF)) + (
        "import json\n"
        "from pathlib import Path\n"
        "from eso_offboard.config import load_config\n"
        "from eso_offboard.replay.batch import replay_files\n"
        f"files = [Path(f) for f in {files!r}]\n"
        f"b = replay_files(files, Path({str(tmp_path)!r}), load_config('default'), plot=True,\n"
        "                 show_progress=True)\n"
        "print(json.dumps([{'status': s['status'], 'outputs': s.get('outputs'),\n"
        "                   'message': s.get('message', '')} for s in b.logs]))\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr[-2000:]
    tlog, ulog = json.loads(out.stdout.strip().splitlines()[-1])
    assert tlog["outputs"] and "csv" in tlog["outputs"] and "png" not in tlog["outputs"]
    assert "pip install 'eso-offboard[plots]'" in out.stderr
    assert "pip install 'eso-offboard[replay]'" in ulog["message"] and ulog["status"] != tlog["status"]
