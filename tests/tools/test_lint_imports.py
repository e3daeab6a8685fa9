"""The layering contracts bite: an import planted from the core into a solver, or from any
module of the package into the top-level ``grassland.cli``, breaks the lint."""

from __future__ import annotations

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
