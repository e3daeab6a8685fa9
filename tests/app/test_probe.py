"""The probe suite: hostile inputs through the whole CLI, each with its exit status and message.

Every case runs ``grassland.app.cli.main`` in this process on tiny files under ``tmp_path``. A bad
input must give exit 2, exactly one line on stderr starting ``grassland: error:``, no traceback,
and no output file. A few cases re-run through the console script in a subprocess, where a
traceback would really reach the user's terminal.

Categories: malformed instance files, huge numbers, bad flags, bad seeds, bad parameters (solve
and compare alike), broken solution files (verify), output-path clashes, read-only targets and
file modes, damaged run stores, campaign clashes (names, algorithms), time limits, the memory
limit, Ctrl-C, and the end-to-end counts of a campaign.
"""

from __future__ import annotations

import copy
import json
import os
import re
import signal
import sqlite3
import stat
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from grassland.app import algorithms, runner
from grassland.app.algorithms import AlgorithmSpec
from grassland.app.cli import main
from grassland.core.generator import generate
from grassland.core.instance import instance_to_dict
from tests.app.probe_cases import (
    Case,
    Ran,
    assert_clean,
    assert_wrote_nothing,
    case_params,
    expand,
    run_check,
    snapshot,
    write_files,
)

BASE: dict[str, Any] = instance_to_dict(generate(500, 4, 1, "probe"))
NAME = BASE["name"]  # probe-s500-n4-i1


def doc(*edits: Callable[[dict[str, Any]], Any], base: dict[str, Any] | None = None) -> str:
    """The base instance as JSON text after ``edits`` (each mutates the dict in place)."""
    d = copy.deepcopy(BASE if base is None else base)
    for e in edits:
        e(d)
    return json.dumps(d, allow_nan=True)


def put(*path_and_value: Any) -> Callable[[dict[str, Any]], None]:
    """``put("areas", 0, "capacity", 5)`` sets ``d["areas"][0]["capacity"] = 5``."""
    *path, value = path_and_value

    def edit(d: dict[str, Any]) -> None:
        target: Any = d
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


def drop(*path: Any) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        target: Any = d
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]

    return edit


def raw(replace: str, by: str, *edits: Callable[[dict[str, Any]], Any]) -> str:
    """The base instance text with ``replace`` (first occurrence) replaced by ``by``."""
    text = doc(*edits)
    assert replace in text, replace
    return text.replace(replace, by, 1)


def tok(*path_and_text: Any) -> str:
    """The base instance with the value at ``path`` written as the raw JSON ``text``."""
    *path, text = path_and_text
    return doc(put(*path, "@@TOKEN@@")).replace('"@@TOKEN@@"', text)


SOLVE = ["solve", "{tmp}/i.json", "-a", "greedy", "--out", "{tmp}/o.json"]
VERIFY = ["verify", "{tmp}/i.json", "{tmp}/s.json"]
COMPARE = [
    "compare", "--set", "small", "--n", "4", "--runs", "1", "--jobs", "1", "--no-progress",
    "--no-report",
    "--instances-dir", "{tmp}/set", "--out-dir", "{tmp}/results",
]  # fmt: skip
GOOD = doc()


def solve_with(*extra: str, alg: str = "greedy") -> list[str]:
    return ["solve", "{tmp}/i.json", "-a", alg, "--out", "{tmp}/o.json", *extra]


def compare_with(*extra: str) -> list[str]:
    return [*COMPARE, *extra]


# --- malformed instance files -----------------------------------------------------------------

