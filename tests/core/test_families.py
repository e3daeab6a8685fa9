"""The instance families of grassland.core.families: deterministic, as documented, byte for byte."""

from __future__ import annotations

import statistics

import numpy as np
import pytest

from grassland.app.cli import main
from grassland.core.allocation import greedy_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.families import FAMILIES, FAMILY_IDS, RHO, generate_family
from grassland.core.generator import FAMILY_SETS, SCENARIOS, SETS, generate_set
from grassland.core.instance import dumps_instance, read_instance
from grassland.core.tours import nearest_neighbour_tour
from tests.conftest import INSTANCES


@pytest.mark.parametrize("set_name", sorted(FAMILY_SETS))
def test_shipped_family_sets_regenerate_byte_for_byte(set_name: str) -> None:
    instances = generate_set(set_name)
    expected = sum(len(sides) * len(seeds) for _n, sides, seeds in FAMILY_SETS[set_name])
    assert len(instances) == expected
    for inst in instances:
        path = INSTANCES / f"{inst.name}.json"
        assert path.read_text() == dumps_instance(inst), path.name


def test_every_shipped_family_file_belongs_to_a_set() -> None:
    names = {i.name for s in FAMILY_SETS for i in generate_set(s)}
    files = {p.stem for fam in FAMILIES for p in INSTANCES.glob(f"{fam}-s*-n*-i*.json")}
    assert files == names


def test_family_sets_are_listed_in_sets_with_their_sizes() -> None:
    for name, blocks in FAMILY_SETS.items():
        assert name in FAMILIES
        assert set(SETS[name][0]) == {b[0] for b in blocks}
    assert SETS["paper"] == ((15,), (1, 2, 3, 4, 5))


@pytest.mark.parametrize("family", list(FAMILIES))
def test_generation_is_deterministic_and_feasible(family: str) -> None:
    a = generate_family(family, 700, 14, 3)
    b = generate_family(family, 700, 14, 3)
    assert dumps_instance(a) == dumps_instance(b)
    assert a.name == f"{family}-s700-n14-i3"
    assert len(a.areas) == 14
    # the battery is RHO times the nearest-neighbour plan with one unit everywhere: feasible
    tour = nearest_neighbour_tour(a)
    ev = evaluate(a, tour, np.ones(a.n, dtype=np.int64))
    assert ev.feasible
    assert a.battery_capacity == pytest.approx(RHO[700] * ev.total, rel=1e-12)


def test_stream_ids_are_unique_and_cover_every_family() -> None:
    assert set(FAMILY_IDS) == set(FAMILIES)
    assert len(set(FAMILY_IDS.values())) == len(FAMILY_IDS)


def test_pressure_table_is_the_paper_median() -> None:
    """RHO[S]: median over the paper set's five seeds of E_max / E(nearest neighbour, sigma=1)."""
    for side in SCENARIOS:
        ratios = []
        for inst in generate_set("paper"):
            if inst.meta["side"] != side:
                continue
            tour = nearest_neighbour_tour(inst)
            ratios.append(inst.battery_capacity / evaluate(inst, tour, np.ones(inst.n, int)).total)
        assert RHO[side] == pytest.approx(statistics.median(ratios), abs=0.006)


def test_geometry_is_independent_across_scenarios() -> None:
    """Unlike the paper's generator, one seed does not give the same layout scaled."""
    small = generate_family("uniform", 500, 10, 1)
    big = generate_family("uniform", 1000, 10, 1)
    xs = np.array([a.x for a in small.areas]) / 500
    xb = np.array([a.x for a in big.areas]) / 1000
    assert not np.allclose(xs, xb)
    other = generate_family("cluster", 500, 10, 1)
    assert [a.x for a in other.areas] != [a.x for a in small.areas]


def test_rules_do_what_they_say() -> None:
    side = 800
    uni = generate_family("uniform", side, 30, 2)
    assert uni.base == (0.0, 0.0) and uni.seed_capacity is None and uni.skipped == ()
    assert {a.capacity for a in uni.areas} == {SCENARIOS[side][0]}
    assert all(0.3 <= a.degradation <= 0.8 for a in uni.areas)
    assert generate_family("centre", side, 5, 1).base == (400.0, 400.0)
    assert generate_family("edge", side, 5, 1).base == (400.0, 0.0)
    mixed = generate_family("mixed", side, 200, 1)
    caps = np.array([a.capacity for a in mixed.areas])
    assert caps.min() >= 1 and caps.max() <= 2 * SCENARIOS[side][0] - 1 and len(set(caps)) > 20
    opened = generate_family("open", side, 200, 1)
    lvl = np.array([a.degradation for a in opened.areas])
    assert lvl.min() < 0.3 and lvl.max() > 0.8 and ((lvl > 0) & (lvl < 1)).all()
    assert len(opened.skipped) == int(((lvl < 0.3) | (lvl > 0.8)).sum()) > 0
    clu = generate_family("cluster", side, 40, 1)
    xy = np.array([(a.x, a.y) for a in clu.areas])
    assert (xy >= 0).all() and (xy <= side).all()
    # clustered: the mean nearest-neighbour distance is well below the uniform layout's
    def mean_nn(inst):  # type: ignore[no-untyped-def]
        d = inst.dist[1:, 1:] + np.diag(np.full(inst.n, np.inf))
        return d.min(axis=1).mean()

    assert mean_nn(clu) < 0.7 * mean_nn(generate_family("uniform", side, 40, 1))


def test_binding_seed_capacity() -> None:
    inst = generate_family("seedcap", 900, 12, 4)
    assert inst.seed_capacity is not None
    tour = nearest_neighbour_tour(inst)
    free = inst.replace(seed_capacity=None)
    greedy = greedy_allocation(free, tour)
    assert greedy.sigma is not None
    assert float(inst.q @ greedy.sigma) > inst.seed_capacity  # the greedy plan no longer fits
    assert evaluate(inst, tour, np.ones(inst.n, dtype=np.int64)).feasible


def test_bad_family_arguments() -> None:
    with pytest.raises(InputError, match="family"):
        generate_family("nope", 500, 5, 1)
    with pytest.raises(InputError, match="side"):
        generate_family("uniform", 550, 5, 1)
    with pytest.raises(InputError, match="n: must be"):
        generate_family("uniform", 500, 0, 1)
    with pytest.raises(InputError, match="seed"):
        generate_family("uniform", 500, 5, -1)


def test_cli_generates_a_family_set(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    name = sorted(FAMILY_SETS)[0]
    assert main(["generate", "--set", name, "--out-dir", str(tmp_path)]) == 0
    files = sorted(tmp_path.glob("*.json"))
    assert len(files) == len(generate_set(name))
    for f in files:
        assert f.read_text() == (INSTANCES / f.name).read_text()
        read_instance(f)
