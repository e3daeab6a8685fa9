"""The exact labelling algorithm: agreement with brute force, certificates, bounds and limits."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from grassland.formulations import labelling_kernels as kern
from grassland.formulations.enumeration import brute_force
from grassland.formulations.labelling import (
    BOUND_NAME,
    MAX_AREAS,
    root_upper_bound,
    solve_labelling,
)

from grassland.core.allocation import exact_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import energy_batch, evaluate
from grassland.core.generator import generate
from grassland.core.instance import Area, Instance, read_instance
from grassland.core.tours import held_karp_table, hk_index
from tests.conftest import INSTANCES, hand_instance


def full_enumeration(inst: Instance) -> int | None:
    """Every tour and every sigma vector (tiny instances only): the optimum by definition."""
    n = inst.n
    grids = np.array(list(itertools.product(*[range(1, int(c) + 1) for c in inst.cap])))
    best: int | None = None
    for perm in itertools.permutations(range(n)):
        tour = np.array(perm, dtype=np.int64)
        sigmas = grids[:, tour]  # sigma aligned with the tour
        ok = energy_batch(inst, tour, sigmas) <= inst.energy_limit
        if inst.seed_capacity is not None:
            ok &= (inst.q[tour] * sigmas).sum(axis=1) <= inst.seed_capacity * (1 + 1e-9)
        if ok.any():
            units = int(sigmas[ok].sum(axis=1).max())
            best = units if best is None else max(best, units)
    return best


def tiny(
    seed: int, n: int, cap: int, battery: float, seed_capacity: float | None = None
) -> Instance:
    """A random instance with small capacities, so that every sigma vector can be listed."""
    rng = np.random.default_rng(seed)
    areas = tuple(
        Area(i + 1, float(rng.uniform(0, 300)), float(rng.uniform(0, 300)),
             float(rng.uniform(0.3, 0.8)), int(rng.integers(1, cap + 1)))
        for i in range(n)
    )
    return Instance(f"tiny-{seed}", (0.0, 0.0), battery, areas, seed_capacity=seed_capacity)


def check_certificate(inst: Instance, res, optimum: int | None) -> None:  # type: ignore[no-untyped-def]
    st = res.stats
    assert st["bound"] == BOUND_NAME
    assert st["labels"] >= st["labels_kept"] >= 0
    if optimum is None:
        assert res.exact.status == "infeasible"
        assert res.tour is None and res.sigma is None
        assert st["target_proved_infeasible"] == inst.n
        return
    assert res.exact.status == "optimal"
    ev = evaluate(inst, res.tour, res.sigma)
    assert ev.feasible, ev.violations
    assert ev.restored == optimum == res.exact.upper_bound == res.exact.lower_bound
    assert st["target_proved_infeasible"] == optimum + 1
    assert res.exact.gap == 0.0


@pytest.mark.parametrize("seed", range(8))
def test_tiny_instances_match_full_enumeration(seed: int) -> None:
    n = 3 + seed % 3
    # batteries from "nothing fits" to "nearly everything fits"
    battery = [2.0e5, 1.2e6, 2.0e6, 3.0e6][seed % 4]
    inst = tiny(seed, n, 3, battery)
    optimum = full_enumeration(inst)
    res = solve_labelling(inst, None)
    check_certificate(inst, res, optimum)


@pytest.mark.parametrize("seed", range(1000, 1030))
def test_random_tiny_instances_match_full_enumeration(seed: int) -> None:
    """Random sizes, capacities, batteries and seed capacities (300 such seeds agreed offline)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    cap = int(rng.integers(1, 5 if n <= 4 else 4))
    battery = float(rng.uniform(3e5, 4e6))
    seed_capacity = None if rng.random() < 0.7 else float(rng.uniform(5, 30))
    inst = tiny(seed, n, cap, battery, seed_capacity)
    res = solve_labelling(inst, None)
    check_certificate(inst, res, full_enumeration(inst))


def test_seed_capacity_is_respected() -> None:
    free = tiny(11, 4, 3, 3.0e6)
    optimum_free = full_enumeration(free)
    inst = tiny(11, 4, 3, 3.0e6, seed_capacity=12.0)
    optimum = full_enumeration(inst)
    assert optimum is not None and optimum_free is not None and optimum < optimum_free
    res = solve_labelling(inst, None)
    check_certificate(inst, res, optimum)


