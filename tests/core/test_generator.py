"""The generator of docs/model.md and the shipped sets, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from grassland.core.errors import InputError
from grassland.core.generator import SCENARIOS, generate, generate_set
from grassland.core.instance import dumps_instance
from tests.conftest import INSTANCES


def test_generator_follows_the_spec_draw_order() -> None:
    inst = generate(700, 6, 42, "small")
    rng = np.random.default_rng(42)
    x, y, lvl = rng.uniform(0, 700, 6), rng.uniform(0, 700, 6), rng.uniform(0.3, 0.8, 6)
    assert [a.x for a in inst.areas] == list(x)
    assert [a.y for a in inst.areas] == list(y)
    assert [a.degradation for a in inst.areas] == list(lvl)
    assert {a.capacity for a in inst.areas} == {20}
    assert inst.battery_capacity == 2.27e7 and inst.base == (0.0, 0.0)
    assert [a.id for a in inst.areas] == [1, 2, 3, 4, 5, 6]
    assert inst.name == "small-s700-n6-i42"


def test_scenario_table() -> None:
    # section 5.1.1: six sides 500..1000 m; per 100 m of side, 5 more circles per area and
    # 4.55e6 more battery (exact in floating point: whole numbers below 2**53)
    assert sorted(SCENARIOS) == [500, 600, 700, 800, 900, 1000]
    for i, side in enumerate(sorted(SCENARIOS)):
        assert SCENARIOS[side] == (10 + 5 * i, 1.36e7 + 4.55e6 * i)
    assert SCENARIOS[1000] == (35, 3.635e7)


@pytest.mark.parametrize("set_name", ["paper", "small", "large"])
def test_shipped_sets_regenerate_byte_for_byte(set_name: str) -> None:
    instances = generate_set(set_name)
    assert len(instances) == {"paper": 30, "small": 180, "large": 30}[set_name]
    for inst in instances:
        path = INSTANCES / f"{inst.name}.json"
        assert path.read_text() == dumps_instance(inst), path.name


def test_bad_generator_arguments() -> None:
    with pytest.raises(InputError, match="side"):
        generate(550, 5, 1)
    with pytest.raises(InputError, match="n: must be >= 1"):
        generate(500, 0, 1)
    with pytest.raises(InputError, match="set"):
        generate_set("huge")
