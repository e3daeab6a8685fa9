"""The field model: core instances from a profile score every trip in joules, exactly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from grassland import UAV, Seeding, evaluate
from grassland.field.geo import read_site
from grassland.field.model import FieldModel, si_energy
from grassland.field.profiles import PROFILES

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "field" / "xilingol.geojson"
BASE = (116.6690, 43.5530)


@pytest.fixture(scope="module")
def model() -> FieldModel:
    p = PROFILES["agras-t40"]
    return FieldModel(read_site(EXAMPLE, BASE, p.circle_radius_m), p)


def test_restorable_and_skipped(model: FieldModel) -> None:
    ids = [model.site.areas[i].id for i in model.restorable]
    assert ids == [1, 2, 3, 4, 6, 7, 9]
    assert dict(model.skipped) == {
        5: "degradation 0.85 outside [0.3, 0.8]",
        8: "degradation 0.22 outside [0.3, 0.8]",
    }


def test_core_evaluator_equals_the_si_formula(model: FieldModel) -> None:
    """Random trips on the example: the core's number is the SI energy written out directly."""
    p = model.profile
    rng = np.random.default_rng(3)
    for _ in range(40):
        members = sorted(rng.choice(model.restorable, size=int(rng.integers(1, 5)), replace=False))
        inst = model.instance(members, [model.capacity(i) for i in members], "t")
        tour = rng.permutation(len(members)).astype(np.int64)
        sigma = np.array([rng.integers(1, model.capacity(members[a]) + 1) for a in tour])
        ev = evaluate(inst, tour, sigma)
        areas = [model.site.areas[members[a]] for a in tour]
        seeds = [s * p.seed_kg(a.degradation) for s, a in zip(sigma, areas, strict=True)]
        loads = [sum(seeds[t:]) for t in range(len(seeds))] + [0.0]
        pts = [np.zeros(2)] + [np.array(a.centre) for a in areas] + [np.zeros(2)]
        legs = [float(np.hypot(*(b - a))) for a, b in zip(pts[:-1], pts[1:], strict=True)]
        degr = [a.degradation for a in areas]
        expected = si_energy(p, legs, loads, list(sigma), degr, model.work_power_w)
        assert ev.total == pytest.approx(expected, rel=1e-12)
        assert model.kg(ev.loads[0]) == pytest.approx(sum(seeds), rel=1e-12)
        assert model.seed_cap_kg is not None
        cap = model.seed_cap_kg * (1 + 1e-9)
        assert ev.feasible == (expected <= p.usable_energy_j * (1 + 1e-9) and sum(seeds) <= cap)


def test_paper_profile_gives_the_core_constants(model: FieldModel) -> None:
    paper = FieldModel(model.site, PROFILES["paper"])
    assert paper.uav == UAV() and paper.seeding == Seeding()
    assert paper.battery == 3.635e7 and paper.seed_capacity is None


def test_flight_time(model: FieldModel) -> None:
    p = model.profile
    i = model.restorable[0]
    a = model.site.areas[i]
    inst = model.instance([i], [a.capacity], "t")
    t = model.trip_time_s(inst, np.array([0]), np.array([10]))
    d = float(np.hypot(*a.centre))
    assert p.accel_m_s2 is not None
    hop = 2 * math.sqrt(2 * p.circle_radius_m / p.accel_m_s2)  # stop-and-go, never at cruise
    expected = 2 * d / p.cruise_speed_m_s + 10 * (
        p.photo_time_s + hop + p.seed_kg(a.degradation) * p.seeding_time_s_per_kg
    )
    assert t == pytest.approx(expected)
