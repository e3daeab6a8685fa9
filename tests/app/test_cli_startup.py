"""The CLI starts at once: ``--version``, every ``--help`` and ``verify`` load no solver, no numba
kernel and no pandas. Checked by ``sys.modules`` in a fresh interpreter, never by timing (the CPU
time itself is a benchmark: ``results/bench/cli_startup.md``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: what a start-up path must not load: the solvers, numba, pandas, and the plotting stack
HEAVY = ("numba", "pandas", "pyomo", "highspy", "ortools", "cvxpy", "scipy", "matplotlib",
         "dask", "joblib", "pyproj", "shapely")  # fmt: skip

PROBE = """
import contextlib, io, json, sys
from grassland.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
    status = main(json.loads(sys.argv[1]))
heavy = json.loads(sys.argv[2])
print(json.dumps({"status": status, "loaded": [m for m in heavy if m in sys.modules],
                  "out": out.getvalue()[:200]}))
"""


def _loaded(argv: list[str]) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(argv), json.dumps(HEAVY)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


HELP_PATHS = [
    ["--version"],
    ["--help"],
    *([cmd, "--help"] for cmd in ("solve", "verify", "generate", "compare", "exact-set", "score",
                                  "export", "plot", "references", "field")),
    ["field", "plan", "--help"],
]


@pytest.mark.parametrize("argv", HELP_PATHS, ids=lambda a: " ".join(a))
def test_help_and_version_load_nothing_heavy(argv: list[str]) -> None:
    got = _loaded(argv)
    assert got["status"] == 0
    assert got["out"], "printed nothing"
    assert got["loaded"] == [], f"{' '.join(argv)} imported {got['loaded']}"


def test_verify_loads_nothing_heavy(tmp_path: Path) -> None:
    inst = ROOT / "instances" / "small-s500-n5-i1.json"
    data = json.loads(inst.read_text())
    n = len(data["areas"])
    sol = tmp_path / "plan.json"
    sol.write_text(json.dumps({"format": "grassland-solution/1", "instance": data["name"],
                               "tour": [a["id"] for a in data["areas"]], "sigma": [1] * n}))
    got = _loaded(["verify", str(inst), str(sol)])
    assert got["status"] in (0, 1)  # feasible or not: the point is what it loaded
    assert "restored" in got["out"] or "energy" in got["out"].lower()
    assert got["loaded"] == []


def test_the_top_level_package_is_lazy() -> None:
    code = ("import sys, grassland; assert 'numba' not in sys.modules; "
            "from grassland import evaluate, exact_allocation; "
            "assert 'numba' in sys.modules; print(grassland.__all__)")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "evaluate" in proc.stdout and "Instance" in proc.stdout


def test_the_grassland_command_composes_the_field_parser_without_a_name_lookup() -> None:
    """``grassland.cli`` imports the field's parser itself (the app layer cannot)."""
    import grassland.cli
    import grassland.field.cli
    from grassland.app import cli as app_cli

    assert grassland.cli.COMMANDS["field"].load() is grassland.field.cli
    assert set(grassland.cli.COMMANDS) == {*app_cli.APP_COMMANDS, "field"}
