"""PBIL: the update rule on a fixed elite, the random stream, and the fast kernel against the
plain-Python copy, draw for draw."""

from __future__ import annotations

import numpy as np
import pytest
from grassland.heuristics import kernels
from grassland.heuristics.params import HeuristicParams
from grassland.heuristics.pbil import (
    SplitMix64,
    initial_probabilities,
    pbil_plain,
    pbil_update,
)
from grassland.heuristics.seeding import allocate, stream_seeds

from grassland.core.allocation import plan_energy, tour_data_of
from grassland.core.evaluator import energy_batch, evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES


def test_initial_probabilities_are_uniform_up_to_capacity() -> None:
    p = initial_probabilities(np.array([2, 4]))
    assert p.tolist() == [[0.5, 0.5, 0.0, 0.0], [0.25, 0.25, 0.25, 0.25]]


def test_update_on_a_fixed_elite() -> None:
    prob = initial_probabilities(np.array([2, 4]))
    elite = np.array([[1, 4], [1, 2]])  # area 0 picked 1 twice; area 1 picked 4 once and 2 once
    new = pbil_update(prob, elite, 0.2)
    # (1 - 0.2) * P + 0.2 * frequency
    assert new[0] == pytest.approx([0.8 * 0.5 + 0.2, 0.8 * 0.5, 0, 0])
    assert new[1] == pytest.approx([0.2, 0.2 + 0.1, 0.2, 0.2 + 0.1])
    assert new.sum(axis=1) == pytest.approx([1.0, 1.0])


def test_stream_matches_the_kernel() -> None:
    py = SplitMix64(12345)
    state = np.array([12345], dtype=np.uint64)
    for _ in range(50):
        assert int(kernels.next_u64(state)) == py.next_u64()
    assert kernels.uniform(state) == py.uniform()


def test_kernel_energy_matches_the_evaluator() -> None:
    inst = read_instance(INSTANCES / "paper-s700-n15-i2.json")
    rng = np.random.default_rng(0)
    for _ in range(20):
        tour = rng.permutation(inst.n)
        sigma = rng.integers(1, inst.cap[tour] + 1)
        e, _ = plan_energy(sigma, tour_data_of(inst, tour))
        assert e == pytest.approx(evaluate(inst, tour, sigma).total, rel=1e-12)
        assert e == pytest.approx(energy_batch(inst, tour, sigma[None, :])[0], rel=1e-12)


def _kernel(  # type: ignore[no-untyped-def]
    inst, tour, seed, *, iterations=6, infeasible="boundary", redraws=10, selection="truncation",
    tournament_size=2, prob=None, budget=-1,
):
    out = np.ones(inst.n, dtype=np.int64)
    state = np.array([seed], dtype=np.uint64)
    init = prob is None
    if prob is None:
        prob = np.zeros((inst.n, int(inst.cap.max())))
    td = tour_data_of(inst, tour)._replace(seed_cap=np.inf)
    pbil = kernels.PbilSettings(
        10, iterations, 0.2, 3, kernels.code(kernels.Infeasible, infeasible), redraws,
        kernels.code(kernels.Selection, selection), tournament_size,
    )
    restored, energy, legs = kernels.pbil_tour(td, pbil, False, prob, init, budget, state, out)
    return out, restored, energy, legs


@pytest.mark.parametrize("name", ["small-s500-n6-i1", "small-s1000-n8-i3", "paper-s800-n15-i4"])
def test_kernel_equals_plain_copy(name: str) -> None:
    inst = read_instance(INSTANCES / f"{name}.json")
    rng = np.random.default_rng(7)
    for _ in range(3):
        tour = rng.permutation(inst.n).astype(np.int64)
        seed = int(stream_seeds(rng, 1)[0])
        ref, ref_legs = pbil_plain(
            inst, tour, population=10, iterations=6, learning_rate=0.2, n_elite=3, seed=seed
        )
        out, restored, energy, legs = _kernel(inst, tour, seed)
        assert ref is not None
        assert out.tolist() == ref.tolist()
        assert legs == ref_legs
        assert legs % (inst.n + 1) == 0  # PBIL scores full plans only
        assert restored == ref.sum()
        assert evaluate(inst, tour, out).feasible
        assert energy == pytest.approx(evaluate(inst, tour, out).total, rel=1e-12)


