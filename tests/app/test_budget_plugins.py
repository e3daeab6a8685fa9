"""``compare --max-evaluations`` reaches the outside algorithms that can keep a budget: a simple
function that takes ``evaluate``, one that names ``max_evaluations``, an ``exec:`` command with
the ``{max_evaluations}`` placeholder; never one that would ignore it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from grassland.app import algorithms, compare, external
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core.errors import InputError
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="outside code is probed in a fork")

N5 = INSTANCES / "small-s500-n5-i1.json"

COUNTS = '''
import random

def solve(instance, seed, time_limit, evaluate):
    rng = random.Random(seed)
    areas = [a for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
    tour, caps = [a["id"] for a in areas], [a["capacity"] for a in areas]
    while True:
        evaluate(tour, [rng.randint(1, c) for c in caps])
'''

PLAIN = '''
def solve(instance, seed, time_limit):
    areas = [a for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
    return {"tour": [a["id"] for a in areas], "sigma": [1] * len(areas)}
'''

DECLARES = '''
def solve(instance, seed, time_limit, max_evaluations=None):
    areas = [a for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
    return {"tour": [a["id"] for a in areas], "sigma": [1] * len(areas),
            "evaluations": max_evaluations or 0}
'''

#: An exec: program that writes a one-unit plan and the budget it was given.
PROGRAM = '''
import json, sys
inst = json.load(open(sys.argv[1]))
areas = [a for a in inst["areas"] if 0.3 <= a["degradation"] <= 0.8]
json.dump({"tour": [a["id"] for a in areas], "sigma": [1] * len(areas),
           "budget": sys.argv[3]}, open(sys.argv[2], "w"))
'''


@pytest.fixture(autouse=True)
def _registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


def _plugins(tmp_path: Path) -> dict[str, Path]:
    out = {}
    for name, text in (("counts", COUNTS), ("plain", PLAIN), ("declares", DECLARES)):
        out[name] = tmp_path / f"{name}.py"
        out[name].write_text(text)
    return out


def test_who_the_budget_reaches(tmp_path):
    files = _plugins(tmp_path)
    got = {name: compare.accepts_budget(algorithms.get(str(path))) for name, path in files.items()}
    assert got == {"counts": True, "plain": False, "declares": True}
    cmd = f"{sys.executable} prog.py {{instance}} {{out}}"
    assert not compare.accepts_budget(algorithms.get(f"noflag=exec:{cmd}"))
    assert compare.accepts_budget(algorithms.get(f"flag=exec:{cmd} {{max_evaluations}}"))
    assert compare.accepts_budget(algorithms.get("chapbilm"))
    assert not compare.accepts_budget(algorithms.get("ortools-dp"))
    assert not compare.accepts_budget(algorithms.get("greedy"))


def test_compare_max_evaluations_counts_an_evaluate_plugin(tmp_path):
    files = _plugins(tmp_path)
    out = tmp_path / "out"
    algs = ",".join(str(files[n]) for n in ("counts", "plain", "declares"))
    argv = ["compare", "--instances", str(N5), "--algorithms", algs, "--runs", "1",
            "--max-evaluations", "7", "--jobs", "1", "--no-report", "--out-dir", str(out), "-q"]
    assert main(argv) == 0
    with Store(out / "campaign" / "runs.sqlite") as store:
        rows = {r.algorithm: r for r in store.records()}
    assert all(r.status == "ok" for r in rows.values()), [r.error for r in rows.values()]
    assert rows["counts"].evaluations == 7  # the suite's count: stopped at the budget
    assert rows["counts"].params["max_evaluations"] == 7
    assert rows["declares"].params["max_evaluations"] == 7
    assert rows["declares"].evaluations == 7
    assert "max_evaluations" not in rows["plain"].params  # it would ignore it


def test_an_exec_program_gets_its_budget_through_the_placeholder(tmp_path):
    prog = tmp_path / "prog.py"
    prog.write_text(PROGRAM)
    inst = read_instance(N5)
    cmd = f"{sys.executable} {prog} {{instance}} {{out}} {{max_evaluations}}"
    res = external.solve(inst, seed=0, time_limit=None, command=cmd, max_evaluations=11)
    assert res.stats["budget"] == "11"
    with pytest.raises(InputError, match="max_evaluations"):
        external.solve(inst, seed=0, time_limit=None, command=f"{sys.executable} {prog} "
                       "{instance} {out} x", max_evaluations=11)  # fmt: skip