FILE_CASES = [
    ("empty file", "", "not valid JSON"),
    ("only whitespace", "   \n", "not valid JSON"),
    ("truncated", GOOD[: len(GOOD) // 2], "not valid JSON"),
    ("a JSON array", "[1, 2, 3]", "instance: expected an object"),
    ("a JSON string", '"grassland"', "instance: expected an object"),
    ("a JSON number", "42", "instance: expected an object"),
    ("null", "null", "instance: expected an object"),
    ("NaN battery", tok("battery_capacity", "NaN"), "NaN is not a valid number"),
    ("Infinity x", tok("areas", 0, "x", "Infinity"), "Infinity is not a valid number"),
    ("-Infinity y", tok("areas", 1, "y", "-Infinity"), "-Infinity is not a valid number"),
    ("trailing comma", raw("]", ",]"), "not valid JSON"),
    ("single quotes", GOOD.replace('"', "'"), "not valid JSON"),
    ("comment", "// hi\n" + GOOD, "not valid JSON"),
    ("UTF-8 BOM", "\ufeff" + GOOD, "not valid JSON"),
    ("duplicate top-level key", raw('"name": ', '"name": "a", "name": '), "duplicate key 'name'"),
    ("duplicate area key", raw('"capacity": ', '"capacity": 3, "capacity": '),
     "duplicate key 'capacity'"),
    ("duplicate uav key", raw('"mass": ', '"mass": 2.0, "mass": '), "duplicate key 'mass'"),
    ("duplicate base key", raw('"base": {', '"base": {"x": 1.0, '), "duplicate key 'x'"),
    ("deep nesting in meta", raw('"meta": {', '"meta": {"deep": ' + "[" * 5000 + "]" * 5000
                                 + ", "), "nested too deeply"),
    ("nesting at the limit + 1", raw('"meta": {', '"meta": {"deep": ' + "[" * 63 + "]" * 63
                                     + ", "), "nested too deeply"),
    ("integer with 5000 digits", tok("areas", 0, "capacity", "9" * 5000),
     "integer of 5000 digits is too large"),
    ("missing format", doc(drop("format")), "format: missing field"),
    ("wrong format", doc(put("format", "grassland-instance/2")), "format: expected"),
    ("missing name", doc(drop("name")), "name: missing field"),
    ("empty name", doc(put("name", "")), "name: expected a non-empty string"),
    ("name not a string", doc(put("name", 7)), "name: expected a non-empty string"),
    ("name too long", doc(put("name", "n" * 201)), "name: at most 200 characters"),
    ("name with a newline", doc(put("name", "a\nb")), "not a valid instance name"),
    ("unknown top-level field", doc(put("colour", 1)), "unknown field 'colour'"),
    ("base a list", doc(put("base", [0, 0])), "base: expected an object"),
    ("base missing y", doc(drop("base", "y")), "base.y: missing field"),
    ("base x a string", doc(put("base", "x", "0")), "base.x: expected a number"),
    ("base x 1e300", doc(put("base", "x", 1e300)), r"base.x: too large, at most 1000000000.0"),
    ("battery missing", doc(drop("battery_capacity")), "battery_capacity: missing field"),
    ("battery 0", doc(put("battery_capacity", 0)), "battery_capacity: must be > 0"),
    ("battery negative", doc(put("battery_capacity", -1.5)), "battery_capacity: must be > 0"),
    ("battery a string", doc(put("battery_capacity", "big")), "expected a number, got str"),
    ("battery true", doc(put("battery_capacity", True)), "expected a number, got bool"),
    ("battery 1e19", doc(put("battery_capacity", 1e19)), "battery_capacity: too large"),
    ("battery 1e400 (inf)", tok("battery_capacity", "1e400"), "must be a finite number"),
    ("battery huge integer", doc(put("battery_capacity", 10**25)), "battery_capacity: too large"),
    ("seed capacity 0", doc(put("seed_capacity", 0)), "seed_capacity: must be > 0"),
    ("seed capacity a list", doc(put("seed_capacity", [1])), "seed_capacity: expected a number"),
    ("uav not an object", doc(put("uav", 3)), "uav: expected an object"),
    ("uav unknown field", doc(put("uav", "wings", 2)), "uav: unknown field 'wings'"),
    ("uav mass 0", doc(put("uav", "mass", 0)), "uav.mass: must be > 0"),
    ("uav mass -1", doc(put("uav", "mass", -1)), "uav.mass: must be > 0"),
    ("uav gravity 1e200", doc(put("uav", "gravity", 1e200)), "uav.gravity: too large"),
    ("uav rotors 2.5", doc(put("uav", "rotors", 2.5)), "uav.rotors: expected an integer"),
    ("uav rotors 0", doc(put("uav", "rotors", 0)), "uav.rotors: must be >= 1"),
    ("uav rotors 10**6", doc(put("uav", "rotors", 10**6)), "uav.rotors: too large"),
    ("uav rotor area 1e-300", doc(put("uav", "rotor_area", 1e-300), put("uav", "air_density",
     1e-300)), "too large to compute with"),
    ("seeding gamma 11", doc(put("seeding", "gamma", 11)), "seeding.gamma: too large"),
    ("seeding eta -1", doc(put("seeding", "eta", -1)), "seeding.eta: must be >= 0.0"),
    ("seeding eta 1e13", doc(put("seeding", "eta", 1e13)), "seeding.eta: too large"),
    ("seeding unknown field", doc(put("seeding", "rate", 1)), "seeding: unknown field 'rate'"),
    ("areas missing", doc(drop("areas")), "areas: missing field"),
    ("areas an object", doc(put("areas", {})), "areas: expected a list"),
    ("areas empty", doc(put("areas", [])), "areas: at least one area"),
    ("area not an object", doc(put("areas", 0, 5)), r"areas\[0\]: expected an object"),
    ("area id missing", doc(drop("areas", 0, "id")), r"areas\[0\]\.id: missing field"),
    ("area id 0", doc(put("areas", 0, "id", 0)), r"areas\[0\]\.id: expected a positive integer"),
    ("area id -3", doc(put("areas", 0, "id", -3)), r"expected a positive integer up to"),
    ("area id 1.0", doc(put("areas", 0, "id", 1.0)), r"areas\[0\]\.id: expected a positive"),
    ("area id true", doc(put("areas", 0, "id", True)), r"areas\[0\]\.id: expected a positive"),
    ("area id 10**10", doc(put("areas", 0, "id", 10**10)), "up to 1000000000, got 10000000000"),
    ("area id 10**25", doc(put("areas", 0, "id", 10**25)), r"up to 1000000000, got 1000"),
    ("duplicate area id", doc(put("areas", 1, "id", 1)), r"\(id 1\)\.id: duplicate id 1"),
    ("area unknown field", doc(put("areas", 0, "colour", "red")), "unknown field 'colour'"),
    ("area x missing", doc(drop("areas", 2, "x")), r"areas\[2\] \(id 3\)\.x: missing field"),
    ("area x null", doc(put("areas", 0, "x", None)), r"\.x: expected a number, got NoneType"),
    ("area y 2e9", doc(put("areas", 0, "y", 2e9)), r"\.y: too large, at most 1000000000.0"),
    ("degradation 1.5", doc(put("areas", 0, "degradation", 1.5)), r"must lie in \[0, 1\]"),
    ("degradation -0.1", doc(put("areas", 0, "degradation", -0.1)), r"must lie in \[0, 1\]"),
    ("degradation a string", doc(put("areas", 0, "degradation", "0.5")), "expected a number"),
    ("all areas unrestorable", doc(*[put("areas", i, "degradation", 0.29999999) for i in
                                     range(4)]), "no area has degradation in"),
    ("capacity 0", doc(put("areas", 3, "capacity", 0)), r"\(id 4\)\.capacity: must be >= 1"),
    ("capacity 2.5", doc(put("areas", 0, "capacity", 2.5)), "capacity: expected an integer"),
    ("capacity 1e30", doc(put("areas", 0, "capacity", 1e30)),
     r"capacity: too large, at most 1000000, got 1e\+30"),
    ("capacity 10**6 + 1", doc(put("areas", 0, "capacity", 10**6 + 1)),
     "capacity: too large, at most 1000000, got 1000001"),
    ("capacity 10**20", doc(put("areas", 0, "capacity", 10**20)), "capacity: too large"),
    ("capacity a string", doc(put("areas", 0, "capacity", "10")), "capacity: expected a number"),
    ("2001 areas", doc(put("areas", [dict(BASE["areas"][0], id=i + 1) for i in range(2001)])),
     "areas: at most 2000 areas, got 2001"),
    ("not UTF-8", b"\xff\xfe\x00garbage", "not a UTF-8 text file"),
    ("binary zeros", b"\x00" * 64, "not valid JSON"),
]

CASES: list[Case] = [
    Case("malformed file", name, SOLVE, 2, frag, files={"i.json": text})
    for name, text, frag in FILE_CASES
]

CASES += [
    Case("malformed file", "missing instance file", SOLVE, 2, "i.json: no such file"),
    Case("malformed file", "instance is a directory", SOLVE, 2, "is a directory, expected a file",
         setup=lambda t: (t / "i.json").mkdir()),
    Case("malformed file", "file over 32 MB", SOLVE, 2, r"file too large \(3[23]\.\d MB",
         setup=lambda t: (t / "i.json").write_bytes(b" " * (32 * 2**20 + 10))),
    Case("malformed file", "verify: malformed instance", VERIFY, 2, "capacity: must be >= 1",
         files={"i.json": doc(put("areas", 0, "capacity", 0)), "s.json": "{}"}),
    Case("malformed file", "generate: nothing to read, bad side", ["generate", "--side", "123",
         "--n", "3", "--seed", "1", "--out-dir", "{tmp}/g"], 2, "invalid choice"),
]

# --- bad flags and bad seeds ------------------------------------------------------------------

FLAG_CASES = [
    ("no command", [], "required: command"),
    ("unknown command", ["explode"], "invalid choice: 'explode'"),
    ("solve without --out", ["solve", "{tmp}/i.json", "-a", "greedy"], "--out"),
    ("solve without --algorithm", ["solve", "{tmp}/i.json", "--out", "{tmp}/o.json"],
     "--algorithm"),
    ("unknown algorithm", solve_with(alg="simplex"), "unknown algorithm 'simplex'"),
    ("empty algorithm", solve_with(alg=""), "--algorithm: expected an algorithm name"),
    ("unknown flag", solve_with("--turbo"), "unrecognized arguments: --turbo"),
    ("seed -1", solve_with("--seed", "-1"), r"--seed: must be an integer in \[0, 2\*\*63\)"),
    ("seed 2**63", solve_with("--seed", str(2**63)), r"--seed: must be an integer in \[0, 2"),
    ("seed 10**30", solve_with("--seed", str(10**30)), "--seed: must be an integer"),
    ("seed 1.5", solve_with("--seed", "1.5"), "argument --seed: invalid int value"),
    ("seed abc", solve_with("--seed", "abc"), "argument --seed: invalid int value"),
    ("seed 1e3", solve_with("--seed", "1e3"), "argument --seed: invalid int value"),
    ("time limit 0", solve_with("--time-limit", "0"), "--time-limit: must be a finite number"),
    ("time limit -1", solve_with("--time-limit", "-1"), "--time-limit: must be a finite number"),
    ("time limit nan", solve_with("--time-limit", "nan"), r"--time-limit: .* got nan"),
    ("time limit inf", solve_with("--time-limit", "inf"), r"--time-limit: .* got inf"),
    ("time limit 1e30", solve_with("--time-limit", "1e30"), "--time-limit: at most 1e\\+07 s"),
    ("time limit abc", solve_with("--time-limit", "abc"), "invalid float value: 'abc'"),
    ("memory limit abc", solve_with("--memory-limit", "abc"), "expected a size such as 4G"),
    ("memory limit 1K", solve_with("--memory-limit", "1K"), "--memory-limit: at least 256 MB"),
    ("memory limit -5G", solve_with("--memory-limit=-5G"), "expected a size such as 4G"),
    ("memory limit as a flag", solve_with("--memory-limit", "-5G"), "expected one argument"),
    ("memory limit 5000T", solve_with("--memory-limit", "5000T"), "at most 1024 TB"),
    ("generations -1", solve_with("--generations", "-1", alg="chapbilm"),
     "'generations': must be >= 1, got -1"),
    ("generations abc", solve_with("--generations", "abc", alg="chapbilm"),
     "--generations: invalid int value"),
    ("population 0", solve_with("--population", "0", alg="chapbil"), "'population': must be >= 1"),
    ("population 10**12", solve_with("--population", str(10**12), alg="chapbil"),
     "population: too large, at most 1000000000"),
    ("threads 10**6", solve_with("--threads", str(10**6), alg="chapbilm"),
     "threads: too large, at most 256"),
    ("generate: n 20000", ["generate", "--side", "500", "--n", "20000", "--seed", "1",
                           "--out-dir", "{tmp}/g"], r"--n: must be an integer in \[1, 2000\]"),
    ("generate: n 0", ["generate", "--side", "500", "--n", "0", "--seed", "1", "--out-dir",
                       "{tmp}/g"], r"--n: must be an integer in \[1, 2000\]"),
    ("generate: seed -1", ["generate", "--side", "500", "--n", "3", "--seed", "-1", "--out-dir",
                           "{tmp}/g"], "--seed: must be an integer in"),
    ("generate: seed 2**64", ["generate", "--side", "500", "--n", "3", "--seed", str(2**64),
                              "--out-dir", "{tmp}/g"], "--seed: must be an integer in"),
    ("generate: set and n", ["generate", "--set", "paper", "--n", "3", "--out-dir", "{tmp}/g"],
     "either --set or --side/--n/--seed"),
    ("generate: unknown set", ["generate", "--set", "huge"], "invalid choice: 'huge'"),
    ("compare: runs 0", compare_with("--runs", "0", "--algorithms", "greedy"),
     r"--runs: must be an integer in \[1, 100000\]"),
    ("compare: jobs 0", compare_with("--jobs", "0", "--algorithms", "greedy"),
     r"--jobs: must be an integer in \[1, 100000\]"),
    ("compare: jobs 10**6", compare_with("--jobs", str(10**6), "--algorithms", "greedy"),
     "--jobs: must be an integer in"),
    ("compare: seed -5", compare_with("--seed", "-5", "--algorithms", "greedy"),
     "--seed: must be an integer in"),
    ("compare: seed 2**63", compare_with("--seed", str(2**63), "--algorithms", "greedy"),
     "--seed: must be an integer in"),
    ("compare: n abc", compare_with("--n", "abc", "--algorithms", "greedy"),
     "--n: expected an integer or 'all'"),
    ("compare: n 0", compare_with("--n", "0", "--algorithms", "greedy"), "--n: must be an integer"),
    ("compare: n 5000", compare_with("--n", "5000", "--algorithms", "greedy"),
     r"--n: must be an integer in \[1, 2000\]"),
    ("compare: time limit nan", compare_with("--time-limit", "nan", "--algorithms", "greedy"),
     "--time-limit: must be a finite number"),
    ("compare: time limit -3", compare_with("--time-limit", "-3", "--algorithms", "greedy"),
     "--time-limit: must be a finite number"),
    ("compare: memory limit 0", compare_with("--memory-limit", "0", "--algorithms", "greedy"),
     "--memory-limit: at least 256 MB"),
    ("compare: unknown set", compare_with("--set", "tiny"), "invalid choice: 'tiny'"),
    ("max evaluations 0", solve_with("--max-evaluations", "0", alg="chapbilm"),
     "'max_evaluations': must be >= 1, got 0"),
    ("max evaluations 10**12", solve_with("--max-evaluations", str(10**12), alg="chapbilm"),
     "max_evaluations: too large, at most 1000000000"),
    ("compare: max evaluations 0", compare_with("--max-evaluations", "0", "--algorithms",
     "chapbilm"), r"--max-evaluations: must be an integer in \[1, 1000000000\]"),
    ("compare: max evaluations abc", compare_with("--max-evaluations", "abc", "--algorithms",
     "chapbilm"), "--max-evaluations: invalid int value"),
    ("compare: no instances", compare_with("--algorithms", "greedy", "--n", "9"),
     "no instance files for set 'small'"),
]
CASES += [
    Case("bad flag" if "seed" not in name else "bad seed", name, argv, 2, frag,
         files={"i.json": GOOD})
    for name, argv, frag in FLAG_CASES
]

# --- bad parameters: solve and compare alike --------------------------------------------------

PARAM_CASES = [
    ("greedy takes none", "greedy", ["x=1"], "algorithm 'greedy': takes no parameters"),
    ("chapbilm unknown key", "chapbilm", ["speed=3"], "unknown parameter 'speed'"),
    ("chapbilm generations abc", "chapbilm", ["generations=abc"], "'generations': expected an int"),
    ("chapbilm generations -5", "chapbilm", ["generations=-5"], "'generations': must be >= 1"),
    ("chapbilm generations 2.5", "chapbilm", ["generations=2.5"], "'generations': expected an in"),
    ("chapbilm generations 1e3", "chapbilm", ["generations=1e3"], "'generations': expected an in"),
    ("chapbilm generations true", "chapbilm", ["generations=true"], "expected an integer"),
    ("chapbilm generations huge", "chapbilm", [f"generations={10**40}"], "too large"),
    ("chapbilm learning rate 2", "chapbilm", ["learning_rate=2"], r"must lie in \(0, 1\)"),
    ("chapbilm learning rate NaN", "chapbilm", ["learning_rate=NaN"], "must be a finite number"),
    ("chapbilm learning rate Infinity", "chapbilm", ["learning_rate=Infinity"], "finite number"),
    ("chapbilm elite share 0", "chapbilm", ["elite_share=0"], r"must lie in \(0, 1\)"),
    ("chapbil list value", "chapbil", ["population=[1,2]"], "got list"),
    ("chapbil object value", "chapbil", ['population={"a": 1}'], "got dict"),
    ("chails allocation bogus", "chails", ["allocation=simplex"], "allocation: expected one of"),
    ("chails max evaluations 0", "chails", ["max_evaluations=0"], "'max_evaluations': must be >="),
    ("ha-ils unknown key", "ha-ils", ["speed=1"], "unknown parameter 'speed'"),
    ("ortools-pbilm scale 0", "ortools-pbilm", ["ortools_scale=0"], "ortools_scale must be a pos"),
    ("ortools-pbil bad strategy", "ortools-pbil", ["ortools_first_solution=FASTEST"],
     "is not an OR-Tools first-solution strategy"),
    ("ortools-ils direction sideways", "ortools-ils", ["direction=sideways"],
     "parameter 'direction' must be one of"),
    ("ortools-dp history 3", "ortools-dp", ["history=3"], "'history' must be true or false"),
    ("greedy max evaluations", "greedy", ["max_evaluations=5"], "takes no parameters"),
    ("ha-pbilm max evaluations 0", "ha-pbilm", ["max_evaluations=0"],
     "'max_evaluations': must be >= 1"),
    ("coop-dp restarts 0", "coop-dp", ["restarts=0"], "'restarts': must be >= 1"),
    ("coop-dp unknown key", "coop-dp", ["generations=3"], "unknown parameter 'generations'"),
    ("coop-dp kicks -1", "coop-dp", ["kicks=-1"], "'kicks': must be >= 0"),
    ("exact method bogus", "exact", ["method=magic"], "method must be one of"),
    ("exact threads 0", "exact", ["threads=0"], "threads must be an integer >= 1"),
    ("exact unknown key", "exact", ["gap=0.1"], "unknown parameter 'gap'"),
    ("exact incumbent bogus", "exact", ["incumbent=best"], "incumbent must be one of"),
    ("exact oa scope bogus", "exact", ["oa_scope=all"], "oa_scope must be one of"),
    ("exact schedule bogus", "exact", ["schedule=sideways"], "schedule must be one of"),
    ("bad key name", "chapbilm", ["1x=3"], r"'1x' is not a parameter name"),
    ("very long string value", "chapbilm", ["allocation=" + "p" * 300], "value too long"),
]
for name, alg, params, frag in PARAM_CASES:
    flags = [f for p in params for f in ("--param", p)]
    CASES.append(Case("bad param (solve)", name, solve_with(*flags, alg=alg), 2, frag,
                      files={"i.json": GOOD}))
    CASES.append(Case("bad param (compare)", name,
                      compare_with("--algorithms", alg, *flags), 2, frag))
CASES += [
    Case("bad param (solve)", "param without =", solve_with("--param", "generations"), 2,
         "expected KEY=VALUE", files={"i.json": GOOD}),
    Case("bad param (solve)", "param with empty key", solve_with("--param", "=3"), 2,
         "expected KEY=VALUE", files={"i.json": GOOD}),
    Case("bad param (compare)", "param for an algorithm not in the campaign",
         compare_with("--algorithms", "greedy", "--param", "chapbilm:generations=3"), 2,
         "'chapbilm' is not in this campaign"),
    Case("bad param (compare)", "param with empty key",
         compare_with("--algorithms", "greedy", "--param", "greedy:=3"), 2, r"expected \[ALG"),
    Case("bad param (compare)", "param without =",
         compare_with("--algorithms", "greedy", "--param", "generations"), 2, r"expected \[ALG"),
    Case("bad param (compare)", "one bad among good",
         compare_with("--algorithms", "greedy,chapbilm", "--param", "chapbilm:generations=-1"),
         2, "algorithm 'chapbilm': parameter 'generations': must be >= 1"),
]

# --- campaign clashes -------------------------------------------------------------------------


def _set(tmp: Path, names: list[str] | None = None) -> None:
    """Two instance files of the 'small' set with N = 4 (names as given)."""
    folder = tmp / "set"
    folder.mkdir(exist_ok=True)
    for k, inst_name in enumerate(names or ["small-s500-n4-i1", "small-s500-n4-i2"]):
        d = copy.deepcopy(BASE)
        d["name"] = inst_name
        (folder / f"small-s500-n4-i{k + 1}.json").write_text(json.dumps(d))


CASES += [
    Case("campaign", "two files, one instance name", compare_with("--algorithms", "greedy"), 2,
         "instance name 'twin' is used by both .*i1.json and .*i2.json",
         setup=lambda t: _set(t, ["twin", "twin"])),
    Case("campaign", "an algorithm named twice", compare_with("--algorithms", "greedy,greedy"), 2,
         "'greedy' is named twice"),
    Case("campaign", "an unknown algorithm", compare_with("--algorithms", "greedy,magic"), 2,
         "unknown algorithm 'magic'"),
    Case("campaign", "empty algorithm list", compare_with("--algorithms", ",,"), 2,
         "--algorithms: no algorithm named"),
    Case("campaign", "a malformed file in the set", compare_with("--algorithms", "greedy"), 2,
         "small-s500-n4-i2.json: capacity|capacity: must be >= 1",
         setup=lambda t: (_set(t), (t / "set" / "small-s500-n4-i2.json").write_text(
             doc(put("areas", 0, "capacity", 0))))),
]

# --- damaged stores ---------------------------------------------------------------------------


def _db_setup(kind: str) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        db = tmp / "runs.sqlite"
        if kind == "garbage":
            db.write_bytes(b"this is not a database\n" * 50)
        elif kind == "truncated":
            _good_store(db)
            data = db.read_bytes()
            db.write_bytes(data[: len(data) // 3])
        elif kind == "foreign":
            con = sqlite3.connect(db)
            con.execute("CREATE TABLE other (a INTEGER)")
            con.commit()
            con.close()
        elif kind == "columns":
            con = sqlite3.connect(db)
            con.execute("CREATE TABLE runs (id INTEGER PRIMARY KEY, instance TEXT)")
            con.commit()
            con.close()
        elif kind == "pages":
            _good_store(db)
            data = bytearray(db.read_bytes())
            for k in range(100, min(len(data), 12000), 7):
                data[k] = 0xA5
            db.write_bytes(bytes(data))
        elif kind == "header":
            _good_store(db)
            data = bytearray(db.read_bytes())
            data[:16] = b"SQLite format 9\x00"
            db.write_bytes(bytes(data))
        elif kind == "directory":
            db.mkdir()
        elif kind in ("altered row", "deleted row"):
            _good_store(db)
            con = sqlite3.connect(db)
            if kind == "altered row":
                con.execute("UPDATE runs SET algorithm = 'gredy' WHERE id = 3")
            else:
                con.execute("DELETE FROM runs WHERE id = 3")
            con.commit()
            con.close()

    return setup


def _good_store(db: Path) -> None:
    from grassland.app.records import RunRecord
    from grassland.app.store import Store

    with Store(db) as store:
        for k in range(30):
            store.add(RunRecord(instance=f"i{k}", algorithm="greedy", seed=k, params_key="p",
                                params={}, status="ok", restored=k))  # fmt: skip
    con = sqlite3.connect(db)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.execute("PRAGMA journal_mode=DELETE")
    con.close()


def _unchanged(name: str) -> Callable[[Path, Ran], None]:
    """Check that the damaged store is byte for byte what the setup left."""

    def check(tmp: Path, ran: Ran) -> None:
        p = tmp / name
        if p.is_file():
            assert p.read_bytes() == (tmp / ".before").read_bytes(), "the store was modified"

    return check


DB = ["--db", "{tmp}/runs.sqlite", "--algorithms", "greedy"]
for kind, frag in [
    ("garbage", "not a readable SQLite database .*the file is left as it is"),
    ("truncated", "run store .*the file is left as it is"),
    ("foreign", r"not a grassland run store \(tables: other\)"),
    ("columns", "not a grassland run store .*left as it is"),
    ("pages", "run store .*the file is left as it is"),
    ("header", "run store .*the file is left as it is"),
    ("directory", "is a folder, not a SQLite file"),
    ("altered row", "altered|checksum"),
    ("deleted row", "deleted|row count|rows"),
]:
    CASES.append(Case("damaged store", kind, compare_with(*DB), 2, frag, setup=_db_setup(kind),
                      check=_unchanged("runs.sqlite")))

# --- broken solution files (verify) ------------------------------------------------------------


def _sol(**changes: Any) -> str:
    d: dict[str, Any] = {"format": "grassland-solution/1", "instance": NAME,
                         "tour": [1, 2, 3, 4], "sigma": [1, 1, 1, 1]}  # fmt: skip
    d.update(changes)
    return json.dumps(d)


VERIFY_CASES = [
    ("not JSON", "{", "not valid JSON"),
    ("a list", "[]", "expected a JSON object"),
    ("wrong format", _sol(format="grassland-instance/1"), "format: expected"),
    ("other instance", _sol(instance="another"), "solution is for 'another'"),
    ("tour missing", json.dumps({"format": "grassland-solution/1", "instance": NAME,
                                 "sigma": []}), "tour: missing field"),
    ("tour a string", _sol(tour="1,2,3,4"), "tour: expected a list"),
    ("tour repeats", _sol(tour=[1, 1, 3, 4]), "visited twice"),
    ("tour unknown id", _sol(tour=[1, 2, 3, 99]), "unknown area id 99"),
    ("tour misses one", _sol(tour=[1, 2, 3], sigma=[1, 1, 1]), r"misses area id\(s\) \[4\]"),
    ("tour id a string", _sol(tour=["1", 2, 3, 4]), r"tour\[0\]: expected an area id"),
    ("tour id huge", _sol(tour=[10**25, 2, 3, 4]), "unknown area id"),
    ("sigma shorter", _sol(sigma=[1, 1, 1]), "sigma has 3 values but tour has 4"),
    ("sigma 0", _sol(sigma=[0, 1, 1, 1]), r"outside \[1, 10\]"),
    ("sigma 1.5", _sol(sigma=[1.5, 1, 1, 1]), "expected an integer"),
    ("sigma true", _sol(sigma=[True, 1, 1, 1]), "expected an integer"),
    ("sigma huge int", _sol(sigma=[10**25, 1, 1, 1]), r"100000000000\.\.\. \(26 digits\) outs"),
    ("sigma 1e400", _sol(sigma=[1, 1, 1, 1]).replace("[1, 1, 1, 1]", "[1e400, 1, 1, 1]"),
     "expected an integer"),
    ("sigma NaN", _sol(sigma=[1, 1, 1, 1]).replace("[1, 1, 1, 1]", "[NaN, 1, 1, 1]"),
     "NaN is not a valid number"),
    ("duplicate key", _sol().replace('"tour"', '"tour": [4, 3, 2, 1], "tour"', 1),
     "duplicate key 'tour'"),
    ("deep nesting", _sol().replace('"tour"', '"x": ' + "[" * 3000 + "]" * 3000 + ', "tour"', 1),
     "nested too deeply"),
    ("integer of 4000 digits", _sol().replace('"sigma": [1', '"sigma": [' + "1" * 4000, 1),
     "4000 digits is too large"),
]
CASES += [
    Case("verify", name, VERIFY, 2, frag, files={"i.json": GOOD, "s.json": text})
    for name, text, frag in VERIFY_CASES
]
CASES += [
    Case("verify", "solution file missing", VERIFY, 2, "s.json: no such file",
         files={"i.json": GOOD}),
    Case("verify", "the instance given as the solution",
         ["verify", "{tmp}/i.json", "{tmp}/i.json"], 2, "format: expected 'grassland-solution/1'",
         files={"i.json": GOOD}),
    Case("verify", "an empty plan", VERIFY, 1, "the solution holds no plan",
         files={"i.json": GOOD, "s.json": _sol(tour=[], sigma=[])}),
    Case("verify", "a plan over the battery", VERIFY, 1, "feasible   NO: .*exceeds battery",
         files={"i.json": GOOD, "s.json": _sol(sigma=[10, 10, 10, 10])}),
    Case("verify", "a good plan", VERIFY, 0, "feasible   yes",
         files={"i.json": GOOD, "s.json": _sol()}),
    Case("verify", "skipped area named in the tour", VERIFY, 2, "area id 4 is skipped",
         files={"i.json": doc(put("areas", 3, "degradation", 0.29999999)),
                "s.json": _sol()}),
]

# --- output-path clashes, read-only targets, modes ----------------------------------------------


def _readonly(name: str, content: str = "keep me") -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        p = tmp / name
        p.write_text(content)
        p.chmod(0o444)

    return setup


def _still(name: str, content: str = "keep me") -> Callable[[Path, Ran], None]:
    def check(tmp: Path, ran: Ran) -> None:
        assert (tmp / name).read_text() == content

    return check


def _replaced(name: str) -> Callable[[Path, Ran], None]:
    def check(tmp: Path, ran: Ran) -> None:
        assert json.loads((tmp / name).read_text())["format"] == "grassland-solution/1"

    return check


def _mode(name: str, mode: int) -> Callable[[Path, Ran], None]:
    def check(tmp: Path, ran: Ran) -> None:
        assert stat.S_IMODE((tmp / name).stat().st_mode) == mode, oct((tmp / name).stat().st_mode)

    return check


def _symlink(tmp: Path) -> None:
    (tmp / "link.json").symlink_to(tmp / "i.json")


CASES += [
    Case("output clash", "--out is the instance", ["solve", "{tmp}/i.json", "-a", "greedy",
         "--out", "{tmp}/i.json"], 2, "--out: .*i.json is also an input file",
         files={"i.json": GOOD}, check=_still("i.json", GOOD)),
    Case("output clash", "--out is the instance by another path", ["solve", "{tmp}/i.json", "-a",
         "greedy", "--out", "{tmp}/./sub/../i.json"], 2, "is also an input file",
         files={"i.json": GOOD}, setup=lambda t: (t / "sub").mkdir(),
         check=_still("i.json", GOOD)),
    Case("output clash", "--out is a link to the instance", ["solve", "{tmp}/i.json", "-a",
         "greedy", "--out", "{tmp}/link.json"], 2, "is also an input file",
         files={"i.json": GOOD}, setup=_symlink, check=_still("i.json", GOOD)),
    Case("output clash", "--out is a directory", ["solve", "{tmp}/i.json", "-a", "greedy", "--out",
         "{tmp}"], 2, "is a directory, expected a file name", files={"i.json": GOOD}),
    Case("output clash", "--out in a missing folder", ["solve", "{tmp}/i.json", "-a", "greedy",
         "--out", "{tmp}/nope/o.json"], 2, "folder .*nope does not exist", files={"i.json": GOOD}),
    Case("output clash", "--out under a file", ["solve", "{tmp}/i.json", "-a", "greedy", "--out",
         "{tmp}/i.json/o.json"], 2, "i.json is not a folder", files={"i.json": GOOD}),
    Case("output clash", "generate --out-dir onto a file", ["generate", "--side", "500", "--n", "3",
         "--seed", "1", "--out-dir", "{tmp}/i.json"], 2, "--out-dir: .*exists and is not a folder",
         files={"i.json": GOOD}, check=_still("i.json", GOOD)),
    Case("output clash", "generate --out-dir below a file", ["generate", "--side", "500", "--n",
         "3", "--seed", "1", "--out-dir", "{tmp}/i.json/sub"], 2, "is not a folder",
         files={"i.json": GOOD}),
    Case("output clash", "compare --out-dir onto a file", compare_with("--algorithms", "greedy",
         "--out-dir", "{tmp}/i.json"), 2, "exists and is not a folder", files={"i.json": GOOD}),
    Case("output clash", "compare --db is an instance file", compare_with(
         "--algorithms", "greedy", "--db", "{tmp}/set/small-s500-n4-i1.json"), 2,
         "--db: .* is an instance file"),
    Case("read-only target", "solve onto a read-only file", SOLVE, 2,
         "o.json: exists and is read-only; use --force", files={"i.json": GOOD},
         setup=_readonly("o.json"), check=_still("o.json")),
    Case("read-only target", "solve --force onto a read-only file", [*SOLVE, "--force"], 0,
         "restored", files={"i.json": GOOD}, setup=_readonly("o.json"),
         check=_replaced("o.json")),
    Case("read-only target", "generate onto a read-only file", ["generate", "--side", "500",
         "--n", "3", "--seed", "1", "--out-dir", "{tmp}"], 2, "exists and is read-only",
         setup=_readonly("custom-s500-n3-i1.json"), check=_still("custom-s500-n3-i1.json")),
    Case("read-only target", "generate a set with one read-only file: nothing written",
         ["generate", "--set", "paper", "--out-dir", "{tmp}/p"], 2, "exists and is read-only",
         setup=lambda t: ((t / "p").mkdir(), _readonly("p/paper-s1000-n15-i5.json")(t)),
         check=lambda t, r: sorted(x.name for x in (t / "p").iterdir())
         == ["paper-s1000-n15-i5.json"]),
    Case("file mode", "a new solution follows the umask 022", SOLVE, 0, "restored",
         files={"i.json": GOOD}, check=_mode("o.json", 0o644)),
    Case("file mode", "a replaced solution keeps its mode", SOLVE, 0, "restored",
         files={"i.json": GOOD}, setup=lambda t: ((t / "o.json").write_text("x"),
                                                  (t / "o.json").chmod(0o664)),
         check=_mode("o.json", 0o664)),
]

# --- time limits, memory, runs that succeed -------------------------------------------------

SPIN = textwrap.dedent(
    '''
    """Test double: spins in a numba kernel (deaf to signals) or allocates without bound."""
    import numba
    import numpy as np
    from grassland.core.result import Result

    @numba.njit
    def spin(n):
        x = 0.0
        for i in range(n):
            x += np.sqrt(i + 1.0)
        return x

    def solve(inst, *, seed, time_limit, mode="spin"):
        if mode == "spin":
            spin(10**13)
        elif mode == "memory":
            np.ones(10**11)
        elif mode == "bytes":
            bytearray(10**11)
        elif mode == "crash":
            import os
            os._exit(9)
        elif mode == "raise":
            raise RuntimeError("broken on purpose")
        elif mode == "publish":  # a plan offered to the guard, then deaf to the clock
            from grassland.core import budget
            budget.publish(np.arange(inst.n), np.ones(inst.n, dtype=np.int64))
            spin(10**13)
        return Result(None, None)
    '''
)


def _with_stop(name: str, stop: str) -> Callable[[Path, Ran], None]:
    """The solution file says how the run ended in ``stop``; ``status`` is the exact solver's
    alone, so a stopped heuristic's file has none."""

    def check(tmp: Path, ran: Ran) -> None:
        data = json.loads((tmp / name).read_text())
        assert data.get("stop") == stop and "status" not in data, data

    return check


def _published(tmp: Path, ran: Ran) -> None:
    data = json.loads((tmp / "o.json").read_text())
    assert data["restored"] == 4 and "last one it published" in data["stopped"], data


def _feasible(tmp: Path, ran: Ran) -> None:
    data = json.loads((tmp / "o.json").read_text())
    assert data["feasible"] is True and data["restored"] == sum(data["sigma"]) > 0


CASES += [
    Case("time limit", f"{alg} with a 1 ms limit", solve_with("--time-limit", "0.001", alg=alg),
         0, "restored .* \\(feasible", files={"i.json": GOOD}, check=_feasible, marks=marks)
    for alg, marks in [
        ("greedy", ()), ("ortools-dp", ()), ("exact", (pytest.mark.slow,)), ("ortools-pbilm", ()),
        ("chapbilm", ()), ("ha-ils", ()), ("coop-dp", ()),
    ]
] + [
    Case("time limit", "a kernel deaf to signals is stopped at the hard limit",
         solve_with("--time-limit", "0.5", alg="spin-probe"), 1, "stop time_limit",
         files={"i.json": GOOD}, check=_with_stop("o.json", "time_limit")),
    Case("time limit", "a killed run returns the plan it published",
         solve_with("--time-limit", "0.5", "--param", "mode=publish", alg="spin-probe"), 0,
         "restored .* \\(feasible, stop time_limit", files={"i.json": GOOD},
         check=lambda t, r: (_feasible(t, r), _with_stop("o.json", "time_limit")(t, r),
                             _published(t, r))),
    Case("memory", "numpy asks for 745 GB", solve_with("--param", "mode=memory",
         "--memory-limit", "2G", alg="spin-probe"), 1, r"memory limit \(2.0 GB\) reached",
         files={"i.json": GOOD}, check=_with_stop("o.json", "memory_limit")),
    Case("memory", "a bytearray of 100 GB", solve_with("--param", "mode=bytes", "--memory-limit",
         "1G", alg="spin-probe"), 1, "stop memory_limit", files={"i.json": GOOD}),
    Case("run failure", "the run's process dies", solve_with("--param", "mode=crash",
         alg="spin-probe"), 3, "run failed: the run exited with status 9", files={"i.json": GOOD}),
    Case("run failure", "the algorithm raises", solve_with("--param", "mode=raise",
         alg="spin-probe"), 3, "run failed: RuntimeError: broken on purpose",
         files={"i.json": GOOD}),
    Case("good run", "greedy", SOLVE, 0, "restored .* \\(feasible\\)", files={"i.json": GOOD},
         check=_feasible),
    Case("good run", "degradation 0.29999999 is skipped with all its digits", SOLVE, 0,
         "restored", files={"i.json": doc(put("areas", 3, "degradation", 0.29999999))},
         check=lambda t, r: json.loads((t / "o.json").read_text())["skipped"] == [
             {"id": 4, "reason": "degradation 0.29999999 outside [0.3, 0.8]"}]),
    Case("good run", "capacity 10**6 is accepted", SOLVE, 0, "restored",
         files={"i.json": doc(put("areas", 0, "capacity", 10**6))}, check=_feasible),
    Case("good run", "help", ["--help"], 0, "usage: grassland"),
]

# --- a fresh probe (second session): cases the table above did not hold ------------------------
# Tried by hand first (/tmp script, then here); the ones that failed are named in the commit.


def _sql(*statements: str) -> Callable[[Path], None]:
    """A good store, then ``statements`` run on it directly (the damage)."""

    def setup(tmp: Path) -> None:
        db = tmp / "runs.sqlite"
        _good_store(db)
        con = sqlite3.connect(db)
        for s in statements:
            con.execute(s)
        con.commit()
        con.close()

    return setup


def _sol_for(inst_name: str, **changes: Any) -> str:
    return _sol(instance=inst_name, **changes)


def _spaced(tmp: Path) -> None:
    folder = tmp / "my files" / "grassland ünï"
    folder.mkdir(parents=True)
    (folder / "the instance.json").write_text(GOOD)


UNICODE = "草地-αβ 😀"
FRESH_FILE_CASES = [
    ("capacity 9.22e18", doc(put("areas", 0, "capacity", 9.22e18)),
     "capacity: too large, at most 1000000"),
    ("capacity 2**63", doc(put("areas", 0, "capacity", 2**63)), "capacity: too large"),
    ("capacity -1", doc(put("areas", 0, "capacity", -1)), "capacity: must be >= 1"),
    ("capacity 1e999 (inf)", tok("areas", 0, "capacity", "1e999"), "must be a finite number"),
    ("area id 2**63 + 1", doc(put("areas", 0, "id", 2**63 + 1)), "up to 1000000000, got 9223"),
    ("area id 2**64", doc(put("areas", 1, "id", 2**64)), r"areas\[1\]\.id: expected a positive"),
    ("area null", doc(put("areas", 2, None)), r"areas\[2\]: expected an object"),
    ("degradation NaN", tok("areas", 0, "degradation", "NaN"), "NaN is not a valid number"),
    ("seeding photo energy NaN", tok("seeding", "photo_energy", "NaN"), "NaN is not a valid"),
    ("seeding photo energy -1", doc(put("seeding", "photo_energy", -1)),
     "seeding.photo_energy: must be >= 0"),
    ("seeding gamma -1", doc(put("seeding", "gamma", -1)), "seeding.gamma: must be"),
    ("uav gravity 1e-164 (k underflows)", doc(put("uav", "gravity", 1.2818808489428304e-164)),
     "too small to compute with"),
    ("uav air density 0", doc(put("uav", "air_density", 0)), "uav.air_density: must be > 0"),
    ("uav rotors true", doc(put("uav", "rotors", True)), "uav.rotors: expected a number, got b"),
    ("uav rotors a string", doc(put("uav", "rotors", "4")), "uav.rotors: expected"),
    ("base missing", doc(drop("base")), "base: missing field"),
    ("base empty", doc(put("base", {})), r"base\.x: missing field"),
    ("base x NaN", tok("base", "x", "NaN"), "NaN is not a valid number"),
    ("base with z", doc(put("base", "z", 0.0)), "base: unknown field 'z'"),
    ("name with a tab", doc(put("name", "a\tb")), "not a valid instance name"),
    ("name null", doc(put("name", None)), "name: expected a non-empty string"),
    ("format null", doc(put("format", None)), "format: expected"),
    ("meta a string", doc(put("meta", "notes")), "meta: expected an object"),
    ("duplicate key in meta", raw('"meta": {', '"meta": {"a": 1, "a": 2, '),
     "duplicate key 'a'"),
    ("areas a number", doc(put("areas", 3)), "areas: expected a list"),
    ("UTF-16 file", GOOD.encode("utf-16"), "not a UTF-8 text file"),
    ("a lone surrogate escape", raw('"name": "', '"name": "\\ud800'), ""),
    ("100 000 nested objects", raw('"meta": {', '"meta": {"d": ' + '{"a": ' * 100000 + "1"
                                   + "}" * 100000 + ", "), "nested too deeply"),
]
CASES += [
    Case("fresh: malformed file", name, SOLVE, 2, frag, files={"i.json": text})
    for name, text, frag in FRESH_FILE_CASES
]

CASES += [
    # names are one safe pattern (ASCII letters, digits, '.', '_', '-'): a name is never a path
    Case("fresh: refused", "unicode name", SOLVE, 2, "not a valid instance name",
         files={"i.json": doc(put("name", UNICODE))},
         check=lambda t, r: not (t / "o.json").exists()),
    Case("fresh: good run", "CRLF line ends", SOLVE, 0, "restored",
         files={"i.json": json.dumps(BASE, indent=1).replace("\n", "\r\n")}, check=_feasible),
    Case("fresh: good run", "uav missing: the paper's UAV", SOLVE, 0, "restored",
         files={"i.json": doc(drop("uav"))}, check=_feasible),
    Case("fresh: good run", "compare: algorithms with a space", compare_with(
         "--algorithms", "greedy, chapbil", "--param", "chapbil:generations=2"), 0,
         "4 run\\(s\\) stored now", setup=_set),
    Case("fresh: good run", "compare: --db in a missing folder is created", compare_with(
         "--algorithms", "greedy", "--db", "{tmp}/new folder/runs.sqlite"), 0,
         "2 run\\(s\\) stored now", setup=_set,
         check=lambda t, r: sqlite3.connect(t / "new folder" / "runs.sqlite").execute(
             "SELECT COUNT(*) FROM runs").fetchone()[0] == 2),
    Case("fresh: good run", "one area", SOLVE, 0, "restored",
         files={"i.json": doc(put("areas", BASE["areas"][:1]))}, check=_feasible),
    Case("fresh: good run", "degradations 0.3 and 0.8 are restorable", SOLVE, 0, "restored",
         files={"i.json": doc(put("areas", 0, "degradation", 0.3),
                              put("areas", 1, "degradation", 0.8))},
         check=lambda t, r: json.loads((t / "o.json").read_text())["skipped"] == []),
    Case("fresh: good run", "paths with spaces and unicode",
         ["solve", "{tmp}/my files/grassland ünï/the instance.json", "-a", "greedy", "--out",
          "{tmp}/my files/grassland ünï/the solution.json"], 0, "restored", setup=_spaced,
         check=lambda t, r: json.loads((t / "my files" / "grassland ünï" / "the solution.json")
                                    .read_text())["feasible"] is True),
    Case("fresh: good run", "seed 2**63 - 1", solve_with("--seed", str(2**63 - 1),
         "--generations", "2", alg="chapbil"), 0, "restored", files={"i.json": GOOD}),
    Case("fresh: good run", "time limit 1e-300", solve_with("--time-limit", "1e-300"), 0,
         "restored", files={"i.json": GOOD}, check=_feasible),
    Case("fresh: good run", "memory limit none", solve_with("--memory-limit", "none"), 0,
         "restored", files={"i.json": GOOD}),
    Case("fresh: good run", "memory limit 256M", solve_with("--memory-limit", "256M"), 0,
         "restored", files={"i.json": GOOD}),
    Case("fresh: good run", "battery too small: no plan, exit 1", SOLVE, 1,
         "no feasible plan|INFEASIBLE", files={"i.json": doc(put("battery_capacity", 1e-3))}),
    Case("fresh: good run", "seed capacity too small: no plan, exit 1", SOLVE, 1,
         "no feasible plan|INFEASIBLE", files={"i.json": doc(put("seed_capacity", 1e-3))}),
]  # every command's --help: tests/app/test_cli.py

FRESH_FLAG_CASES = [
    ("--out empty", ["solve", "{tmp}/i.json", "-a", "greedy", "--out", ""], "--out"),
    # never a real device here: before the fix, --out /dev/full (as root) replaced the device
    ("--out is a named pipe", solve_with()[:-1] + ["{tmp}/pipe"],
     "--out: .*pipe: exists and is not a regular file", ),
    ("--out on a read-only file system path", solve_with()[:-1] + ["/proc/o.json"],
     "/proc/o.json: cannot write"),
    ("--out in a missing folder with spaces", solve_with()[:-1] + ["{tmp}/no such/o.json"],
     "folder .*no such does not exist"),
    ("time limit 1e7 + 1", solve_with("--time-limit", "10000001"), "--time-limit: at most"),
    ("memory limit 255M", solve_with("--memory-limit", "255M"), "at least 256 MB"),
    ("memory limit 1.5.5G", solve_with("--memory-limit", "1.5.5G"), "expected a size"),
    ("param key not ASCII", solve_with("--param", "générations=3", alg="chapbilm"),
     "not a parameter name|unknown parameter"),
    ("param generations NaN", solve_with("--param", "generations=NaN", alg="chapbilm"),
     "generations: must be a finite number"),
    ("param threads 0", solve_with("--param", "threads=0", alg="chapbilm"), "threads"),
    ("ortools-dp max evaluations", solve_with("--max-evaluations", "50", alg="ortools-dp"),
     "'ortools-dp': takes no max_evaluations"),
    ("exact max evaluations", solve_with("--max-evaluations", "50", alg="exact"),
     "unknown parameter 'max_evaluations'"),
    ("greedy --generations", solve_with("--generations", "3"), "takes no parameters"),
    ("compare: runs 100001", compare_with("--runs", "100001", "--algorithms", "greedy"),
     r"--runs: must be an integer in \[1, 100000\]"),
    ("compare: instances dir missing", compare_with("--algorithms", "greedy",
     "--instances-dir", "{tmp}/nowhere"), "nowhere"),
    ("compare: --db is a named pipe", compare_with("--algorithms", "greedy", "--db",
     "{tmp}/pipe"), "run store .*pipe: not a regular file"),
    ("compare: --db on a read-only file system path", compare_with("--algorithms", "greedy",
     "--db", "/proc/runs.sqlite"), "run store /proc/runs.sqlite: cannot open it"),
    ("compare: ortools-dp param max evaluations", compare_with("--algorithms", "ortools-dp",
     "--param", "max_evaluations=9"), "takes no max_evaluations"),
    ("exact-set: n 0", ["exact-set", "--set", "small", "--n", "0", "--out-dir", "{tmp}/e"],
     "--n"),
    ("exact-set: time limit nan", ["exact-set", "--set", "small", "--n", "4", "--time-limit",
     "nan", "--out-dir", "{tmp}/e"], "--time-limit"),
    ("exact-set: unknown set", ["exact-set", "--set", "huge", "--n", "4", "--out-dir",
     "{tmp}/e"], "huge"),
    ("export: missing store", ["export", "--db", "{tmp}/none.sqlite", "--out", "{tmp}/x"],
     "none.sqlite"),
    ("export: garbage store", ["export", "--db", "{tmp}/i.json", "--out", "{tmp}/x"],
     "i.json"),
    ("score: no solutions folder", ["score", "--instances", "{tmp}/i.json", "--solutions",
     "{tmp}/nope", "--out-dir", "{tmp}/s"], "nope"),
    ("generate: n 2001", ["generate", "--side", "500", "--n", "2001", "--seed", "1",
     "--out-dir", "{tmp}/g"], r"--n: must be an integer in \[1, 2000\]"),
    ("generate: out-dir on a read-only file system", ["generate", "--side", "500", "--n", "3",
     "--seed", "1", "--out-dir", "/proc/g"], "--out-dir"),
]
CASES += [
    Case("fresh: bad flag", name, argv, 2, frag, files={"i.json": GOOD},
         setup=(lambda t: os.mkfifo(t / "pipe")) if "pipe" in name else None)
    for name, argv, frag in FRESH_FLAG_CASES
]

FRESH_VERIFY_CASES = [
    ("tour ids as floats", _sol(tour=[1.0, 2, 3, 4]), r"tour\[0\]: expected an area id"),
    ("instance missing", json.dumps({"format": "grassland-solution/1", "tour": [1, 2, 3, 4],
                                     "sigma": [1, 1, 1, 1]}), "instance"),
    ("sigma -1", _sol(sigma=[-1, 1, 1, 1]), "outside"),
    ("sigma a list of lists", _sol(sigma=[[1], 1, 1, 1]), "expected an integer"),
    ("sigma above the capacity", _sol(sigma=[BASE["areas"][0]["capacity"] + 1, 1, 1, 1]),
     "outside"),
    ("sigma 10**300", _sol(sigma=[10**300, 1, 1, 1]), "digits"),
    ("tour id 2**63", _sol(tour=[2**63, 2, 3, 4]), "unknown area id|expected an area id"),
    ("format missing", json.dumps({"instance": NAME, "tour": [1, 2, 3, 4],
                                   "sigma": [1, 1, 1, 1]}), "format: expected"),
    ("UTF-16 solution", "", "not a UTF-8 text file"),
]
CASES += [
    Case("fresh: verify", name, VERIFY, 2, frag,
         files={"i.json": GOOD, "s.json": text if text else _sol().encode("utf-16")})
    for name, text, frag in FRESH_VERIFY_CASES
]

FRESH_DB = [
    ("a checksum changed", _sql("UPDATE runs SET checksum = 'x' WHERE id = 5"),
     "altered|checksum"),
    ("a restored value changed", _sql("UPDATE runs SET restored = restored + 1 WHERE id = 7"),
     "altered|checksum"),
    ("a row added by hand", _sql("CREATE TEMP TABLE t AS SELECT * FROM runs WHERE id = 2",
                                 "UPDATE t SET id = 1000, seed = seed + 100",
                                 "INSERT INTO runs SELECT * FROM t"), "altered|checksum|rows"),
    ("a future schema version", _sql("UPDATE meta SET value = '99' WHERE key = "
                                     "'schema_version'"), "schema version 99 is not one"),
    ("a schema version that is text", _sql("UPDATE meta SET value = 'abc' WHERE key = "
                                           "'schema_version'"), "schema version abc is not one"),
    ("the meta table emptied", _sql("DELETE FROM meta"), "schema version|rows|meta"),
    ("the runs table dropped", _sql("DROP TABLE runs"), "not a grassland run store"),
    ("an empty file", lambda t: (t / "runs.sqlite").write_bytes(b""), ""),
    ("a garbage WAL beside it", lambda t: (_good_store(t / "runs.sqlite"),
     (t / "runs.sqlite-wal").write_bytes(b"\x00garbage" * 500)), ""),
]
CASES += [
    Case("fresh: damaged store", name, compare_with(*DB), 2 if frag else 0, frag, setup=setup,
         check=_unchanged("runs.sqlite") if frag else None)
    for name, setup, frag in FRESH_DB
]

@pytest.fixture()
def spin_probe(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> Iterator[None]:
    folder = tmp_path_factory.mktemp("spin")
    (folder / "spin_probe_mod.py").write_text(SPIN)
    monkeypatch.syspath_prepend(str(folder))
    spec = AlgorithmSpec("spin-probe", "reference", "spin_probe_mod:solve", "test double")
    monkeypatch.setitem(algorithms.REGISTRY, spec.name, spec)
    # A process started in the background by a non-interactive shell (`cmd &`, nohup) inherits
    # SIGINT ignored, and Python then never raises KeyboardInterrupt: the Ctrl-C tests below
    # would wait forever. They test our handling of Ctrl-C, so give them Python's own handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    # A Ctrl-C sent 0.5 s after start can land inside a first import (matplotlib's, for the
    # report) and leave that module half-initialised for every later test of this process
    # ("KeyError: 'Rectangle:kwdoc'"); a real process exits after Ctrl-C, so import them first.
    import grassland.app.anytime_figures  # noqa: F401
    import grassland.app.figures  # noqa: F401
    import grassland.app.report  # noqa: F401
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("case", case_params(CASES))
def test_probe(
    case: Case,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    spin_probe: None,
) -> None:
    monkeypatch.chdir(tmp_path)
    old_umask = os.umask(0o022)
    try:
        write_files(tmp_path, case.files)
        if case.category.removeprefix("fresh: ").startswith((
            "bad param (compare)", "bad flag", "bad seed", "campaign", "damaged store",
            "output clash")) and not (
            tmp_path / "set"
        ).exists():
            _set(tmp_path)
        if case.setup is not None:
            case.setup(tmp_path)
        db = tmp_path / "runs.sqlite"
        if db.is_file():
            (tmp_path / ".before").write_bytes(db.read_bytes())
        before = snapshot(tmp_path)
        rc = main(expand(case.argv, tmp_path))
    finally:
        os.umask(old_umask)
    out, err = capsys.readouterr()
    ran = Ran(rc, out, err)
    assert_clean(ran, case.rc, case.fragment, stdout=True)
    if rc == 2:
        assert_wrote_nothing(before, snapshot(tmp_path))
    run_check(case, tmp_path, ran)


def test_probe_table_is_large_and_covers_every_category() -> None:
    categories = {c.category for c in CASES}
    assert len(CASES) >= 150
    for needed in ("malformed file", "bad flag", "bad seed", "bad param (solve)",
                   "bad param (compare)", "damaged store", "output clash", "read-only target",
                   "time limit", "memory", "verify", "campaign"):  # fmt: skip
        assert needed in categories, needed


# --- cases that need more than one command -----------------------------------------------------


def _campaign_argv(tmp: Path, *extra: str) -> list[str]:
    return expand(compare_with("--db", "{tmp}/runs.sqlite", *extra), tmp)


def test_printed_counts_are_the_rows_stored(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _set(tmp_path)
    assert main(_campaign_argv(tmp_path, "--algorithms", "greedy", "--runs", "2")) == 0
    err = capsys.readouterr().err
    con = sqlite3.connect(tmp_path / "runs.sqlite")
    stored = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    con.close()
    assert stored == 4 and "4 run(s) stored now (0 failed), 0 already stored" in err
    assert main(_campaign_argv(tmp_path, "--algorithms", "greedy", "--runs", "2")) == 0
    assert "0 run(s) stored now (0 failed), 4 already stored" in capsys.readouterr().err


def test_a_run_stored_meanwhile_by_another_process_is_not_counted_as_done(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from grassland.app import campaign
    from grassland.app.store import Store

    tasks = campaign.plan_tasks([generate(500, 4, 1, "t")], [algorithms.get("greedy")], 3, 1)
    real_execute = campaign.execute

    def execute_and_race(task: campaign.Task) -> dict[str, Any]:
        row = real_execute(task)
        if task.run == 1:  # another campaign on the same store gets there first
            with Store(tmp_path / "runs.sqlite") as other:
                other.add(row)
        return row

    monkeypatch.setattr(campaign, "execute", execute_and_race)
    with Store(tmp_path / "runs.sqlite") as store:
        summary = campaign.run_campaign(tasks, store, progress=False)
        assert store.count() == 3
    assert (summary.done, summary.not_stored, summary.skipped) == (2, 1, 0)


def test_an_altered_row_is_reported_not_dropped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _set(tmp_path)
    assert main(_campaign_argv(tmp_path, "--algorithms", "greedy")) == 0
    capsys.readouterr()
    con = sqlite3.connect(tmp_path / "runs.sqlite")
    con.execute("UPDATE runs SET algorithm = 'gredy' WHERE id = 1")
    con.commit()
    con.close()
    rc = main(_campaign_argv(tmp_path, "--algorithms", "greedy"))
    err = capsys.readouterr().err
    assert rc == 2 and re.search("altered|checksum|integrity", err), err


def test_ctrl_c_stops_a_deaf_run_within_2_s_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spin_probe: None
) -> None:
    (tmp_path / "i.json").write_text(GOOD)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    rc = main(expand(solve_with(alg="spin-probe"), tmp_path))
    elapsed = time.perf_counter() - start
    timer.join()
    assert rc == 130 and "interrupted" in capsys.readouterr().err
    assert elapsed < 2.5  # 0.5 s until Ctrl-C, then at most 2 s
    assert not (tmp_path / "o.json").exists()


def test_ctrl_c_stops_a_campaign_and_keeps_every_finished_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spin_probe: None
) -> None:
    _set(tmp_path)
    fired = threading.Event()

    def interrupt() -> None:
        fired.set()
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(1.5, interrupt)
    start = time.perf_counter()
    timer.start()
    rc = main(_campaign_argv(tmp_path, "--algorithms", "greedy,spin-probe", "--jobs", "1"))
    elapsed = time.perf_counter() - start
    timer.cancel()  # a campaign that ended on its own must not leave a Ctrl-C for pytest
    timer.join()
    err = capsys.readouterr().err
    assert fired.is_set(), f"the campaign ended before the Ctrl-C: exit {rc}, {err!r}"
    assert rc == 130 and elapsed < 3.5
    con = sqlite3.connect(tmp_path / "runs.sqlite")
    rows = con.execute("SELECT algorithm, status FROM runs").fetchall()
    con.close()
    assert all(a == "greedy" and s == "ok" for a, s in rows)  # the spinning run never lands


def test_the_time_limit_stops_a_deaf_run_within_the_slack(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spin_probe: None
) -> None:
    (tmp_path / "i.json").write_text(GOOD)
    start = time.perf_counter()
    rc = main(expand(solve_with("--time-limit", "1", alg="spin-probe"), tmp_path))
    elapsed = time.perf_counter() - start
    assert rc == 1 and elapsed < 1.0 + runner.slack(1.0) + 0.5  # + the fork and the file
    data = json.loads((tmp_path / "o.json").read_text())
    assert data["stop"] == "time_limit" and "killed" in data["stopped"]


def test_a_store_in_a_folder_that_cannot_be_written_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A read-only file system, as seen by ``os.access`` (the test runs as any user, even root:
    by hand on a tmpfs remounted read-only the message was "not a readable SQLite database")."""
    _set(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    _good_store(ro / "runs.sqlite")
    before = (ro / "runs.sqlite").read_bytes()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: (
        False if Path(p) in (ro, ro / "runs.sqlite") and mode & os.W_OK
        else real(p, mode)))  # fmt: skip
    rc = main(expand(compare_with("--db", "{tmp}/ro/runs.sqlite", "--algorithms", "greedy"),
                      tmp_path))  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert "is not writable (a read-only file system?)" in err, err
    assert (ro / "runs.sqlite").read_bytes() == before
    assert sorted(p.name for p in ro.iterdir()) == ["runs.sqlite"]


@pytest.mark.slow  # a fresh interpreter for the console script (~5-10 s)
def test_sigterm_stops_a_campaign_like_ctrl_c_and_keeps_every_finished_row(tmp_path: Path) -> None:
    """SIGTERM of a --jobs 2 campaign: exit 143, "terminated", no loky warnings, rows kept, and
    the resumed campaign stores exactly the rest (by hand: 18 rows at the signal, 12 on resume)."""
    _set(tmp_path)
    exe = Path(sys.executable).parent / "grassland"
    argv = [str(exe), *_campaign_argv(tmp_path, "--algorithms", "chapbilm", "--runs", "20",
                                      "--jobs", "2", "--param", "chapbilm:generations=30")]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    db = tmp_path / "runs.sqlite"
    deadline = time.time() + 120
    while time.time() < deadline and _stored(db) < 2:
        time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert err.rstrip().endswith("grassland: terminated") and "Warning" not in err, err
    kept = _stored(db)
    assert 2 <= kept < 40
    rc = subprocess.run(argv[:-4] + ["--jobs", "1", "--param", "chapbilm:generations=30"],
                        capture_output=True, text=True, check=False)  # fmt: skip
    assert rc.returncode == 0, rc.stderr
    assert f"{40 - kept} run(s) stored now (0 failed), {kept} already stored" in rc.stderr
    assert _stored(db) == 40


def _stored(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(db, timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@pytest.mark.slow  # starts a driver and two loky workers in fresh interpreters (~15 s)
def test_workers_die_with_their_driver(tmp_path: Path) -> None:
    """SIGKILL of a --jobs 2 driver while its workers run: none of them outlives it."""
    _set(tmp_path)
    folder = tmp_path / "plug"
    folder.mkdir()
    (folder / "spin_probe_mod.py").write_text(SPIN)
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(folder)!r})
        from grassland.app import algorithms
        from grassland.app.algorithms import AlgorithmSpec
        from grassland.app.cli import main
        algorithms.register(AlgorithmSpec("spin-probe", "reference", "spin_probe_mod:solve", "x"))
        main({_campaign_argv(tmp_path, "--algorithms", "spin-probe", "--jobs", "2")!r})
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        kids: set[int] = set()
        while time.time() < deadline and len(_workers(kids)) < 4:  # 2 workers, 2 guards
            time.sleep(0.3)
            kids = _descendants(proc.pid)
        assert len(_workers(kids)) >= 4, "the workers did not start"
    finally:
        proc.kill()
        proc.wait()
    time.sleep(1.5)
    alive = {pid for pid in kids if _alive(pid)}
    assert not alive, f"orphans: {alive}"


def _descendants(pid: int) -> set[int]:
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            children = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        for c in map(int, children):
            out.add(c)
            todo.append(c)
    return out


def _workers(pids: set[int]) -> set[int]:
    out = set()
    for pid in pids:
        try:
            if b"LokyProcess" in Path(f"/proc/{pid}/cmdline").read_bytes():
                out.add(pid)
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(") ")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


# --- through the console script: where a traceback would reach the terminal ----------------------

SLOW = pytest.mark.slow  # a fresh interpreter each: ~3 s idle, ~10 s on a loaded machine
SUBPROCESS_CASES = [
    pytest.param("seed -1", solve_with("--seed", "-1", alg="chapbilm"), 2, id="seed -1"),
    pytest.param("deep nesting", SOLVE, 2, id="deep nesting"),
    pytest.param("time limit nan for ortools", solve_with("--time-limit", "nan",
                 alg="ortools-pbilm"), 2, id="time limit nan", marks=SLOW),
    pytest.param("generate --n 20000", ["generate", "--side", "500", "--n", "20000", "--seed",
                 "1", "--out-dir", "{tmp}/g"], 2, id="generate --n 20000", marks=SLOW),
    pytest.param("a directory as --db", compare_with("--db", "{tmp}", "--algorithms", "greedy"),
                 2, id="directory as --db", marks=SLOW),
    pytest.param("output pipe closed early", ["verify", "{tmp}/i.json", "{tmp}/s.json"], 0,
                 id="pipe closed", marks=SLOW),
]


@pytest.mark.parametrize(("name", "argv", "rc"), SUBPROCESS_CASES)
def test_console_script_prints_no_traceback(name: str, argv: list[str], rc: int,
                                            tmp_path: Path) -> None:  # fmt: skip
    (tmp_path / "i.json").write_text(
        raw('"meta": {', '"meta": {"d": ' + "[" * 9000 + "]" * 9000 + ", ")
        if name == "deep nesting" else GOOD
    )  # fmt: skip
    (tmp_path / "s.json").write_text(_sol())
    _set(tmp_path)
    exe = Path(sys.executable).parent / "grassland"
    cmd = [str(exe), *expand(argv, tmp_path)]
    if name == "output pipe closed early":
        proc = subprocess.run(" ".join(cmd) + " | head -c 1 > /dev/null; exit ${PIPESTATUS[0]}",
                              shell=True, executable="/bin/bash", capture_output=True, text=True,
                              check=False)  # fmt: skip
        assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr, proc.stderr
        return
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == rc, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("grassland: error: ")