@pytest.mark.parametrize(
    "name",
    [f"small-s{s}-n{n}-i{i}" for s, n, i in
     [(500, 5, 1), (700, 5, 2), (1000, 5, 3), (600, 6, 4), (900, 6, 5), (800, 6, 1),
      (500, 7, 2), (1000, 7, 4)]],
)
def test_small_instances_match_brute_force(name: str) -> None:
    inst = read_instance(INSTANCES / f"{name}.json")
    oracle = brute_force(inst)
    res = solve_labelling(inst, None)
    check_certificate(inst, res, oracle.restored)


def test_hand_instances() -> None:
    for n_areas in (1, 2, 3):
        for battery in (30.0, 120.0, 400.0, 1000.0):
            inst = hand_instance(n_areas, battery)
            res = solve_labelling(inst, None)
            check_certificate(inst, res, full_enumeration(inst))


def test_no_plan_at_all_is_proved_infeasible() -> None:
    inst = generate(500, 6, 1).replace(battery_capacity=1.0e5)
    res = solve_labelling(inst, None)
    check_certificate(inst, res, None)
    assert res.exact.upper_bound is None


def test_weak_incumbent_is_raised_round_by_round() -> None:
    inst = read_instance(INSTANCES / "small-s1000-n7-i4.json")
    optimum = brute_force(inst).restored
    assert optimum is not None
    tour = np.arange(inst.n, dtype=np.int64)
    weak = (tour, np.ones(inst.n, dtype=np.int64))
    res = solve_labelling(inst, weak, schedule="ascend")
    check_certificate(inst, res, optimum)
    assert res.stats["incumbent_restored"] >= inst.n
    assert res.stats["round_targets"][-1] == optimum + 1


@pytest.mark.parametrize(
    "name", ["small-s1000-n7-i4", "small-s500-n8-i1", "small-s900-n10-i2", "small-s700-n12-i3"]
)
def test_both_schedules_prove_the_same_optimum(name: str) -> None:
    inst = read_instance(INSTANCES / f"{name}.json")
    weak = (np.arange(inst.n, dtype=np.int64), np.ones(inst.n, dtype=np.int64))
    down = solve_labelling(inst, weak, schedule="descend")
    up = solve_labelling(inst, weak, schedule="ascend")
    assert down.exact.status == up.exact.status == "optimal"
    assert down.exact.upper_bound == up.exact.upper_bound
    for res in (down, up):
        assert evaluate(inst, res.tour, res.sigma).restored == res.exact.upper_bound
    # descend walks down from the root bound, one target at a time, and stops at the optimum
    targets = down.stats["round_targets"]
    assert targets[0] == root_upper_bound(inst)
    assert targets == list(range(targets[0], targets[0] - len(targets), -1))
    assert down.stats["target_proved_infeasible"] == down.exact.upper_bound + 1
    assert targets[-1] in (down.exact.upper_bound, down.exact.upper_bound + 1)


def test_a_stopped_descent_keeps_the_bound_it_proved(monkeypatch: pytest.MonkeyPatch) -> None:
    """Stop the search at its third target: the two targets above were proved unreachable."""
    import grassland.formulations.labelling as lab

    inst = read_instance(INSTANCES / "paper-s1000-n15-i1.json")
    full = solve_labelling(inst, None)
    optimum = full.exact.upper_bound
    real = lab._search
    calls: list[int] = []

    def stop_third(data, target, *args):  # type: ignore[no-untyped-def]
        calls.append(target)
        if len(calls) == 3:
            return lab._Search("time_limit")
        return real(data, target, *args)

    monkeypatch.setattr(lab, "_search", stop_third)
    weak = (np.arange(inst.n, dtype=np.int64), np.ones(inst.n, dtype=np.int64))
    res = solve_labelling(inst, weak)
    st = res.stats
    assert len(calls) == 3 and calls[0] - 2 == calls[2]  # two targets proved, then stopped
    assert calls[2] > optimum  # (the weak start keeps the search from stopping early)
    assert res.exact.status == "time_limit"
    assert st["upper_bound_source"] == "search"
    assert st["lowest_target_proved_infeasible"] == calls[1]
    assert res.exact.upper_bound == calls[1] - 1 >= optimum
    assert evaluate(inst, res.tour, res.sigma).feasible


