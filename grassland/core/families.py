"""Instance families beyond the paper's generator (docs/families.md): seeded and deterministic.

The paper's generator (:mod:`grassland.core.generator`, which lists these families' sets) draws one
layout per seed and scales it to the six scenarios, puts the base in a corner, gives every area the
same capacity, no seed capacity, and draws degradations only from the restorable range. Each family
here changes one of those choices (or the size), so that a method that only does well on the
paper's layout shows it.

Every family instance is a pure function of ``(family, side, n, seed)``:

1. ``rng = numpy.random.default_rng([FAMILY_IDS[family], side, n, seed])``: a fresh stream per
   family, scenario, size and seed, so no two scenarios share a layout (the paper set's six
   scenarios of one seed are the same geometry scaled).
2. Coordinates, then degradations, then capacities are drawn from ``rng`` in that order (the
   family's ``layout``, ``degradation`` and ``capacity`` rules below).
3. The base is placed (``base`` rule), then the battery is set relative to a reference plan: the
   nearest-neighbour tour of :func:`grassland.core.tours.nearest_neighbour_tour` with one unit
   circle per restorable area, priced by the core evaluator, times the pressure ``RHO[side]``
   (the median of ``E_max`` over that reference energy on the paper set, per scenario). That
   keeps the paper's battery pressure at any N (the paper's fixed ``E_max`` cannot fly 30 areas
   at S = 500) and guarantees a feasible instance.
4. A binding seed capacity (``seed_capacity`` rule ``"binding"``) is set halfway between the seed
   weight of one unit per area and the weight the greedy allocation of the reference tour carries
   without it: the greedy plan no longer fits, a plan with one unit everywhere still does.

Names follow the shipped sets: ``<family>-s<side>-n<N>-i<seed>``, ``N`` the number of areas in
the file (with ``degradation="open"`` some of them are skipped, so fewer are restorable).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grassland.core.allocation import greedy_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Area, Instance
from grassland.core.scenarios import SCENARIOS, instance_name
from grassland.core.tours import nearest_neighbour_tour

#: Battery pressure per scenario: ``E_max / E_ref`` with ``E_ref`` the energy of the
#: nearest-neighbour tour at one unit per area; the median over the five ``paper`` seeds of each
#: scenario (measured by ``tests/core/test_families.py::test_pressure_table_is_the_paper_median``).
RHO: dict[int, float] = {500: 1.86, 600: 2.28, 700: 2.63, 800: 2.94, 900: 3.21, 1000: 3.44}

LAYOUTS = ("uniform", "cluster")
BASES = ("corner", "centre", "edge")
CAPACITIES = ("scenario", "mixed")
SEED_CAPACITIES = ("none", "binding")
DEGRADATIONS = ("restorable", "open")


@dataclass(frozen=True)
class Family:
    """One family: a choice per rule and what it is meant to stress (docs/families.md).

    ``layout``: ``uniform`` (x, y ~ U(0, S)) or ``cluster`` (``max(2, round(sqrt(N) / 2))``
    centres ~ U(0.15 S, 0.85 S), each area picks a centre uniformly and lies at a normal offset
    of standard deviation 0.06 S, clipped to the square). ``base``: ``corner`` (0, 0),
    ``centre`` (S/2, S/2) or ``edge`` (S/2, 0). ``capacity``: ``scenario`` (every area the
    scenario's ``c``) or ``mixed`` (``c_i ~ U{1, ..., 2c - 1}``, mean ``c``). ``seed_capacity``:
    ``none`` or ``binding`` (see the module docstring). ``degradation``: ``restorable``
    (``l ~ U(0.3, 0.8)``, the paper's generator) or ``open`` (``l ~ U(0, 1)``, the paper's text:
    about half the areas fall outside the restorable range and are skipped).
    """

    name: str
    stresses: str
    layout: str = "uniform"
    base: str = "corner"
    capacity: str = "scenario"
    seed_capacity: str = "none"
    degradation: str = "restorable"

    def __post_init__(self) -> None:
        for rule, allowed in (
            ("layout", LAYOUTS),
            ("base", BASES),
            ("capacity", CAPACITIES),
            ("seed_capacity", SEED_CAPACITIES),
            ("degradation", DEGRADATIONS),
        ):
            if getattr(self, rule) not in allowed:
                raise ValueError(f"family {self.name}: {rule} must be one of {allowed}")


#: Every family, measured or not; docs/families.md says which were kept and why.
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("uniform", "the paper's layout with an independent geometry per scenario"),
        Family("cluster", "clustered areas: long jumps between clusters", layout="cluster"),
        Family("centre", "the base in the middle: no single sweep direction", base="centre"),
        Family("edge", "the base on an edge", base="edge"),
        Family("mixed", "heterogeneous capacities: where the extra units go", capacity="mixed"),
        Family("seedcap", "a binding seed capacity", seed_capacity="binding"),
        Family("open", "degradations over (0, 1): skipped areas", degradation="open"),
        Family(
            "hard",
            "all of the above at once",
            layout="cluster",
            base="centre",
            capacity="mixed",
            seed_capacity="binding",
            degradation="open",
        ),
    )
}

#: Stable stream ids: never renumber (the shipped files depend on them); append new families.
FAMILY_IDS: dict[str, int] = {
    "uniform": 1401,
    "cluster": 1402,
    "centre": 1403,
    "edge": 1404,
    "mixed": 1405,
    "seedcap": 1406,
    "open": 1407,
    "hard": 1408,
}



def _coordinates(fam: Family, rng: np.random.Generator, side: int, n: int) -> np.ndarray:
    if fam.layout == "uniform":
        x = rng.uniform(0, side, n)
        y = rng.uniform(0, side, n)
        return np.column_stack([x, y])
    k = max(2, int(round(np.sqrt(n) / 2)))
    centres = rng.uniform(0.15 * side, 0.85 * side, (k, 2))
    pick = rng.integers(0, k, n)
    pts = centres[pick] + rng.normal(0.0, 0.06 * side, (n, 2))
    return np.clip(pts, 0.0, float(side))


def _base(fam: Family, side: int) -> tuple[float, float]:
    return {"corner": (0.0, 0.0), "centre": (side / 2, side / 2), "edge": (side / 2, 0.0)}[
        fam.base
    ]


def generate_family(family: str, side: int, n: int, seed: int) -> Instance:
    """One instance of ``family`` (see the module docstring for the draw order)."""
    if family not in FAMILIES:
        raise InputError(f"family: expected one of {', '.join(FAMILIES)}, got {family!r}")
    if side not in SCENARIOS:
        raise InputError(f"side: expected one of {sorted(SCENARIOS)}, got {side}")
    if n < 1:
        raise InputError(f"n: must be >= 1, got {n}")
    if seed < 0:
        raise InputError(f"seed: must be >= 0, got {seed}")
    fam = FAMILIES[family]
    capacity, _paper_battery = SCENARIOS[side]
    rng = np.random.default_rng([FAMILY_IDS[family], side, n, seed])
    xy = _coordinates(fam, rng, side, n)
    lo, hi = (0.3, 0.8) if fam.degradation == "restorable" else (0.0, 1.0)
    lvl = rng.uniform(lo, hi, n)
    if fam.capacity == "scenario":
        caps = np.full(n, capacity, dtype=np.int64)
    else:
        caps = rng.integers(1, 2 * capacity, n)  # U{1, ..., 2c - 1}
    areas = tuple(
        Area(
            id=i + 1,
            x=float(xy[i, 0]),
            y=float(xy[i, 1]),
            degradation=float(lvl[i]),
            capacity=int(caps[i]),
        )
        for i in range(n)
    )
    name = instance_name(family, side, n, seed)
    meta = {"set": family, "family": family, "side": side, "seed": seed}
    draft = Instance(name=name, base=_base(fam, side), battery_capacity=1.0, areas=areas, meta=meta)
    if draft.n == 0:
        raise InputError(f"{name}: no restorable area was drawn; pick another seed")
    tour = nearest_neighbour_tour(draft)
    ones = np.ones(draft.n, dtype=np.int64)
    battery = float(RHO[side] * evaluate(draft, tour, ones).total)
    inst = draft.replace(battery_capacity=battery)
    if fam.seed_capacity == "binding":
        base_load = float(inst.q.sum())
        alloc = greedy_allocation(inst, tour)
        assert alloc.sigma is not None  # one unit everywhere fits by construction
        greedy_load = float(inst.q @ alloc.sigma)
        inst = inst.replace(seed_capacity=base_load + 0.5 * (greedy_load - base_load))
    return inst
