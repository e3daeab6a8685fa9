"""The one evaluator: energy, restored total and feasibility of a plan (docs/model.md).

A plan is a ``tour`` (area indices in visiting order, the base implied at both ends) and
``sigma`` (``sigma[p]`` unit circles sown at ``tour[p]``). The UAV leaves the base carrying all the
seeds of the plan, drops ``q_i sigma_i`` at each area and flies the last leg home empty, so

    E = sum_p sigma_p (eta q_p + e_ap) + k sum_legs d_leg (M + load_leg) ** 1.5.

:func:`evaluate` is the plain, obviously right version; :func:`energy_batch` scores many plans in
one vectorised call and is tested to agree with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grassland.core.instance import Instance


@dataclass(frozen=True)
class Evaluation:
    """Energy breakdown and feasibility of one plan."""

    restored: int
    seeding: float
    photo: float
    flight: float
    total: float
    loads: tuple[float, ...]  # seed weight on board on each leg; the last leg (home) carries 0
    legs: tuple[float, ...]  # length of each leg, base -> tour[0] first
    feasible: bool
    violations: tuple[str, ...]

    def energy_dict(self) -> dict[str, float]:
        """The energy parts by name, in the order solution files list them."""
        return {part: getattr(self, part) for part in ("seeding", "photo", "flight", "total")}


Plan = Sequence[int] | Sequence[float] | np.ndarray


def _structure_violations(inst: Instance, tour: Sequence[int], sigma: Plan) -> list[str]:
    out: list[str] = []
    if len(tour) != len(sigma):
        out.append(f"tour has {len(tour)} areas but sigma has {len(sigma)} values")
    seen: set[int] = set()
    for a in tour:
        if not 0 <= a < inst.n:
            out.append(f"tour names an unknown area index {a}")
        elif a in seen:
            out.append(f"tour visits area id {inst.ids[a]} twice")
        seen.add(a)
    missing = [int(inst.ids[a]) for a in range(inst.n) if a not in seen]
    if missing:
        out.append(f"tour misses area id(s) {missing}")
    return out


def evaluate(inst: Instance, tour: Plan, sigma: Plan) -> Evaluation:
    """Score one plan, the plain way (loops over legs, no vectorisation).

    Parameters
    ----------
    inst
        The instance.
    tour
        Area indices ``0 .. n-1`` in visiting order.
    sigma
        Unit circles per visited area, aligned with ``tour``.

    Returns
    -------
    Evaluation
        ``feasible`` is true only if the tour visits every restorable area once, every
        ``1 <= sigma <= c`` is an integer, the seeds fit ``seed_capacity`` and the total energy
        is within ``E_max (1 + 1e-9)``.
    """
    tour_list = [int(a) for a in tour]
    violations = _structure_violations(inst, tour_list, sigma)
    if violations:  # cannot score a plan that is not a plan
        nan = float("nan")
        return Evaluation(0, nan, nan, nan, nan, (), (), False, tuple(violations))
    sig: list[int] = []
    for a, s in zip(tour_list, sigma, strict=True):
        if float(s) != int(s):
            violations.append(f"sigma of area id {inst.ids[a]} is not an integer ({s})")
        s_int = int(s)
        if not 1 <= s_int <= inst.cap[a]:
            violations.append(
                f"sigma of area id {inst.ids[a]} is {s_int}, outside [1, {int(inst.cap[a])}]"
            )
        sig.append(s_int)
    eta, e_ap = inst.seeding.eta, inst.seeding.photo_energy
    seeding = sum(eta * inst.q[a] * s for a, s in zip(tour_list, sig, strict=True))
    photo = sum(e_ap * s for s in sig)
    on_board = sum(inst.q[a] * s for a, s in zip(tour_list, sig, strict=True))
    if on_board > inst.seed_limit:
        violations.append(f"seed load {on_board:.6g} exceeds seed capacity {inst.seed_capacity:g}")
    nodes = [0] + [a + 1 for a in tour_list] + [0]
    loads: list[float] = []
    legs: list[float] = []
    flight = 0.0
    load = on_board
    for leg in range(len(nodes) - 1):
        d = float(inst.dist[nodes[leg], nodes[leg + 1]])
        if leg == len(nodes) - 2:
            load = 0.0  # home leg: every seed has been sown
        loads.append(load)
        legs.append(d)
        flight += inst.k * d * (inst.mass + load) ** 1.5
        if leg < len(tour_list):
            load -= inst.q[tour_list[leg]] * sig[leg]
    total = seeding + photo + flight
    if total > inst.energy_limit:
        violations.append(f"energy {total:.10g} exceeds battery {inst.battery_capacity:.10g}")
    return Evaluation(
        restored=sum(sig),
        seeding=float(seeding),
        photo=float(photo),
        flight=float(flight),
        total=float(total),
        loads=tuple(float(x) for x in loads),
        legs=tuple(legs),
        feasible=not violations,
        violations=tuple(violations),
    )


def tour_legs(inst: Instance, tour: np.ndarray) -> np.ndarray:
    """Leg lengths of ``tour`` (shape ``(n + 1,)``): base -> tour[0], ..., tour[-1] -> base."""
    nodes = np.concatenate(([0], np.asarray(tour, dtype=np.int64) + 1, [0]))
    return inst.dist[nodes[:-1], nodes[1:]]


def energy_batch(inst: Instance, tours: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """Total energy of many plans at once.

    Parameters
    ----------
    tours
        Shape ``(B, n)`` area indices, or ``(n,)`` for one tour shared by every row of ``sigmas``.
    sigmas
        Shape ``(B, n)``, aligned with the tours.

    Returns
    -------
    numpy.ndarray
        Shape ``(B,)``. The caller checks structure (permutation, bounds); this is the hot path.
    """
    sigmas = np.atleast_2d(np.asarray(sigmas, dtype=float))
    tours = np.asarray(tours, dtype=np.int64)
    if tours.ndim == 1:
        tours = np.broadcast_to(tours, sigmas.shape)
    w = inst.q[tours] * sigmas
    # load carried into position t = seeds of positions t..n-1 (a reversed cumulative sum)
    loads = np.cumsum(w[:, ::-1], axis=1)[:, ::-1]
    nodes = tours + 1
    d = np.empty(tours.shape, dtype=float)
    d[:, 0] = inst.dist[0, nodes[:, 0]]
    d[:, 1:] = inst.dist[nodes[:, :-1], nodes[:, 1:]]
    d_home = inst.dist[nodes[:, -1], 0]
    flight = inst.k * ((d * (inst.mass + loads) ** 1.5).sum(axis=1) + d_home * inst.mass**1.5)
    work = (inst.unit_energy[tours] * sigmas).sum(axis=1)
    return work + flight


def seed_load_batch(inst: Instance, tours: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """Seed weight on board at take-off for many plans (compare with ``seed_capacity``)."""
    sigmas = np.atleast_2d(np.asarray(sigmas, dtype=float))
    tours = np.asarray(tours, dtype=np.int64)
    if tours.ndim == 1:
        tours = np.broadcast_to(tours, sigmas.shape)
    return (inst.q[tours] * sigmas).sum(axis=1)


def feasible_batch(inst: Instance, tours: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """Energy (and seed-capacity) feasibility of many structurally valid plans."""
    ok = energy_batch(inst, tours, sigmas) <= inst.energy_limit
    if inst.seed_capacity is not None:
        ok &= seed_load_batch(inst, tours, sigmas) <= inst.seed_limit
    return ok