def test_an_unknown_schedule_is_refused() -> None:
    inst = read_instance(INSTANCES / "small-s500-n5-i1.json")
    with pytest.raises(InputError, match="schedule must be one of"):
        solve_labelling(inst, None, schedule="sideways")


def test_infeasible_incumbent_is_ignored() -> None:
    inst = read_instance(INSTANCES / "small-s500-n6-i2.json")
    bad = (np.arange(inst.n), inst.cap.copy())  # full capacity everywhere breaks the battery
    assert not evaluate(inst, *bad).feasible
    res = solve_labelling(inst, bad)
    assert res.stats["incumbent_rejected"] == 1
    check_certificate(inst, res, brute_force(inst).restored)


def test_threads_give_the_same_proof() -> None:
    inst = read_instance(INSTANCES / "small-s800-n8-i3.json")
    one = solve_labelling(inst, None, threads=1)
    two = solve_labelling(inst, None, threads=2)
    assert one.exact == two.exact
    for key in ("target_proved_infeasible", "labels", "labels_kept"):
        assert one.stats[key] == two.stats[key]


def test_memory_limit_reports_honest_bounds() -> None:
    inst = read_instance(INSTANCES / "small-s1000-n8-i2.json")
    full = solve_labelling(inst, None)
    res = solve_labelling(inst, None, memory_limit_gb=1e-9)
    st = res.stats
    assert res.exact.status == "memory_limit"
    assert st["target_proved_infeasible"] is None
    optimum = full.exact.upper_bound
    assert res.exact.lower_bound <= optimum <= res.exact.upper_bound
    assert evaluate(inst, res.tour, res.sigma).feasible
    lo, up = res.exact.lower_bound, res.exact.upper_bound
    assert res.exact.gap == pytest.approx((up - lo) / up)


@pytest.mark.parametrize("name", ["small-s500-n6-i3", "small-s900-n7-i1", "small-s700-n8-i5"])
def test_root_upper_bound_is_an_upper_bound(name: str) -> None:
    inst = read_instance(INSTANCES / f"{name}.json")
    res = solve_labelling(inst, None)
    assert root_upper_bound(inst) >= res.exact.upper_bound


def test_bad_arguments_are_input_errors() -> None:
    from grassland.core.errors import InputError

    inst = generate(500, 4, 1)
    with pytest.raises(InputError):
        solve_labelling(inst, None, threads=0)
    with pytest.raises(InputError):
        solve_labelling(inst, None, time_limit=-1.0)
    with pytest.raises(InputError):
        solve_labelling(generate(500, MAX_AREAS + 1, 1), None)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_held_karp_matches_enumeration(dtype: type) -> None:
    inst = generate(700, 6, 2)
    hk = held_karp_table(np.ascontiguousarray(inst.dist), inst.n, dtype)
    assert hk.size == 2 ** (inst.n - 1) * inst.n  # compact: only (mask, j) with j in mask
    for mask in range(1, 1 << inst.n):
        members = [i for i in range(inst.n) if (mask >> i) & 1]
        for end in members:
            best = min(
                sum(inst.dist[a, b] for a, b in zip((0,) + p, p + (end + 1,), strict=True))
                for perm in itertools.permutations([i for i in members if i != end])
                for p in [tuple(i + 1 for i in perm)]
            )
            value = float(hk[hk_index(mask, end)])
            if dtype is np.float64:
                assert value == pytest.approx(best, rel=1e-12)
            else:  # float32 entries are rounded down: still lower bounds, and close
                assert best * (1 - 1e-5) <= value <= best


def test_load_path_table_is_a_lower_bound_on_every_path() -> None:
    inst = generate(900, 5, 4)
    loads = np.array([0.0, 10.0, 40.0])
    tab = kern.load_path_tables(np.ascontiguousarray(inst.dist), inst.q.copy(), inst.n,
                                inst.mass, loads)
    rest = [0, 2, 3]
    mask = sum(1 << i for i in rest)
    for b, extra in enumerate(loads):
        costs = []
        for perm in itertools.permutations(rest):
            nodes = [0] + [i + 1 for i in perm]
            ahead = inst.q[list(perm)][::-1].cumsum()[::-1]
            legs = [inst.dist[nodes[t], nodes[t + 1]] for t in range(len(perm))]
            costs.append(sum(d * (inst.mass + extra + a) ** 1.5 for d, a in zip(legs, ahead,
                                                                               strict=True)))
        assert tab[b, mask] == pytest.approx(min(costs), rel=1e-12)


