"""A hypothesis fuzzer for ``grassland solve`` and ``grassland verify``.

Instance and solution files are the shipped format with one part replaced by an arbitrary JSON
value (or dropped, or the text mangled), and the flags are arbitrary strings. Whatever comes in:

- the exit status is 0, 1 or 2 (3 would be a failure inside the program: a bug);
- no traceback is printed;
- exit 2 means exactly one line on stderr and no output file;
- a solution that ``solve`` writes verifies with the status ``solve`` reported.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from grassland.app.cli import main
from grassland.core.generator import generate
from grassland.core.instance import instance_to_dict

BASE = instance_to_dict(generate(500, 4, 1, "fuzz"))
SOLUTION = {"format": "grassland-solution/1", "instance": BASE["name"], "tour": [1, 2, 3, 4],
            "sigma": [1, 1, 1, 1]}  # fmt: skip

FUZZ = settings(
    max_examples=int(os.environ.get("GRASSLAND_FUZZ_EXAMPLES", "60")),  # more: a deeper run
    deadline=None,  # no per-example deadline (a loaded machine); the run time is bounded below
    # CI replays the same examples every time (a submission is not failed by a new draw); a
    # developer's run draws new ones, which is how the gravity underflow was found
    derandomize=bool(os.environ.get("CI")),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
#: longest time limit a fuzzed solve may get: a valid large limit with valid large parameters
#: would otherwise run for as long as it says (60 examples stay under ~20 s)
MAX_FUZZ_LIMIT = 2.0


def _long_limit(text: str) -> bool:
    try:
        value = float(text)
    except ValueError:
        return False
    return value > MAX_FUZZ_LIMIT

scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**40), max_value=10**40)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
json_values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                 max_size=3),
    max_leaves=6,
)  # fmt: skip


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into ``obj`` (dict keys and list indices), the root excluded."""
    out = []
    if isinstance(obj, dict):
        items: Any = obj.items()
    elif isinstance(obj, list):
        items = enumerate(obj)
    else:
        return out
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


@st.composite
def mutated(draw: st.DrawFn, base: dict[str, Any]) -> str:
    """``base`` with one part replaced, dropped or added, as JSON text (maybe mangled)."""
    d = copy.deepcopy(base)
    path = draw(st.sampled_from(_paths(d)))
    parent: Any = d
    for key in path[:-1]:
        parent = parent[key]
    action = draw(st.sampled_from(["replace", "replace", "drop", "add"]))
    if action == "replace":
        parent[path[-1]] = draw(json_values)
    elif action == "drop":
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent[draw(st.text(max_size=8))] = draw(json_values)
    else:
        parent.append(draw(json_values))
    text = json.dumps(d, allow_nan=True)
    cut = draw(st.none() | st.integers(min_value=0, max_value=len(text)))
    if cut is not None and draw(st.booleans()):  # sometimes a truncated file
        text = text[:cut]
    return text


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _clean(rc: int, err: str, out_file: Path | None = None) -> None:
    assert rc in (0, 1, 2), f"exit {rc}: {err}"
    assert "Traceback" not in err, err
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith("grassland: error: "), err
        if out_file is not None:
            assert not out_file.exists()


@FUZZ
@given(text=mutated(BASE))
def test_solve_any_instance_file(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        inst, out = Path(tmp) / "i.json", Path(tmp) / "o.json"
        inst.write_text(text)
        rc, stdout, err = _run(["solve", str(inst), "-a", "greedy", "--out", str(out)])
        _clean(rc, err, out)
        if rc in (0, 1):
            data = json.loads(out.read_text())
            assert data["format"] == "grassland-solution/1"
            vrc, vout, verr = _run(["verify", str(inst), str(out)])
            assert vrc == rc, (vout, verr)


@FUZZ
@given(text=mutated(SOLUTION))
def test_verify_any_solution_file(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        inst, sol = Path(tmp) / "i.json", Path(tmp) / "s.json"
        inst.write_text(json.dumps(BASE))
        sol.write_text(text)
        rc, stdout, err = _run(["verify", str(inst), str(sol)])
        _clean(rc, err)
        if rc in (0, 1):
            assert "restored" in stdout or "holds no plan" in stdout


@FUZZ
@given(data=st.binary(max_size=300))
def test_verify_any_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        inst, sol = Path(tmp) / "i.json", Path(tmp) / "s.json"
        inst.write_bytes(data)
        sol.write_text(json.dumps(SOLUTION))
        rc, _, err = _run(["verify", str(inst), str(sol)])
        _clean(rc, err)
        assert rc == 2


flag_text = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=10),
)
param_text = st.builds(
    lambda k, v: f"{k}={v}",
    st.sampled_from(["generations", "population", "iterations", "learning_rate", "elite_share",
                     "threads", "speed", "", "max_evaluations", "ils_strength"]),
    st.one_of(flag_text, json_values.map(lambda v: json.dumps(v, allow_nan=True))),
)  # fmt: skip


@FUZZ
@given(
    algorithm=st.sampled_from(["greedy", "chapbil", "ha-pbil", "simplex", ""]),
    seed=st.none() | flag_text,
    time_limit=st.none() | flag_text,
    params=st.lists(param_text, max_size=3),
)
def test_solve_any_flags(
    algorithm: str, seed: str | None, time_limit: str | None, params: list[str]
) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        inst, out = Path(tmp) / "i.json", Path(tmp) / "o.json"
        inst.write_text(json.dumps(BASE))
        argv = ["solve", str(inst), "-a", algorithm, "--out", str(out)]
        if seed is not None:
            argv += [f"--seed={seed}"]
        # a small limit keeps the heuristics quick when every value happens to be good
        assume(time_limit is None or not _long_limit(time_limit))
        argv += [f"--time-limit={time_limit if time_limit is not None else 0.3}"]
        argv += [f"--param={p}" for p in params] + ["--param=generations=2"] * (
            algorithm != "greedy" and not params
        )
        rc, _, err = _run(argv)
        _clean(rc, err, out)
