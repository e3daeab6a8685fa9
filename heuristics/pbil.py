"""PBIL over the allocation of a fixed tour (paper, section 4.4): the plain-Python copy.

The fast version is :func:`grassland.heuristics.kernels.pbil_tour` (numba). This module is its
specification in plain Python, drawing from the same splitmix64 stream, so the tests can compare
the two draw for draw; it also holds the pure update step :func:`pbil_update` (Eq. 15).

- Probability model (Eq. 14): ``P[t, v]`` is the chance that the area visited ``t``-th gets
  ``sigma = v + 1``; at the start ``P[t, v] = 1 / c_t`` for ``v < c_t`` and 0 beyond.
- Sampling: roulette over each row.
- Infeasible samples (the paper says only that solutions are generated "under constraints"; the
  reading ``infeasible``, docs/heuristics.md): ``boundary`` pulls them towards ``sigma = 1`` by
  ``sigma' = 1 + floor(lam (sigma - 1))`` where ``lam`` is where the chord of the convex energy
  between ``sigma = 1`` and the sample meets the battery (``sigma'`` is feasible and is the
  population member); ``reject`` redraws them (at most ``redraws`` times, then drops them);
  ``drop`` keeps them out of the elite; ``penalty`` ranks them below every feasible member.
- Elite (the reading ``selection``): ``truncation``, the ``round(theta NP)`` best members by
  restored total, then lower energy; ``tournament``, ``round(theta NP)`` tournaments of
  ``tournament_size`` members drawn with replacement.
- Update (Eq. 15): ``P <- (1 - alpha) P + alpha mean_k onehot(x_k)`` over the elite.
"""

from __future__ import annotations

import math

import numpy as np

from grassland.core.evaluator import tour_legs
from grassland.core.instance import Instance

MASK = (1 << 64) - 1


class SplitMix64:
    """The kernels' random stream in plain Python (same outputs for the same seed)."""

    def __init__(self, seed: int) -> None:
        self.state = int(seed) & MASK

    def next_u64(self) -> int:
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    def uniform(self) -> float:
        return float(self.next_u64() >> 11) * (1.0 / 9007199254740992.0)


def initial_probabilities(cap: np.ndarray) -> np.ndarray:
    """Eq. (14) at ``g = 0``: uniform over ``1..c_t`` in each row, zero beyond ``c_t``."""
    cap = np.asarray(cap, dtype=np.int64)
    prob = np.zeros((cap.size, int(cap.max())))
    for t, c in enumerate(cap):
        prob[t, :c] = 1.0 / c
    return prob


def pbil_update(prob: np.ndarray, elite: np.ndarray, learning_rate: float) -> np.ndarray:
    """Eq. (15): ``(1 - alpha) P + alpha`` times the value frequencies of the elite.

    Parameters
    ----------
    prob
        Shape ``(n, c_max)``; row ``t`` is the distribution of ``sigma_t`` over ``1..c_max``.
    elite
        Shape ``(SP, n)``, the superior sub-population (values ``1..c_t``).
    """
    elite = np.atleast_2d(np.asarray(elite, dtype=np.int64))
    freq = np.zeros_like(prob)
    for row in elite:
        freq[np.arange(row.size), row - 1] += 1.0
    return (1.0 - learning_rate) * prob + learning_rate * freq / elite.shape[0]  # type: ignore[no-any-return]


def _energy(sigma: list[int], q: list[float], u: list[float], d: list[float], mass: float,
            k: float) -> tuple[float, float]:
    n = len(q)
    load, e = 0.0, 0.0
    for t in range(n - 1, -1, -1):
        load += q[t] * sigma[t]
        w = mass + load
        e += u[t] * sigma[t] + k * d[t] * w * math.sqrt(w)
    return e + k * d[n] * mass * math.sqrt(mass), load


def _roulette(prob: np.ndarray, cap: list[int], rng: SplitMix64) -> list[int]:
    n = len(cap)
    sample = []
    for t in range(n):
        acc, cum = 0.0, []
        for v in range(cap[t]):
            acc += prob[t, v]
            cum.append(acc)
        r = rng.uniform() * cum[cap[t] - 1]
        v = next((i for i, c in enumerate(cum) if c > r), cap[t] - 1)
        sample.append(v + 1)
    return sample