def test_exact_allocation_never_beats_the_certified_optimum() -> None:
    inst = read_instance(INSTANCES / "small-s600-n8-i4.json")
    res = solve_labelling(inst, None)
    rng = np.random.default_rng(0)
    for _ in range(20):
        alloc = exact_allocation(inst, rng.permutation(inst.n))
        assert alloc.restored <= res.exact.upper_bound


def test_tables_that_cannot_be_built_in_time_stop_with_the_relaxation_bound() -> None:
    """No deadline check runs while the tables are built: a limit shorter than their estimated
    build time stops at once, with the plan and the relaxation bound (not killed without one)."""
    from grassland.formulations.labelling import table_seconds

    inst = read_instance(INSTANCES / "paper-s800-n15-i2.json")
    full = solve_labelling(inst, None)
    assert table_seconds(inst.n) > 1e-6
    res = solve_labelling(inst, None, time_limit=1e-6)
    st = res.stats
    assert res.exact.status == "time_limit"
    assert st["labels"] == 0 and st["rounds"] == 0 and "tables_skipped" in st
    assert st["upper_bound_source"] == "relaxation"
    assert res.exact.lower_bound <= full.exact.upper_bound <= res.exact.upper_bound
    assert evaluate(inst, res.tour, res.sigma).feasible
    assert table_seconds(25, 2) > 60 and table_seconds(20) < 10  # the calibration, roughly


def test_arrival_bounds_are_the_shortest_paths_through_j_areas() -> None:
    inst = generate(800, 6, 3)
    hk = held_karp_table(np.ascontiguousarray(inst.dist), inst.n)
    arrive = kern.arrival_bounds(hk, inst.n)
    assert arrive.shape == (inst.n + 1, inst.n)
    assert np.all(arrive[0] == 0.0)
    for j in range(1, inst.n + 1):
        for end in range(inst.n):
            best = min(
                sum(inst.dist[a, b] for a, b in zip((0,) + p[:-1], p, strict=True))
                for p in itertools.permutations(range(1, inst.n + 1), j)
                if p[-1] == end + 1
            )
            assert arrive[j, end] == pytest.approx(best, rel=1e-12)
    assert np.allclose(arrive[1], inst.dist[0, 1:])
    assert np.all(np.diff(arrive[1:], axis=0) >= 0)  # through more areas: never shorter


def _position_case(seed: int):  # type: ignore[no-untyped-def]
    """Random data of :func:`kern.extras_position_bound`: r areas, a step slope, arrivals."""
    rng = np.random.default_rng(seed)
    r = int(rng.integers(1, 6))
    room = rng.integers(0, 4, size=r).astype(np.int64)
    if room.sum() == 0:
        room[0] = 1
    need = int(rng.integers(1, room.sum() + 1))
    r_u = rng.uniform(1.0, 3.0, size=r)
    r_q = rng.uniform(0.1, 2.0, size=r)
    end = np.sort(rng.uniform(0.5, 5.0, size=r))  # radial distances, in radial order
    sz = rng.uniform(0.5, 2.0, size=r)
    acc = np.cumsum(np.diff(np.concatenate(([0.0], end))) * sz)
    tail = float(rng.uniform(0.2, 1.0))
    arrive = np.full((r + 1, r), np.inf)
    arrive[0] = 0.0
    arrive[1] = end
    for j in range(2, r + 1):  # arrivals grow with the rank
        arrive[j] = arrive[j - 1] + rng.uniform(0.0, 2.0, size=r)
    return need, room, r_u, r_q, end, acc, sz, tail, arrive


def _position_scratch(r: int) -> tuple[np.ndarray, ...]:
    k = kern.POSITION_MAX_AREAS
    return (np.empty(r, np.int64), np.empty((k, k)), np.empty(1 << k), np.empty(k * k + 2))


def _integral(x: float, end: np.ndarray, acc: np.ndarray, sz: np.ndarray, tail: float) -> float:
    if x > end[-1]:
        return float(acc[-1] + (x - end[-1]) * tail)
    j = int(np.searchsorted(end, x))
    return float(acc[j] - (end[j] - x) * sz[j])


