"""Issue 26: a fresh outside probe of the parts that grew since the last one.

Every case runs the console script ``.venv/bin/grassland`` in a subprocess, as a user or a
script would, on files under ``tmp_path``, and asserts one clear message (a fragment of
stderr), the documented exit status (README, "Commands"; docs/plugins.md; docs/field.md), no
traceback, and nothing half-written: bad input (exit 2) writes nothing at all, and no run leaves
a temporary file behind. Categories: families (``generate --set`` of every shipped family,
``exact-set --set``), field (``field plan`` with bad inputs), export, score, plugins (a plugin
that floods stdout, one that exits, one that sleeps past its limit, ones that return garbage),
``exec:`` programs (the same misbehaviours), ``--jobs``, ``-q`` and a stopped ``exact`` run at
N = 100 (its proven bound is in the file).

A fresh interpreter costs about 1 s on a quiet machine; cases that take over 5 s there (the field
planner imports pyproj and shapely; the N = 100 exact run) are marked slow.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from grassland.core.families import generate_family
from grassland.core.instance import instance_to_dict
from tests.app import probe_cases as pc
from tests.app.probe_cases import Case, Ran

ROOT = Path(__file__).resolve().parents[2]
EXE = Path(sys.executable).parent / "grassland"
INSTANCES = ROOT / "instances"
N5 = INSTANCES / "small-s500-n5-i1.json"
FIELD = ROOT / "examples" / "field" / "xilingol.geojson"
BASE = "--base=116.6705,43.5535"
SLOW = pytest.mark.slow

PLUGINS = {
    # 20 MB on stdout: the run is not held up by a pipe nobody reads
    "flood.py": """
        import sys
        def solve(instance, seed, time_limit, **kw):
            for _ in range(20000):
                sys.stdout.write("x" * 999 + "\\n")
            ids = [a["id"] for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
            return {"tour": ids, "sigma": [1] * len(ids)}
        """,
    "exits.py": """
        import sys
        def solve(instance, seed, time_limit, **kw):
            sys.exit(0)
        """,
    "osexit.py": """
        import os
        def solve(instance, seed, time_limit, **kw):
            os._exit(0)
        """,
    "sleeps.py": """
        import time
        def solve(instance, seed, time_limit, **kw):
            time.sleep(600)
        """,
    "garbage.py": """
        def solve(instance, seed, time_limit, **kw):
            return {"tour": "abc", "sigma": None}
        """,
    "number.py": """
        def solve(instance, seed, time_limit, **kw):
            return 42
        """,
    "huge.py": """
        def solve(instance, seed, time_limit, **kw):
            return {"tour": [10**40], "sigma": [1]}
        """,
}
PROGRAMS = {
    "xflood.sh": 'yes xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx | head -c 30000000\n'
                 'yes eeeeeeeeeeeeeeee | head -c 5000000 >&2\n'
                 'printf \'{"tour": [1,2,3,4,5], "sigma": [1,1,1,1,1]}\' > "$2"\n',
    "xexit.sh": 'echo "bad things" >&2\nexit 7\n',
    "xgarbage.sh": "printf 'not json at all' > \"$2\"\n",
    "xnan.sh": 'printf \'{"tour": [1,2,3,4,5], "sigma": [NaN,1,1,1,1]}\' > "$2"\n',
    "xsleep.sh": "sleep 600\n",
    "xnothing.sh": "exit 0\n",
}


def _geo(edit: Callable[[dict[str, Any]], None]) -> str:
    d = json.loads(FIELD.read_text())
    edit(d)
    return json.dumps(d)


def _feature(**props: Any) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        for key, value in props.items():
            if key == "geometry":
                d["features"][0]["geometry"] = value
            elif value is None:
                d["features"][0]["properties"].pop(key, None)
            else:
                d["features"][0]["properties"][key] = value

    return edit


def _all_unrestorable(d: dict[str, Any]) -> None:
    for f in d["features"]:
        f["properties"]["degradation"] = 0.9


def _sol(**changes: Any) -> str:
    inst = json.loads(N5.read_text())
    ids = [a["id"] for a in inst["areas"]]
    base = {"format": "grassland-solution/1", "instance": inst["name"], "algorithm": "mine",
            "seed": 1, "tour": ids, "sigma": [1] * len(ids)}  # fmt: skip
    return json.dumps({**base, **changes})


def _solve(alg: str, *extra: str) -> list[str]:
    return ["solve", str(N5), "-a", alg, "--out", "{tmp}/out/o.json", *extra]


def _compare(algs: str, *extra: str) -> list[str]:
    return ["compare", "--instances", str(N5), "--algorithms", algs, "--runs", "1", "--jobs", "1",
            "--no-progress", "--no-report", "--out-dir", "{tmp}/out", *extra]  # fmt: skip


def _solution(tmp: Path) -> dict[str, Any]:
    return json.loads((tmp / "out" / "o.json").read_text())


def _feasible(tmp: Path, ran: Ran) -> None:
    data = _solution(tmp)
    assert data["feasible"] and data["restored"] > 0, data


def _stopped_own_plans_only(tmp: Path, ran: Ran) -> None:
    data = _solution(tmp)
    assert data["stop"] == "time_limit" and data["tour"] == [], data
    assert "never the suite's nearest-neighbour plan" in data["stopped"]


def _same_as_shipped(family: str) -> Callable[[Path, Ran], None]:
    def check(tmp: Path, ran: Ran) -> None:
        written = sorted((tmp / "out").glob("*.json"))
        assert written and all(p.name.startswith(f"{family}-") for p in written)
        for p in written:
            assert p.read_bytes() == (INSTANCES / p.name).read_bytes(), p.name

    return check


def _export_files(tmp: Path, ran: Ran) -> None:
    assert (tmp / "out" / "runs.csv").stat().st_size > 0


def _small_stdout(tmp: Path, ran: Ran) -> None:
    # an exec: program's stdout goes to /dev/null (docs/plugins.md); only the result line is ours
    assert len(ran.out) < 1000 and "restored 5" in ran.out, ran.out[:200]
    _feasible(tmp, ran)


def _flooded(tmp: Path, ran: Ran) -> None:
    # a Python plugin's prints reach the terminal (it runs with your rights); the run is not
    # held up by them and its plan is written
    assert ran.out.count("x" * 999) == 20000
    _feasible(tmp, ran)


def _quiet_counts(tmp: Path, ran: Ran) -> None:
    lines = ran.err.strip().splitlines()
    assert len(lines) == 2, lines  # the counts and the first failure: no banner, no bar
    assert lines[0].startswith("2 run(s) stored now (1 failed)")


CASES: list[Case] = []

# --- families ---------------------------------------------------------------------------------
for fam in ("centre", "cluster", "hard", "large", "paper", "seedcap", "small", "uniform"):
    CASES.append(Case("families", f"generate --set {fam}",
                      ["generate", "--set", fam, "--out-dir", "{tmp}/out"], 0,
                      r"wrote \d+ instance file\(s\)", check=_same_as_shipped(fam),
                      stdout=True,
                      marks=(SLOW,) if fam in ("hard", "seedcap") else ()))  # fmt: skip
CASES += [
    Case("families", "generate --set edge (a candidate, not shipped)",
         ["generate", "--set", "edge", "--out-dir", "{tmp}/out"], 2, "invalid choice: 'edge'"),
    Case("families", "exact-set unknown set", ["exact-set", "--set", "nope", "--n", "15",
         "--out-dir", "{tmp}/out"], 2, "--set: expected one of centre, cluster"),
    Case("families", "exact-set N the set lacks", ["exact-set", "--set", "centre", "--n", "7",
         "--out-dir", "{tmp}/out"], 2, "set 'centre' has N in 15, got 7"),
    Case("families", "exact-set empty instances dir", ["exact-set", "--set", "hard", "--n", "30",
         "--instances-dir", "{tmp}/empty", "--out-dir", "{tmp}/out"], 2,
         "no 'hard' instance files with N=30", files={"empty/.keep": ""}),
    Case("families", "exact-set bad method", ["exact-set", "--set", "seedcap", "--n", "8",
         "--method", "nope", "--out-dir", "{tmp}/out"], 2, "--method: one of milp"),
]  # fmt: skip

# --- field plan with bad inputs ----------------------------------------------------------------
FIELD_CASES = [
    ("degradation missing", _geo(_feature(degradation=None)), [BASE],
     r"degradation: missing property"),
    ("degradation 1.5", _geo(_feature(degradation=1.5)), [BASE], r"must lie in \(0, 1\)"),
    ("a LineString", _geo(_feature(geometry={"type": "LineString",
     "coordinates": [[116.67, 43.55], [116.68, 43.56]]})), [BASE], "'LineString' not supported"),
    ("a Point without radius", _geo(_feature(geometry={"type": "Point",
     "coordinates": [116.6716, 43.5541]})), [BASE], "needs a radius_m property"),
    ("no features", '{"type": "FeatureCollection", "features": []}', [BASE], "no features"),
    ("not JSON", "{nope", [BASE], "not valid JSON"),
    ("nothing restorable", _geo(_all_unrestorable), [BASE], "nothing to restore"),
    ("base swapped", FIELD.read_text(), ["--base=43.5535,116.6705"], "swapped"),
    ("base on the equator", FIELD.read_text(), ["--base=0,0"], "km from the base"),
    ("unknown UAV", FIELD.read_text(), [BASE, "--uav", "nope"], "unknown profile 'nope'"),
    ("no UAVs", FIELD.read_text(), [BASE, "--uavs", "0"], "--uavs: must be >= 1"),
    ("wind without direction", FIELD.read_text(), [BASE, "--wind", "5"],
     "expected SPEED,FROM_DEG"),
    ("no-fly file missing", FIELD.read_text(), [BASE, "--no-fly", "{tmp}/none.geojson"],
     "no such file"),
    ("unknown algorithm", FIELD.read_text(), [BASE, "-a", "nope"], "unknown algorithm 'nope'"),
]  # fmt: skip
# refused by the argument checks before the planner's imports (pyproj, shapely): 2.5-3 s at load
# 15; the others take 5-19 s there
FIELD_QUICK = ("no UAVs", "wind without direction")
for name, text, extra, frag in FIELD_CASES:
    CASES.append(Case("field", name, ["field", "plan", "{tmp}/areas.geojson", *extra,
                      "--out-dir", "{tmp}/out"], 2, frag, files={"areas.geojson": text},
                      marks=() if name in FIELD_QUICK else (SLOW,)))  # fmt: skip

# --- export -------------------------------------------------------------------------------------
CASES += [
    Case("export", "no such store", ["export", "--db", "{tmp}/none.sqlite", "--out", "{tmp}/out"],
         2, "no such file"),
    Case("export", "an instance file as the store", ["export", "--db", str(N5), "--out",
         "{tmp}/out"], 2, "not a readable SQLite database"),
    Case("export", "--out is a file", ["export", "--db", str(N5), "--out", "{tmp}/afile"], 2,
         "", files={"afile": "x"}),
]  # fmt: skip

# --- score ------------------------------------------------------------------------------------
SCORE = ["score", "--instances", str(N5), "--solutions", "{tmp}/sols", "--out-dir", "{tmp}/out"]
CASES += [
    Case("score", "only refused plans", SCORE, 1, r"1 of 1 run\(s\) failed; first: InputError: "
         r".*sigma\[0\] \(area id 1\): -1 outside", files={"sols/a.json": _sol(sigma=[-1] * 5)}),
    Case("score", "a tour of a million ids", SCORE, 1, r"1 of 1 run\(s\) failed",
         files={"sols/a.json": _sol(tour=list(range(10**6)), sigma=[1] * 10**6)}),
    Case("score", "JSON nested 100000 deep", SCORE, 1, "nested too deeply",
         files={"sols/a.json": '{"format": "grassland-solution/1", "tour": ' + "[" * 10**5
                + "]" * 10**5 + "}"}),
    Case("score", "two files of one run", SCORE, 2, "are both the run of mine",
         files={"sols/a.json": _sol(), "sols/b.json": _sol()}),
    Case("score", "no solution files", SCORE, 2, "no \\*.json file under",
         files={"sols/readme.txt": "x"}),
    Case("score", "--out-dir is a file", [*SCORE[:-1], "{tmp}/afile"], 2, "is not a folder",
         files={"sols/a.json": _sol(), "afile": "x"}),
    Case("score", "--exact-dir missing", [*SCORE, "--exact-dir", "{tmp}/refs"], 2,
         "--exact-dir: .*/refs is not a folder", files={"sols/a.json": _sol()}),
]  # fmt: skip

# --- plugins (a Python file) ----------------------------------------------------------------------
CASES += [
    Case("plugin", "floods stdout", _solve("{tmp}/flood.py"), 0, "flood restored 5",
         check=_flooded, stdout=True),
    Case("plugin", "calls sys.exit(0)", _solve("{tmp}/exits.py"), 2,
         r"called sys.exit\(0\); an algorithm must return"),
    Case("plugin", "calls os._exit(0)", _solve("{tmp}/osexit.py"), 3,
         "exited with status 0 before it answered"),
    Case("plugin", "sleeps past its limit", _solve("{tmp}/sleeps.py", "--time-limit", "1"), 1,
         r"restored 0 \(INFEASIBLE, stop time_limit\)", check=_stopped_own_plans_only,
         stdout=True),
    Case("plugin", "returns a string tour", _solve("{tmp}/garbage.py"), 2,
         "returned: tour: expected a list"),
    Case("plugin", "returns a number", _solve("{tmp}/number.py"), 2,
         "returned int, expected a dict with tour and sigma"),
    Case("plugin", "returns a 41-digit id", _solve("{tmp}/huge.py"), 2,
         "an integer of 41 digits is too large"),
    Case("plugin", "garbage in a campaign, quiet", ["-q", *_compare("greedy,{tmp}/garbage.py")],
         1, r"1 of 2 run\(s\) failed; first: PluginError", check=_quiet_counts),
]  # fmt: skip

# --- exec: programs ---------------------------------------------------------------------------
CASES += [
    Case("exec", "floods stdout and stderr", _solve("exec:{tmp}/xflood.sh {instance} {out}"), 0,
         "", check=_small_stdout),
    Case("exec", "exits 7", _solve("exec:{tmp}/xexit.sh {instance} {out}"), 2,
         "exited with status 7: bad things"),
    Case("exec", "writes no JSON", _solve("exec:{tmp}/xgarbage.sh {instance} {out}"), 2,
         "wrote a solution that is not JSON"),
    Case("exec", "writes NaN", _solve("exec:{tmp}/xnan.sh {instance} {out}"), 2,
         "NaN is not a valid number"),
    Case("exec", "writes nothing", _solve("exec:{tmp}/xnothing.sh {instance} {out}"), 2, ""),
    Case("exec", "sleeps past its limit", _solve("exec:{tmp}/xsleep.sh {instance} {out}",
         "--time-limit", "1", "--param", "grace=0.2"), 2,
         r"killed after 1.2 s \(time limit 1 s \+ grace 0.2 s\)"),
    Case("exec", "no {instance}", _solve("exec:{tmp}/xexit.sh {out}"), 2,
         "the command must contain {instance}"),
    Case("exec", "no such program", _solve("exec:{tmp}/none.sh {instance} {out}"), 2, ""),
]  # fmt: skip

# --- --jobs and -q -----------------------------------------------------------------------------
CASES += [
    Case("jobs", "--jobs 1000 is capped", [*_compare("greedy"), "--jobs", "1000"], 0,
         r"--jobs 1000 capped at \d+: \d+ usable core"),
    Case("jobs", "--jobs 0", [*_compare("greedy"), "--jobs", "0"], 2,
         r"--jobs: must be an integer in \[1, 100000\], got 0"),
    Case("jobs", "--jobs 200 is capped", [*_compare("greedy"), "--jobs", "200"], 0,
         r"--jobs 200 capped at \d+: \d+ usable core"),
    Case("quiet", "-q solve keeps the result line", ["-q", *_solve("greedy")], 0,
         r"greedy restored 33 \(feasible\)", stdout=True),
]  # fmt: skip

# over 5 s each at load 15 (--durations): score imports the report and draws its figures (10-20 s
# even to refuse), a campaign starts its worker; make test-slow runs them
for c in CASES:
    if c.category == "score" or c.name == "garbage in a campaign, quiet":
        c.marks = (SLOW,)

def _write_plugins(tmp: Path) -> None:
    for name, text in PLUGINS.items():
        (tmp / name).write_text(textwrap.dedent(text))
    for name, text in PROGRAMS.items():
        p = tmp / name
        p.write_text("#!/bin/sh\n" + text)
        p.chmod(0o755)


def _run(argv: list[str], tmp: Path, timeout: float = 300) -> Ran:
    proc = subprocess.run([str(EXE), *pc.expand(argv, tmp)], cwd=tmp, capture_output=True,
                          text=True, timeout=timeout, check=False)  # fmt: skip
    return Ran(proc.returncode, proc.stdout, proc.stderr)


@pytest.mark.parametrize("case", pc.case_params(CASES))
def test_probe_2026(case: Case, tmp_path: Path) -> None:
    _write_plugins(tmp_path)
    pc.write_files(tmp_path, case.files)
    if case.category in ("plugin", "exec", "quiet"):
        (tmp_path / "out").mkdir()
    before = pc.snapshot(tmp_path)
    ran = _run(case.argv, tmp_path)
    pc.assert_clean(ran, case.rc, case.fragment, stdout=case.stdout, traceback_tail=5000)
    after = pc.snapshot(tmp_path)
    if case.rc == 2:
        pc.assert_wrote_nothing(before, after)
    leftovers = [p for p in after - before if ".tmp" in p.name or p.name.startswith(".")]
    assert not leftovers, f"half-written files left: {leftovers}"
    pc.run_check(case, tmp_path, ran)


def test_probe_2026_counts_its_cases() -> None:
    categories = {c.category for c in CASES}
    assert categories == {"families", "field", "export", "score", "plugin", "exec", "jobs",
                          "quiet"}  # fmt: skip
    assert len(CASES) >= 50


@SLOW  # an N = 100 exact run stopped at its limit: about 10 s with start-up on a quiet machine
def test_a_stopped_exact_run_at_n100_writes_a_plan_and_its_proven_bound(tmp_path: Path) -> None:
    """An unseen instance (a family generator seed no shipped file uses), 1000 x 1000, the
    battery at the paper's pressure (docs/families.md): the stopped run has a feasible plan, a
    proven upper bound at least the plan and a gap, within the command's time limit."""
    inst = generate_family("uniform", 1000, 100, 2026)
    (tmp_path / "i.json").write_text(json.dumps(instance_to_dict(inst)))
    (tmp_path / "out").mkdir()
    ran = _run(["solve", "{tmp}/i.json", "-a", "exact", "--time-limit", "5", "--out",
                 "{tmp}/out/o.json"], tmp_path)  # fmt: skip
    pc.assert_clean(ran, 0, r"exact restored \d+ \(feasible, status time_limit\)", stdout=True,
                 traceback_tail=5000)
    data = _solution(tmp_path)
    assert data["feasible"] and data["status"] == "time_limit", data.get("stopped")
    assert data["upper_bound"] is not None and data["upper_bound"] >= data["restored"] > 0
    assert data["gap"] is not None and 0 <= data["gap"] <= 1