def pbil_plain(
    inst: Instance,
    tour: np.ndarray,
    *,
    population: int,
    iterations: int,
    learning_rate: float,
    n_elite: int,
    seed: int,
    infeasible: str = "boundary",
    redraws: int = 10,
    selection: str = "truncation",
    tournament_size: int = 2,
    prob: np.ndarray | None = None,
) -> tuple[np.ndarray | None, int]:
    """Plain PBIL (no MRELS) for ``tour``; returns (best sigma or None, legs used).

    Same algorithm, same order of floating-point operations and same random stream as the
    kernel with ``local_search=False`` and stream seed ``seed``. ``prob`` (position order): a
    carried model, updated in place; ``None``: a fresh uniform one (Eq. 14). Work is counted in
    legs, ``n + 1`` per plan energy (docs/heuristics.md).
    """
    tour = np.asarray(tour, dtype=np.int64)
    q = [float(x) for x in inst.q[tour]]
    u = [float(x) for x in inst.unit_energy[tour]]
    cap = [int(x) for x in inst.cap[tour]]
    d = [float(x) for x in tour_legs(inst, tour)]
    mass, k, limit = float(inst.mass), float(inst.k), float(inst.energy_limit)
    seed_cap = inst.seed_limit
    n = len(q)
    full = n + 1
    rng = SplitMix64(seed)
    ones = [1] * n
    e1, load1 = _energy(ones, q, u, d, mass, k)
    if e1 > limit or load1 > seed_cap:
        return None, full
    if prob is None:
        prob = initial_probabilities(np.array(cap))
    best, best_r, best_e, legs = ones, n, e1, full
    for _ in range(iterations):
        members: list[list[int]] = []
        keys: list[float] = []
        feasible: list[bool] = []
        for _m in range(population):
            sample = _roulette(prob, cap, rng)
            e, load = _energy(sample, q, u, d, mass, k)
            legs += full
            ok = e <= limit and load <= seed_cap
            if not ok and infeasible == "boundary":
                lam = 1.0
                if e > limit:
                    lam = (limit - e1) / (e - e1)
                if load > seed_cap:
                    lam = min(lam, (seed_cap - load1) / (load - load1))
                raw = sample
                while True:
                    sample = [1 + int((s - 1) * lam) for s in raw]
                    e, load = _energy(sample, q, u, d, mass, k)
                    legs += full
                    if e <= limit and load <= seed_cap:
                        break
                    lam *= 0.999
                ok = True
            elif not ok and infeasible == "reject":
                for _r in range(redraws):
                    sample = _roulette(prob, cap, rng)
                    e, load = _energy(sample, q, u, d, mass, k)
                    legs += full
                    if e <= limit and load <= seed_cap:
                        ok = True
                        break
            members.append(sample)
            feasible.append(ok)
            if ok:
                restored = sum(sample)
                keys.append(restored + 0.5 * (limit - e) / limit)
                if restored > best_r or (restored == best_r and e < best_e):
                    best, best_r, best_e = sample, restored, e
            else:
                excess = (e - limit) / limit if e > limit else 0.0
                if load > seed_cap:
                    excess += (load - seed_cap) / seed_cap
                keys.append(-excess)
        eligible = [m for m in range(population) if feasible[m] or infeasible == "penalty"]
        if selection == "truncation":
            order = sorted(eligible, key=lambda m: (-keys[m], m))[:n_elite]
        else:
            order = []
            for _e in range(n_elite):
                top = -1
                for _c in range(tournament_size):
                    m = min(int(rng.uniform() * population), population - 1)
                    if top < 0 or keys[m] > keys[top]:
                        top = m
                if top in eligible:
                    order.append(top)
        if order:
            prob[:, :] = pbil_update(
                prob, np.array([members[m] for m in order]), learning_rate
            )
    return np.array(best, dtype=np.int64), legs