@pytest.mark.parametrize("seed", range(40))
def test_extras_position_bound_lies_between_the_plain_fill_and_the_ranked_minimum(
    seed: int,
) -> None:
    need, room, r_u, r_q, end, acc, sz, tail, arrive = _position_case(seed)
    r = len(room)
    price = r_u + r_q * acc
    bound = kern.extras_position_bound(
        need, price, room, r_u, r_q, np.arange(r), end, arrive, end, acc, sz, r, tail, r,
        *_position_scratch(r))
    plain = kern.extras_bound(need, price, room, r, np.empty(r), np.empty(r, np.int64))
    assert plain <= bound * (1 + 1e-12)
    # brute force: amounts per area, and every visiting order of the areas that get some
    ranked = np.inf
    for amounts in itertools.product(*(range(c + 1) for c in room)):
        if sum(amounts) != need:
            continue
        used = [i for i, x in enumerate(amounts) if x > 0]
        for order in itertools.permutations(used):
            cost = sum(amounts[i] * (r_u[i] + r_q[i] * _integral(arrive[j + 1, i], end, acc, sz,
                                                                   tail))
                       for j, i in enumerate(order))
            ranked = min(ranked, cost)
    assert bound <= ranked * (1 + 1e-12)


def test_extras_position_bound_sees_that_the_near_areas_cannot_all_come_first() -> None:
    # two equal areas at the same radial distance 1: the second one visited arrives at 3
    ones = np.ones(2)
    room = np.array([2, 2], dtype=np.int64)
    arrive = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 3.0]])
    bound = kern.extras_position_bound(
        4, ones + ones, room, ones, ones, np.arange(2), ones, arrive, ones, ones, ones, 2, 1.0, 2,
        *_position_scratch(2))
    assert bound == pytest.approx(2 * 2.0 + 2 * 4.0)  # the plain fill says 8


def suffix_label(
    inst: Instance, order: tuple[int, ...], sig: tuple[int, ...]
) -> tuple[int, float, float]:
    """``(U, L, E)`` of the suffix ``order`` (areas in tour order, then the base), as the search
    builds it: each leg carries the seeds of the areas after it."""
    nodes = [a + 1 for a in order] + [0]
    load = energy = 0.0
    for pos in range(len(order) - 1, -1, -1):
        a = order[pos]
        energy += inst.k * inst.dist[nodes[pos], nodes[pos + 1]] * (inst.mass + load) ** 1.5
        load += inst.q[a] * sig[pos]
        energy += inst.unit_energy[a] * sig[pos]
    return sum(sig), load, energy


def sigmas_of(inst: Instance, order: tuple[int, ...]) -> list[tuple[int, ...]]:
    return list(itertools.product(*[range(1, int(inst.cap[a]) + 1) for a in order]))


