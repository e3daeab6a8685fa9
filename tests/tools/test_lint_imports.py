"""The layering contracts bite: an import planted from the core into a solver, or from any
module of the package into the top-level ``grassland.cli``, breaks the lint."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

FOLDERS = ("grassland", "formulations", "heuristics", "baselines")


def _copy_tree(into: Path) -> Path:
    for folder in FOLDERS:
        shutil.copytree(ROOT / folder, into / folder, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", into / "pyproject.toml")
    return into


def _lint(root: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "tools" / "lint_imports.py"), "--root", str(root)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.fixture(scope="module")
def clean_tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _copy_tree(tmp_path_factory.mktemp("clean"))


def test_the_tree_keeps_every_contract(clean_tree: Path) -> None:
    out = _lint(clean_tree)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "0 broken" in out.stdout


@pytest.mark.parametrize(
    ("module", "planted", "contract"),
    [
        ("grassland/core/tours.py", "import grassland.heuristics.moves", "core model imports no"),
        ("grassland/core/evaluator.py", "import pyomo.environ", "core model imports no"),
        ("formulations/milp.py", "import grassland.heuristics.ha", "Formulations never import"),
        ("heuristics/moves.py", "import ortools", "Heuristics use neither"),
        ("heuristics/ha.py", "import grassland.app.store", "Layers"),
    ],
)
def test_a_planted_import_breaks_the_lint(
    tmp_path: Path, module: str, planted: str, contract: str
) -> None:
    root = _copy_tree(tmp_path)
    path = root / module
    path.write_text(path.read_text() + f"\n{planted}  # planted by the test\n")
    out = _lint(root)
    assert out.returncode != 0
    broken = [line for line in out.stdout.splitlines() if line.endswith("BROKEN")]
    assert any(contract in line for line in broken), out.stdout


def test_imports_of_the_top_and_of_the_field_break_their_contracts(tmp_path: Path) -> None:
    """Planted together (one lint run): the app and the field importing ``grassland.cli``, and
    the app importing the field; each names its contract."""
    root = _copy_tree(tmp_path)
    plants = {"grassland/app/store.py": "import grassland.cli",
              "grassland/field/geo.py": "from grassland import cli",
              "grassland/app/score.py": "import grassland.field.geo"}  # fmt: skip
    for module, planted in plants.items():
        path = root / module
        path.write_text(path.read_text() + f"\n{planted}  # planted by the test\n")
    out = _lint(root)
    assert out.returncode != 0
    broken = [line for line in out.stdout.splitlines() if line.endswith("BROKEN")]
    for contract in ("imports grassland.cli", "never imports the field layer"):
        assert any(contract in line for line in broken), out.stdout
    for module in ("grassland.app.store", "grassland.field.geo"):
        assert f"{module} -> grassland.cli" in out.stdout, out.stdout


def test_the_picture_of_the_layers_is_drawn_from_the_imports(tmp_path: Path) -> None:
    """``--layers``: an arrow per pair of layers some module imports across, counted; a
    planted import from the core into the app adds the arrow the contracts forbid."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import lint_imports as li
    finally:
        sys.path.pop(0)
    edges, _ = li.graph(ROOT)
    picture = li.mermaid(edges)
    assert picture.startswith("flowchart TD\n")
    arrows = {(m[1], m[2]) for m in re.finditer(r"^ +(\w+)(?:\[[^]]*\])? -->\|\d+\| (\w+)",
                                                picture, re.MULTILINE)}  # fmt: skip
    assert {("cli", "app"), ("cli", "field"), ("app", "core"), ("heuristics", "core")} <= arrows
    assert not any(line.strip().startswith("core -->") for line in picture.splitlines())
    planted = {k: set(v) for k, v in edges.items()}
    planted["grassland.core.tours"].add("grassland.app.store")
    assert "core -->|1| app" in li.mermaid(planted)
    assert li.layer_of("grassland.app.report.load") == "app"
    assert li.layer_of("grassland.__main__") == "cli"
    assert li.layer_of("grassland._numba_cache") == "package"


def test_sizes_count_lines_and_parameters(tmp_path: Path) -> None:
    pkg = tmp_path / "grassland"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    code = "def f(a, b, *, c):\n    x = 1\n    return x\n\n\ndef g():\n    pass\n"
    (pkg / "m.py").write_text(code)
    for folder in ("formulations", "heuristics", "baselines"):
        (tmp_path / folder).mkdir()
    out = _sizes(tmp_path)
    assert "2 modules, 7 lines" in out
    assert "- grassland.m.f: 3 lines, 3 parameters" in out.splitlines()[-2]


def _sizes(root: Path) -> str:
    cmd = [sys.executable, str(ROOT / "tools" / "lint_imports.py"), "--root", str(root), "--sizes"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_string_imports_of_the_package_are_listed(tmp_path: Path) -> None:
    """An ``importlib.import_module("grassland...")`` with a literal name is an edge of the
    circle check's graph, and ``--imports`` names it (a name outside the package is not)."""
    pkg = tmp_path / "grassland"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "m.py").write_text("import importlib\n\n\ndef f():\n"
                              "    importlib.import_module('grassland.x')\n"
                              "    return importlib.import_module('json')\n")  # fmt: skip
    for folder in ("formulations", "heuristics", "baselines"):
        (tmp_path / folder).mkdir()
    cmd = [sys.executable, str(ROOT / "tools" / "lint_imports.py"), "--root", str(tmp_path),
           "--imports"]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60).stdout
    assert "string import: grassland.m:5 loads grassland.x by name" in out
    (pkg / "x.py").write_text("from grassland import m\n")
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import lint_imports as li
    finally:
        sys.path.pop(0)
    assert li.circles(li.graph(tmp_path)[0]) == [["grassland.m", "grassland.x"]]
    assert "1 string imports of the package" in out
