"""Instance model: validation, derived arrays, JSON round trip, skipped areas."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from grassland.core.errors import InputError
from grassland.core.instance import (
    UAV,
    Area,
    Instance,
    dumps_instance,
    instance_from_dict,
    instance_to_dict,
    parse_instance,
    read_instance,
    write_instance,
)
from tests.conftest import INSTANCES, hand_instance


def test_derived_arrays_are_computed_once_and_read_only(three_areas: Instance) -> None:
    inst = three_areas
    assert inst.n == 3 and list(inst.ids) == [1, 2, 3]
    assert inst.q == pytest.approx([1.5, 1.6, 1.8])
    assert inst.unit_energy == pytest.approx([16.0, 17.0, 19.0])
    assert inst.k == pytest.approx(1.0)
    assert inst.dist.shape == (4, 4)
    assert inst.dist[0, 1] == pytest.approx(5.0) and inst.dist[1, 3] == pytest.approx(3.0)
    assert np.allclose(inst.dist, inst.dist.T)
    for arr in (inst.ids, inst.q, inst.unit_energy, inst.cap, inst.dist):
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(AttributeError):
        inst.battery_capacity = 1.0  # type: ignore[misc]


def test_paper_constant_k() -> None:
    # k = sqrt(9.8^3 / (2 * 1.024 * 0.2 * 6)) with the paper's constants
    assert UAV().k == pytest.approx(math.sqrt(9.8**3 / 2.4576), rel=1e-12)
    assert UAV().k == pytest.approx(19.56967, rel=1e-6)  # 941.192 / 2.4576 = 382.97, sqrt


def test_skipped_areas_are_kept_but_not_in_the_trip(three_areas: Instance) -> None:
    assert [a.id for a in three_areas.areas] == [1, 2, 3, 4]
    assert three_areas.skipped == ((4, "degradation 0.9 outside [0.3, 0.8]"),)
    with pytest.raises(InputError, match="not a restorable area"):
        three_areas.index_of(4)


def test_replace_revalidates_and_recomputes(three_areas: Instance) -> None:
    moved = three_areas.replace(base=(3.0, 0.0))
    assert moved.dist[0, 2] == pytest.approx(0.0)
    with pytest.raises(InputError, match="battery_capacity"):
        three_areas.replace(battery_capacity=0.0)


def test_round_trip_through_a_file(tmp_path: Path, three_areas: Instance) -> None:
    path = tmp_path / "i.json"
    write_instance(three_areas, path)
    back = read_instance(path)
    assert back == three_areas
    assert dumps_instance(back) == path.read_text()


def test_optional_blocks_default_to_the_paper() -> None:
    data = {
        "format": "grassland-instance/1",
        "name": "x",
        "base": {"x": 0, "y": 0},
        "battery_capacity": 1e7,
        "areas": [{"id": 1, "x": 1, "y": 2, "degradation": 0.5, "capacity": 3}],
    }
    inst = instance_from_dict(data)
    assert inst.uav == UAV() and inst.seed_capacity is None and inst.seeding.eta == 1e5


def _valid() -> dict:
    return instance_to_dict(hand_instance(3))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("battery_capacity"), "battery_capacity: missing field"),
        (lambda d: d.update(battery_capacity=0), "battery_capacity: must be > 0"),
        (lambda d: d.update(battery_capacity=-5.0), "battery_capacity: must be > 0"),
        (lambda d: d.update(battery_capacity="big"), "battery_capacity: expected a number"),
        (lambda d: d.update(format="other/1"), "format: expected"),
        (lambda d: d["areas"][1].update(id=1), r"areas\[1\] \(id 1\)\.id: duplicate id 1"),
        (lambda d: d["areas"][2].update(capacity=0), r"\(id 3\)\.capacity: must be >= 1"),
        (lambda d: d["areas"][2].update(capacity=2.5), r"\(id 3\)\.capacity: expected an integer"),
        (lambda d: d["areas"][0].pop("x"), r"areas\[0\] \(id 1\)\.x: missing field"),
        (lambda d: d["areas"][0].update(id=0), r"areas\[0\]\.id: expected a positive integer"),
        (lambda d: d["areas"][0].update(id="a"), r"areas\[0\]\.id: expected a positive integer"),
        (lambda d: d["areas"][0].update(degradation=1.5), r"degradation: must lie in \[0, 1\]"),
        (lambda d: d["areas"][0].update(y=None), r"\(id 1\)\.y: expected a number"),
        (lambda d: d["uav"].update(mass=-1), "uav.mass: must be > 0"),
        (lambda d: d["uav"].update(rotors=2.5), "uav.rotors: expected an integer"),
        (lambda d: d["uav"].update(wings=2), "uav: unknown field 'wings'"),
        (lambda d: d.update(areas=[]), "areas: at least one area"),
        (lambda d: d.update(areas={}), "areas: expected a list"),
        (lambda d: d.update(base=[0, 0]), "base: expected an object"),
        (lambda d: d.update(seed_capacity=0), "seed_capacity: must be > 0"),
        (lambda d: d.update(name=""), "name: expected a non-empty string"),
        (
            lambda d: [a.update(degradation=0.1) for a in d["areas"]],
            "no area has degradation",
        ),
    ],
)
def test_malformed_instances_name_the_field(mutate, message: str) -> None:  # type: ignore[no-untyped-def]
    data = _valid()
    mutate(data)
    with pytest.raises(InputError, match=message):
        instance_from_dict(data)


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_rejected(token: str) -> None:
    text = json.dumps(_valid()).replace(
        '"battery_capacity": 1000.0', f'"battery_capacity": {token}'
    )
    with pytest.raises(InputError, match=f"{token} is not a valid number"):
        parse_instance(text, "f.json")


def test_not_json() -> None:
    with pytest.raises(InputError, match=r"f.json: not valid JSON"):
        parse_instance("{", "f.json")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_instance(tmp_path / "nope.json")


def test_constructor_validates_too() -> None:
    with pytest.raises(InputError, match="duplicate id"):
        Instance("x", (0, 0), 1.0, (Area(1, 0, 0, 0.5, 1), Area(1, 1, 1, 0.5, 1)))
    with pytest.raises(InputError, match="base.x: must be a finite number"):
        Instance("x", (math.nan, 0), 1.0, (Area(1, 0, 0, 0.5, 1),))


def test_every_shipped_instance_loads() -> None:
    files = sorted(INSTANCES.glob("*.json"))
    assert len(files) >= 240
    for f in files:
        inst = read_instance(f)
        if f.name.startswith(("paper-", "small-", "large-")):
            assert inst.n == len(inst.areas)  # the generator draws l in [0.3, 0.8)
        else:  # the families (docs/families.md): `hard` draws l over (0, 1), some areas skipped
            assert 1 <= inst.n <= len(inst.areas)
