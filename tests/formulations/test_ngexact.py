"""The exact search beyond 26 areas (formulations/ngexact.py): prefix tables, targets, optima."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from grassland.formulations import exact, ngexact
from grassland.formulations import ngexact_kernels as kern
from grassland.formulations.enumeration import brute_force
from grassland.formulations.ngroute import neighbourhoods, ng_upper_bound

from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance

from .test_frontier import _references

ROOT = Path(__file__).resolve().parents[2]
QUICK = dict(bins=60, final_bins=None, iterations=4, dssr_rounds=2, neighbours=6)


def _inst(name: str):  # type: ignore[no-untyped-def]
    return read_instance(ROOT / "instances" / f"{name}.json")


def _prices(inst, opt: int | None = None) -> tuple[float, np.ndarray | None, np.ndarray]:  # type: ignore[no-untyped-def]
    ng = ng_upper_bound(inst, price_rounds=3, target=opt, **QUICK)  # type: ignore[arg-type]
    assert ng.memory is not None
    return ng.lam, ng.prices, ng.memory


def _split_energy(inst, tour: list[int], sigma: list[int], cut: int) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    """Energy of the prefix ``tour[:cut]`` (legs from the base to ``tour[cut]`` included) and of
    the suffix ``tour[cut:]`` (its seeding and its legs home), and the suffix's load."""
    k, m, d = inst.k, inst.mass, inst.dist
    unit = inst.unit_energy
    loads = np.cumsum([inst.q[a] * s for a, s in zip(tour, sigma, strict=True)][::-1])[::-1]
    nodes = [0] + [a + 1 for a in tour] + [0]
    legs = []
    for i in range(len(nodes) - 1):
        load = loads[i] if i < len(tour) else 0.0
        legs.append(k * d[nodes[i], nodes[i + 1]] * (m + load) ** 1.5)
    pre = sum(legs[:cut + 1]) + sum(unit[a] * s for a, s in zip(tour[:cut], sigma[:cut],
                                                                 strict=True))
    suf = sum(legs[cut + 1:]) + sum(unit[a] * s for a, s in zip(tour[cut:], sigma[cut:],
                                                                strict=True))
    return float(pre), float(suf), float(loads[cut])


@pytest.mark.parametrize("width", [1, 3, 5])
def test_completion_below_every_prefix_of_a_tiny_instance(width: int) -> None:
    """Every tour of a 5-area instance with random ``sigma``, cut at every position: the bound
    in front of the exact suffix label is at most the prefix's exact energy (random prices,
    two battery prices, memories of ``width`` areas, a coarse grid so that bins matter)."""
    inst = _inst("small-s500-n5-i1")
    n = inst.n
    rng = np.random.default_rng(width)
    pi = rng.normal(0.0, 2e4, n)
    lam = 3e5
    tables = ngexact.prefix_tables(inst, [(lam, pi), (2 * lam, None)], 7, int(inst.cap.sum()),
                                   neighbourhoods(inst, width), width)
    search = ngexact._Search(inst, tables)
    checked = 0
    for tour in itertools.permutations(range(n)):
        for _ in range(6):
            sigma = [int(rng.integers(1, inst.cap[a] + 1)) for a in tour]
            ev = evaluate(inst, list(tour), sigma)
            for cut in range(1, n):
                pre, suf, load = _split_energy(inst, list(tour), sigma, cut)
                assert pre + suf == pytest.approx(ev.total, rel=1e-12)
                if load > tables.top:
                    continue
                mask = np.int64(sum(1 << a for a in tour[cut:]))
                units = sum(sigma[cut:])
                target = sum(sigma)
                for t in range(2):
                    rest = float(tables.pis[t].sum() - sum(tables.pis[t, a] for a in tour[cut:]))
                    c = kern.completion(tables.F[t], float(tables.lams[t]), rest, search.legc,
                                        search.mass, cut, tour[cut], mask, load, units, target,
                                        search.inv_delta, tables.nb, tables.slope, tables.delta)
                    assert c <= pre * (1 + 1e-12) + 1e-6, (tour, sigma, cut, t, c, pre)
                    checked += 1
    assert checked > 5000


def test_table_entries_grow_with_the_load() -> None:
    inst = _inst("small-s500-n6-i1")
    lam, pi, memory = _prices(inst)
    tables = ngexact.prefix_tables(inst, [(lam, pi)], 40, None, memory, 4)
    F = tables.F[0]
    finite = np.isfinite(F[:, :, :, :-1]) & np.isfinite(F[:, :, :, 1:])
    assert finite.any()
    assert (F[:, :, :, 1:][finite] >= F[:, :, :, :-1][finite] - 1e-6).all()


