"""The mock's packaging: installed as ``eso_offboard_sitl``, no import cycles inside it."""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_package_is_listed_and_only_ours() -> None:
    """pyproject lists packages by hand (the mock is renamed): a new sub-package must be in it."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(cfg["packages"])
    on_disk = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "eso_offboard").rglob("__init__.py")
    }
    assert on_disk - listed == set(), f"packages missing from pyproject.toml: {sorted(on_disk - listed)}"
    assert cfg["package-dir"]["eso_offboard_sitl"] == "sitl/eso_offboard_sitl"
    assert all(n.split(".")[0] in ("eso_offboard", "eso_offboard_sitl") for n in listed), listed


def _imports(path: Path) -> set[str]:
    """Sibling modules of the mock that ``path`` imports (relative or by the installed name)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level == 1:
                out |= {mod.split(".")[0]} if mod else {a.name for a in node.names}
            elif mod.startswith("eso_offboard_sitl."):
                out.add(mod.split(".")[1])
        elif isinstance(node, ast.Import):
            out |= {a.name.split(".")[1] for a in node.names if a.name.startswith("eso_offboard_sitl.")}
    return out


def test_no_import_cycle_in_the_mock() -> None:
    package = ROOT / "sitl" / "eso_offboard_sitl"
    mods = {p.stem: _imports(p) for p in package.glob("*.py") if p.stem != "__init__"}
    graph = {m: {d for d in deps if d in mods} for m, deps in mods.items()}
    assert "vehicle" not in graph["mavserver"]
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in graph[m]:
            assert state.get(d) != 1, f"import cycle: {' -> '.join([*stack, m, d])}"
            if d not in state:
                visit(d, [*stack, m])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])


def test_python_m_runs_the_installed_name() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "eso_offboard_sitl", "--help"], capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0 and "eso_offboard_sitl" in out.stdout