@pytest.mark.parametrize("infeasible", ["boundary", "reject", "drop", "penalty"])
@pytest.mark.parametrize("selection", ["truncation", "tournament"])
def test_every_reading_equals_the_plain_copy(infeasible: str, selection: str) -> None:
    """Each reading of the kernel is the plain-Python copy's, draw for draw, on a tight battery."""
    inst = read_instance(INSTANCES / "paper-s1000-n15-i2.json")
    rng = np.random.default_rng(11)
    for _ in range(2):
        tour = rng.permutation(inst.n).astype(np.int64)
        seed = int(stream_seeds(rng, 1)[0])
        kw = {"infeasible": infeasible, "redraws": 3, "selection": selection}
        ref, ref_legs = pbil_plain(
            inst, tour, population=10, iterations=8, learning_rate=0.2, n_elite=3, seed=seed, **kw
        )
        out, restored, _, legs = _kernel(inst, tour, seed, iterations=8, **kw)
        assert ref is not None
        assert out.tolist() == ref.tolist() and legs == ref_legs
        assert evaluate(inst, tour, out).feasible and restored == out.sum()


def test_carried_model_equals_the_plain_copy_and_is_updated() -> None:
    inst = read_instance(INSTANCES / "paper-s700-n15-i1.json")
    tour = np.random.default_rng(2).permutation(inst.n).astype(np.int64)
    prob_ref = initial_probabilities(inst.cap[tour])
    prob_ker = prob_ref.copy()
    for seed in (5, 6):  # the second tour starts from the model the first one left
        ref, _ = pbil_plain(
            inst, tour, population=10, iterations=5, learning_rate=0.2, n_elite=3, seed=seed,
            infeasible="penalty", prob=prob_ref,
        )
        out, _, _, _ = _kernel(inst, tour, seed, iterations=5, infeasible="penalty", prob=prob_ker)
        assert ref is not None and out.tolist() == ref.tolist()
        assert prob_ker == pytest.approx(prob_ref, abs=1e-12)
    assert not np.allclose(prob_ker, initial_probabilities(inst.cap[tour]))
    assert prob_ker.sum(axis=1) == pytest.approx(np.ones(inst.n))


def test_drop_never_learns_from_an_infeasible_sample() -> None:
    """With ``drop``, a model that meets no feasible sample is left as it was."""
    inst = read_instance(INSTANCES / "paper-s1000-n15-i5.json")
    tour = np.arange(inst.n, dtype=np.int64)
    prob = initial_probabilities(inst.cap[tour])
    prob[:, :] = 0.0
    prob[:, -1] = 1.0  # every sample is sigma = c: far over the battery
    before = prob.copy()
    out, restored, _, legs = _kernel(inst, tour, 3, infeasible="drop", prob=prob)
    assert prob.tolist() == before.tolist()
    assert out.tolist() == [1] * inst.n and restored == inst.n
    assert legs == (1 + 10 * 6) * (inst.n + 1)


def test_budget_stops_the_kernel_with_its_best_so_far() -> None:
    inst = read_instance(INSTANCES / "paper-s600-n15-i3.json")
    tour = np.arange(inst.n, dtype=np.int64)
    full = inst.n + 1
    out, restored, _, legs = _kernel(inst, tour, 9, iterations=1000, infeasible="drop",
                                     budget=25 * full)  # fmt: skip
    assert legs == 25 * full  # the sigma = 1 check and 24 samples
    assert evaluate(inst, tour, out).feasible and restored == out.sum()


@pytest.mark.parametrize("method", ["pbil", "pbilm"])
def test_allocate_is_feasible_in_range_and_seeded(method: str) -> None:
    inst = read_instance(INSTANCES / "paper-s1000-n15-i3.json")
    params = HeuristicParams(iterations=20)
    rng = np.random.default_rng(3)
    for seed in range(10):
        tour = rng.permutation(inst.n)
        a = allocate(inst, tour, method, params, np.random.default_rng(seed))
        b = allocate(inst, tour, method, params, np.random.default_rng(seed))
        assert a.sigma is not None and b.sigma is not None
        assert a.sigma.tolist() == b.sigma.tolist()
        assert ((a.sigma >= 1) & (a.sigma <= inst.cap[tour])).all()
        ev = evaluate(inst, tour, a.sigma)
        assert ev.feasible and ev.restored == a.restored


def test_elite_size_rounds_theta_np() -> None:
    assert HeuristicParams().n_elite == 3  # 0.3 * 10, not ceil(3.0000000000000004)
    assert HeuristicParams(population=4, elite_share=0.1).n_elite == 1