@pytest.mark.parametrize("name", ["small-s500-n6-i1", "small-s800-n7-i2", "small-s1000-n8-i3"])
def test_targets_above_the_optimum_unreachable_and_the_optimum_found(name: str) -> None:
    inst = _inst(name)
    opt = int(brute_force(inst).restored)
    lam, pi, memory = _prices(inst)
    proof = ngexact.prove(inst, start=opt + 2, stop=0, prices=[(lam, pi)], bins=100,
                          memory=memory, width=6)
    results = [(t["target"], t["result"]) for t in proof.targets]
    assert results == [(opt + 2, "unreachable"), (opt + 1, "unreachable"), (opt, "plan")]
    assert proof.status == "optimal" and proof.upper_bound == opt and proof.units == opt
    assert proof.plan is not None
    ev = evaluate(inst, list(proof.plan[0]), list(proof.plan[1]))
    assert ev.feasible and ev.restored == opt


def test_reproduces_proven_optima_n10_to_n12() -> None:
    refs = _references(12, 10)
    assert len(refs) >= 20
    for name, opt in refs[::9]:
        inst = _inst(name)
        lam, pi, memory = _prices(inst, opt)
        ng = ng_upper_bound(inst, **QUICK)  # type: ignore[arg-type]
        assert ng.bound is not None and ng.bound >= opt
        proof = ngexact.prove(inst, start=ng.bound, stop=opt - 1, prices=[(lam, pi)],
                              bins=150, memory=memory, width=8, threads=2)
        assert proof.units == opt and proof.upper_bound == opt, (name, proof.targets)
        assert proof.plan is not None
        assert evaluate(inst, list(proof.plan[0]), list(proof.plan[1])).restored == opt


@pytest.mark.slow
def test_proves_the_proven_optima_up_to_n25() -> None:
    """Every 12th reference of N = 15-25 (ten, N = 15-20), from the ng bound down to the
    optimum plus one (the reference plan is the incumbent), 60 s and 3 GB per proof. Every
    bound it proves is at least the optimum; a finished descent proves exactly the optimum with
    every target unreachable; most descents finish (measured: 7 of 10 within 60 s, 1.6-44 s
    each; large-s1000-n20-i1 reached 66 of 65, the two seedcap ones stopped by time or memory,
    the family where the labelling's load dominance is off too). Without the limits one proof
    ran past 7 minutes and 10 GB."""
    refs = _references(25, 15)[::12]
    finished = 0
    for name, opt in refs:
        inst = _inst(name)
        ng = ng_upper_bound(inst, bins=200, final_bins=None, iterations=6, dssr_rounds=4,
                            price_rounds=6, target=opt, threads=2)
        assert ng.bound is not None and ng.bound >= opt and ng.memory is not None
        if ng.bound == opt:
            finished += 1
            continue  # nothing left to prove
        proof = ngexact.prove(inst, start=ng.bound, stop=opt, prices=[(ng.lam, ng.prices)],
                              memory=ng.memory, threads=2, deadline=time.perf_counter() + 60.0,
                              max_bytes=3 << 30)
        assert proof.upper_bound is None or proof.upper_bound >= opt, (name, proof.targets)
        if proof.upper_bound is not None:  # every target above the proven bound was refuted
            assert all(t["result"] == "unreachable" for t in proof.targets
                       if t["target"] > proof.upper_bound), (name, proof.targets)
        if proof.status == "bound":
            assert proof.upper_bound == opt, (name, proof.targets)
            finished += 1
    assert finished >= 6, f"{finished} of {len(refs)} descents finished"


def test_memory_guard_stops_with_memory_limit() -> None:
    inst = _inst("small-s500-n10-i1")
    lam, pi, memory = _prices(inst)
    proof = ngexact.prove(inst, start=40, stop=30, prices=[(lam, pi)], memory=memory,
                          max_bytes=1 << 10)
    assert proof.status == "memory_limit" and proof.upper_bound is None


def test_exact_ngroute_proves_with_the_search() -> None:
    name, opt = next(r for r in _references(12, 10) if r[0].startswith("small-s700"))
    inst = _inst(name)
    res = exact.solve(inst, method="ngroute", threads=1, ng_prove=True)
    assert res.exact is not None
    assert res.exact.status == "optimal" and res.exact.upper_bound == opt
    assert res.tour is not None and res.sigma is not None
    ev = evaluate(inst, list(res.tour), list(res.sigma))
    assert ev.feasible and ev.restored == opt
    if "ng_prove_status" in res.stats:  # the ng bound alone may already meet the plan
        assert res.stats["upper_bound_source"] in ("ngexact", "ngroute", "relaxation")
        assert all(t["result"] == "unreachable" for t in res.stats["ng_prove_targets"])
    off = exact.solve(inst, method="ngroute", threads=1)  # the default: the bound alone
    assert "ng_prove_status" not in off.stats
    assert off.exact is not None and off.exact.upper_bound >= opt
    with pytest.raises(InputError, match="ng_prove"):
        exact.check_params({"ng_prove": "yes"})


def test_deadline_stops_with_nothing_proved() -> None:
    inst = _inst("small-s500-n10-i1")
    lam, pi, memory = _prices(inst)
    proof = ngexact.prove(inst, start=40, stop=30, prices=[(lam, pi)], memory=memory,
                          threads=2, deadline=0.0)
    assert proof.status == "time_limit" and proof.upper_bound is None
    assert all(t["result"] == "time_limit" for t in proof.targets)
