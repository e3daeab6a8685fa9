"""Property test: random corruptions of a valid file are either accepted and valid, or rejected
with the clean :class:`InputError` (never another exception)."""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grassland.core.errors import InputError
from grassland.core.instance import Instance, instance_to_dict, parse_instance
from grassland.core.io import atomic_write_text
from tests.conftest import hand_instance

BASE = instance_to_dict(hand_instance(3))

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


PATHS = [p for p in _paths(BASE) if p]


@st.composite
def corrupted(draw: st.DrawFn) -> str:
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent: Any = data
        try:
            for key in path[:-1]:
                parent = parent[key]
            action = draw(st.sampled_from(["replace", "delete", "duplicate"]))
            if action == "delete":
                del parent[path[-1]]
            elif action == "duplicate" and isinstance(parent, list):
                parent.append(copy.deepcopy(parent[path[-1]]))
            else:
                parent[path[-1]] = draw(junk)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier corruption removed this path
    text = json.dumps(data, allow_nan=True)
    if draw(st.booleans()) and len(text) > 2:  # sometimes also damage the text itself
        cut = draw(st.integers(1, len(text) - 1))
        text = text[:cut]
    return text


def _valid(inst: Instance) -> None:
    assert inst.n >= 1 and inst.battery_capacity > 0
    assert np.isfinite(inst.dist).all() and np.isfinite(inst.q).all()
    assert (inst.cap >= 1).all() and len(set(inst.ids.tolist())) == inst.n
    assert math.isfinite(inst.k) and inst.k > 0


@settings(max_examples=400, deadline=None, derandomize=bool(os.environ.get("CI")),
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(corrupted())
def test_corrupted_files_are_accepted_valid_or_cleanly_rejected(text: str) -> None:
    try:
        inst = parse_instance(text, "fuzz.json")
    except InputError as exc:
        msg = str(exc)
        assert msg.startswith("fuzz.json: ") and "\n" not in msg
        return
    _valid(inst)


def test_atomic_write_leaves_old_content_on_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "f.json"
    target.write_text("old")

    def boom(*_: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr("grassland.core.io.os.replace", boom)
    with pytest.raises(InputError, match="cannot write"):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]  # no temp file left behind