@pytest.mark.parametrize("side, battery", [(300, 3e6), (600, 5e6), (1000, 8e6)])
def test_load_dominance_keeps_every_completion(side: float, battery: float) -> None:
    """The load-dominance rule of the search: whenever it says a heavier label ``A`` dominates
    ``B`` of a bucket ``(S, f)`` for a target ``T``, every completion (each order of the remaining
    areas, each sigma) that takes ``B`` to ``T`` within the battery takes ``A`` there with no more
    energy (the evaluator's). Every pair of labels of the 2- and 3-area suffixes of a 5-area
    instance, every target."""
    rng = np.random.default_rng(side)
    areas = tuple(
        Area(i + 1, float(rng.uniform(0, side)), float(rng.uniform(0, side)),
             float(rng.uniform(0.3, 0.8)), 3)
        for i in range(5)
    )
    inst = Instance(f"dom-{side}", (0.0, 0.0), battery, areas)
    n, limit = inst.n, inst.energy_limit
    fired = witnessed = 0
    for size in (2, 3):
        for suffix_set in itertools.combinations(range(n), size):
            rest = [a for a in range(n) if a not in suffix_set]
            r = len(rest)
            u_rest, u_min = float(inst.unit_energy[rest].sum()), float(inst.unit_energy[rest].min())
            comps = [(co, cs) for co in itertools.permutations(rest) for cs in sigmas_of(inst, co)]
            comp_units = np.array([sum(cs) for _co, cs in comps])
            for f in suffix_set:
                labels = [(o, s) for o in itertools.permutations(suffix_set) if o[0] == f
                          for s in sigmas_of(inst, o)]  # fmt: skip
                vals = [suffix_label(inst, o, s) for o, s in labels]
                # plan energies, completions by labels: the evaluator's own numbers
                plan_e = np.empty((len(comps), len(labels)))
                for j, (o, s) in enumerate(labels):
                    for co in itertools.permutations(rest):
                        rows = [i for i, (c, _cs) in enumerate(comps) if c == co]
                        sig = np.array([comps[i][1] + s for i in rows])
                        plan_e[rows, j] = energy_batch(inst, np.array(co + o), sig)
                # the labels are the search's: a whole plan is its suffix plus the first leg
                co, cs = comps[0]
                u0, l0, e0 = suffix_label(inst, co + labels[0][0], cs + labels[0][1])
                first = inst.k * inst.dist[0, co[0] + 1] * (inst.mass + l0) ** 1.5
                assert plan_e[0, 0] == pytest.approx(e0 + first, rel=1e-12)
                for target in range(n, int(inst.cap.sum()) + 1):
                    for ia, (ua, la, ea) in enumerate(vals):
                        for ib, (ub, lb, eb) in enumerate(vals):
                            if ia == ib or la <= lb or max(ua, ub) > target - r:
                                continue  # the search keeps at most target - |R| units
                            room = kern.flight_room(eb, ub, target, r, u_rest, u_min, limit)
                            if not kern.load_dominates(ua, la, ea, ub, lb, eb, inst.mass, room):
                                continue
                            fired += 1
                            ok_b = (plan_e[:, ib] <= limit) & (comp_units + ub >= target)
                            witnessed += int(ok_b.any())
                            assert (plan_e[ok_b, ia] <= plan_e[ok_b, ib] * (1 + 1e-12)).all()
                            assert ua >= ub
    assert fired > 1000 and witnessed > 100  # the rule is not vacuous here


def test_load_dominance_is_off_when_the_seed_capacity_can_bind() -> None:
    from grassland.formulations.labelling import _data

    free = tiny(11, 4, 3, 3.0e6)
    capped = tiny(11, 4, 3, 3.0e6, seed_capacity=12.0)
    ample = tiny(11, 4, 3, 3.0e6, seed_capacity=1e6)
    assert _data(free).load_dominance and _data(ample).load_dominance
    assert not _data(capped).load_dominance


@pytest.mark.parametrize("name", ["small-s900-n7-i1", "paper-s800-n15-i2"])
def test_load_dominance_proves_the_same_optimum_with_fewer_labels(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from grassland.formulations import labelling

    inst = read_instance(INSTANCES / f"{name}.json")
    on = solve_labelling(inst, None)
    monkeypatch.setattr(labelling, "LOAD_DOMINANCE", False)
    off = solve_labelling(inst, None)
    assert on.exact.status == off.exact.status == "optimal"
    assert on.exact.upper_bound == off.exact.upper_bound
    assert on.stats["labels_kept"] <= off.stats["labels_kept"]
    if inst.n >= 15:
        assert on.stats["labels_kept"] < off.stats["labels_kept"]


def test_expand_with_its_old_signature_gives_the_stage_of_expand_stage() -> None:
    """``kern.expand`` (23 arguments, the kernel's signature before its parameters were grouped
    into ``kern.Model``) is a wrapper of ``kern.expand_stage``: the same first stage, bucket
    offsets, labels and count created, for a target the stage does not cut to nothing."""
    from grassland.formulations.labelling import _data, _stage0

    inst = read_instance(INSTANCES / "small-s900-n7-i1.json")
    data = _data(inst)
    n = data.n
    prev = _stage0(n)
    pos = np.full(1 << n, -1, dtype=np.int64)
    pos[0] = 0
    masks = np.array([1 << g for g in range(n)], dtype=np.int64)
    target = n + 2
    new = kern.expand_stage(masks, (pos, prev["off"], prev["U"], prev["L"], prev["E"]),
                            data.model, target)  # fmt: skip
    old = kern.expand(masks, pos, prev["off"], prev["U"], prev["L"], prev["E"], data.q, data.u,
                      data.cap, data.dist, data.order_d0, data.hk, data.tab, data.tab_loads,
                      data.arrive, data.mass, data.k, data.limit, data.prune_limit,
                      data.seed_cap, target, data.n, data.load_dominance)  # fmt: skip
    assert new[6] == old[6] > 0
    for a, b in zip(new[:6], old[:6], strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
