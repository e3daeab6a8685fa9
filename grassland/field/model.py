"""From a profile and a projected site to normal core instances scored in joules.

The core energy is ``sum sigma (eta q + e_ap) + k sum d (M + load)^1.5`` with ``q = (1 + l)^gamma``
and ``k = sqrt(g^3 / (2 rho varsigma h))``. The field model (SI) is::

    E = sum sigma (eta_SI q_kg + e_ph) + sum (d / v) * K (M_kg + load_kg)^1.5 / efficiency,
    q_kg = q0 (1 + l)^gamma,  K = sqrt(g^3 / (2 rho A h))

Both agree exactly when the core instance uses metres, joules and the mass unit ``q0`` kg (one
unit circle's seed at degradation 0):

- ``mass = M_kg / q0``; loads count in ``q0``, and ``q = (1 + l)^gamma`` is exactly ``q_kg / q0``;
- ``eta = eta_SI * q0``; ``photo_energy = e_ph``; ``seed_capacity = hopper_kg / q0``;
- ``rotor_area = A (v * efficiency)^2 / q0^3``, so the core ``k`` equals
  ``K q0^1.5 / (v * efficiency)``: the speed (energy per metre = power / speed), the efficiency and
  the mass unit all ride in this one effective area, while ``g``, ``rho`` and ``h`` stay physical;
- ``battery_capacity = battery_j (1 - battery_reserve)``.

``tests/field/test_model.py`` checks the core evaluator against the SI formula written out.

Power model ``"hover"`` (the ``agras-t40`` profile): sowing, photo and the stop-and-go hop between
two circles are charged at hover power at the mass flown. The core's per-circle work is a constant,
so the planning charges it at ``P(M + S)``, where ``S`` is a take-off seed cap the core instance
enforces (its ``seed_capacity``): no trip carries more, so that charge is an upper bound of the
work at the actual, falling mass. ``S`` is the most seed a trip could carry if it did nothing but
sow at the base (:func:`seed_cap_kg`), so the cap never removes a plan the battery allows.
:func:`flown_energy` is the energy of the waypoint path itself, every phase at its actual mass,
every hop a stop-and-go, every leg at its ground speed in the wind.

Wind (``--wind SPEED,FROM``): the planning charges every leg at the speed ``v - W^2 / v`` of a
leg flown out and back along the wind (``wind_charge="round-trip"``); :func:`flown_energy` then
costs each leg at its own ground speed and heading, and where a trip does not fit, the plan is
made again charging every leg into a headwind, ``v - W`` (``"worst"``), feasible from any
direction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grassland import UAV, Area, InputError, Instance, Seeding

from .geo import Site
from .profiles import UAVProfile

RESTORABLE = (0.3, 0.8)  # the paper's restorable degradation range, as the core reads it


@dataclass(frozen=True)
class FieldModel:
    """A site with a profile: the core constants and the area bookkeeping of every trip."""

    site: Site
    profile: UAVProfile
    wind_m_s: float = 0.0  # planning wind (worst case over the directions)
    wind_from_deg: float = 0.0  # where it comes from, for the flown energy of each leg
    # how the planning charges the wind: "round-trip" (every leg at the mean speed of a leg flown
    # out into a headwind and back, v - W^2 / v) or "worst" (every leg into a headwind, v - W)
    wind_charge: str = "round-trip"
    battery_margin_j: float = 0.0  # taken off the usable battery by the planning (re-plans)
    router: Any = field(default=None, compare=False)  # no-fly zones: ``route(a, b)`` -> points
    uav: UAV = field(init=False)
    seeding: Seeding = field(init=False)
    battery: float = field(init=False)
    seed_capacity: float | None = field(init=False)
    restorable: tuple[int, ...] = field(init=False)  # indices into site.areas
    skipped: tuple[tuple[int, str], ...] = field(init=False)
    work_power_w: float | None = field(init=False)  # "hover": the planning's work power
    seed_cap_kg: float | None = field(init=False)  # the take-off seed the planning allows

    def __post_init__(self) -> None:
        p = self.profile
        q0 = p.seed_kg_per_circle
        set_ = object.__setattr__
        if not 0.0 <= self.wind_m_s < p.cruise_speed_m_s:
            raise InputError(
                f"--wind: {self.wind_m_s:g} m/s is not below the cruise speed "
                f"{p.cruise_speed_m_s:g} m/s: the UAV cannot make headway"
            )
        v, w = p.cruise_speed_m_s, self.wind_m_s
        speed = v - w if self.wind_charge == "worst" else v - w * w / v
        set_(
            self,
            "uav",
            UAV(
                mass=p.mass_kg / q0,
                gravity=p.gravity_m_s2,
                air_density=p.air_density_kg_m3,
                rotor_area=p.rotor_area_m2 * (speed * p.power_efficiency) ** 2 / q0**3,
                rotors=p.rotors,
            ),
        )
        lo, hi = RESTORABLE
        cap = p.hopper_kg
        if p.power_model == "hover":
            qmax = max(
                (p.seed_kg(a.degradation) for a in self.site.areas if lo <= a.degradation <= hi),
                default=p.seed_kg(hi),
            )
            cap = seed_cap_kg(p, qmax)
            work = p.power_w(p.mass_kg + cap)
            set_(self, "work_power_w", work)
            eta = work * p.seeding_time_s_per_kg
            photo = work * circle_overhead_s(p)
        else:
            set_(self, "work_power_w", None)
            eta, photo = p.seeding_energy_j_per_kg, p.photo_energy_j
        set_(self, "seed_cap_kg", cap)
        set_(self, "seeding", Seeding(eta=eta * q0, gamma=p.gamma, photo_energy=photo))
        set_(self, "battery", p.usable_energy_j - self.battery_margin_j)
        set_(self, "seed_capacity", None if cap is None else cap / q0)
        keep = tuple(
            i for i, a in enumerate(self.site.areas) if lo <= a.degradation <= hi and a.capacity > 0
        )
        out = tuple(
            (a.id, f"degradation {a.degradation:g} outside [{lo}, {hi}]")
            for a in self.site.areas
            if not lo <= a.degradation <= hi and a.capacity > 0
        )
        if not keep:
            raise InputError(
                f"no area has degradation in [{lo}, {hi}] and room for a unit circle: "
                "there is nothing to restore"
            )
        set_(self, "restorable", keep)
        set_(self, "skipped", tuple(self.site.skipped) + out)

    @property
    def wind(self) -> np.ndarray:
        """The wind as an (east, north) vector, m/s."""
        return wind_vector(self.wind_m_s, self.wind_from_deg)

    @property
    def mass_unit_kg(self) -> float:
        """kg per core mass unit (``q0``)."""
        return self.profile.seed_kg_per_circle

    def capacity(self, i: int) -> int:
        return self.site.areas[i].capacity

    # --- the interface of the multi-trip search (grassland.heuristics.multitrip.Sites) ---------
    @property
    def size(self) -> int:
        return len(self.site.areas)

    def centre(self, i: int) -> tuple[float, float]:
        return self.site.areas[i].centre

    def label(self, i: int) -> str:
        a = self.site.areas[i]
        return f"area {a.id}" + ("" if a.name == f"area {a.id}" else f" ({a.name})")

    def full_instance(self) -> Instance:
        """The single-trip problem of the whole site: every area that holds a circle (the core
        lists the ones outside the restorable range as skipped)."""
        members = [i for i, a in enumerate(self.site.areas) if a.capacity > 0]
        return self.instance(members, [self.capacity(i) for i in members], self.site.name)

    def instance(self, members: Sequence[int], caps: Sequence[int], name: str) -> Instance:
        """A core instance of the areas ``members`` (site indices) with capacities ``caps``."""
        areas = []
        for i, c in zip(members, caps, strict=True):
            a = self.site.areas[i]
            areas.append(Area(a.id, a.centre[0], a.centre[1], a.degradation, int(c)))
        return Instance(
            name=name,
            base=(0.0, 0.0),
            battery_capacity=self.battery,
            areas=tuple(areas),
            seed_capacity=self.seed_capacity,
            uav=self.uav,
            seeding=self.seeding,
            meta=self.meta(),
        )

    def meta(self) -> dict[str, Any]:
        return {
            "source": "grassland field plan",
            "site": self.site.name,
            "crs": self.site.crs,
            "base_lonlat": list(self.site.base_lonlat),
            "origin_utm": list(self.site.origin),
            "units": "coordinates in metres east/north of the base; energy in joules; "
            f"mass unit {self.mass_unit_kg:.9g} kg (one unit circle's seed at degradation 0)",
            "profile": self.profile.name,
        }

    # --- SI read-outs of a plan ----------------------------------------------------------------
    def kg(self, core_mass: float) -> float:
        return float(core_mass) * self.mass_unit_kg

    def trip_time_s(self, inst: Instance, tour: np.ndarray, sigma: np.ndarray) -> float:
        """Flight time: legs at cruise speed plus, per unit circle, the sowing and photo time."""
        p = self.profile
        nodes = np.concatenate(([0], np.asarray(tour, dtype=np.int64) + 1, [0]))
        legs = float(inst.dist[nodes[:-1], nodes[1:]].sum())
        seed_kg = self.kg(float((inst.q[tour] * sigma).sum()))
        return (
            legs / p.cruise_speed_m_s
            + float(sigma.sum()) * circle_overhead_s(p)
            + (seed_kg * p.seeding_time_s_per_kg)
        )


def circle_overhead_s(p: UAVProfile) -> float:
    """Time per unit circle besides sowing: the photo pause, plus (with an acceleration) the
    stop-and-go hop of one circle spacing ``2 r``."""
    if p.accel_m_s2 is None:
        return p.photo_time_s
    return p.photo_time_s + p.hop_time_s(2.0 * p.circle_radius_m)


def seed_cap_kg(p: UAVProfile, qmax: float) -> float:
    """The take-off seed cap ``S`` of the ``hover`` model: the root of
    ``S = qmax * E / (P(M + S) * t)``, the seed of the most circles a battery ``E`` could sow at
    work power ``P(M + S)`` (``t`` = a circle's sowing, photo and hop time) with no transit at
    all; at most the hopper. Any trip the planner finds under this cap carries no more than ``S``,
    so the cap only makes the work charge an upper bound, never a tighter limit than the battery."""
    t = qmax * p.seeding_time_s_per_kg + circle_overhead_s(p)
    hopper = p.hopper_kg if p.hopper_kg is not None else 1e9

    def excess(cap: float) -> float:
        return qmax * p.usable_energy_j / (p.power_w(p.mass_kg + cap) * t) - cap

    if excess(hopper) >= 0.0:
        return hopper
    lo, hi = 0.0, hopper
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) > 0.0 else (lo, mid)
    return hi


def _power_integral(p: UAVProfile, m0: float, m1: float) -> float:
    """Mean hover power while the mass falls linearly from ``m0`` to ``m1`` (exact for m^1.5)."""
    if abs(m0 - m1) < 1e-12:
        return p.power_w(m0)
    return p.power_w(1.0) * 0.4 * (m0**2.5 - m1**2.5) / (m0 - m1)


def ground_speed(v: float, wind: np.ndarray, heading: np.ndarray) -> float:
    """Ground speed along the unit vector ``heading`` at airspeed ``v`` in the wind vector
    ``wind`` (where it blows to); 0 when the crosswind alone exceeds ``v``."""
    along = float(wind @ heading)
    cross = float(wind[0] * heading[1] - wind[1] * heading[0])
    if cross * cross >= v * v:
        return 0.0
    return max(0.0, along + math.sqrt(v * v - cross * cross))


def wind_vector(speed: float, from_deg: float) -> np.ndarray:
    """The wind as an (east, north) vector in m/s; ``from_deg`` is where it comes from
    (meteorological, clockwise from north)."""
    to = math.radians(from_deg + 180.0)
    return np.array([speed * math.sin(to), speed * math.cos(to)])


@dataclass(frozen=True)
class Flown:
    """The energy and time of a waypoint path, every phase at its actual mass (J, s)."""

    transit_j: float  # legs between the base and the areas, and between areas
    hops_j: float  # stop-and-go hops between the circles of one area
    sowing_j: float
    photo_j: float
    time_s: float

    @property
    def total_j(self) -> float:
        return self.transit_j + self.hops_j + self.sowing_j + self.photo_j

    def as_dict(self) -> dict[str, float]:
        return {
            "transit": self.transit_j,
            "hops": self.hops_j,
            "sowing": self.sowing_j,
            "photo": self.photo_j,
            "total": self.total_j,
        }


def flown_energy(
    p: UAVProfile,
    stops: Sequence[tuple[np.ndarray, float]],
    wind: np.ndarray | None = None,
    router: Any = None,
) -> Flown:
    """Energy of a trip's waypoint path: ``stops`` are (circles in flying order (n, 2) metres,
    seed kg per circle), flown from the base at (0, 0) and back. Every move is from rest to rest
    (the copter stops over each circle) at hover power (cruise costed at hover power, an upper
    estimate): ``d / g + g / a`` seconds, or ``2 sqrt(d / a)`` when too short to reach the ground
    speed ``g`` along it; a move routed around no-fly zones (``router.route``) flies through its
    corner points, ``sum d_i / g_i + v / a``. Sowing at the falling mass; photo at the mass after.
    With the ``constant`` power model the sowing and photo are the profile's constants."""
    w = np.zeros(2) if wind is None else np.asarray(wind, dtype=float)
    load = sum(len(c) * q for c, q in stops)
    transit = hops = sowing = photo = time_s = 0.0
    here = np.zeros(2)
    hover = p.power_model == "hover"

    def move(to: np.ndarray, mass: float) -> tuple[float, float]:
        """From rest at ``here`` to rest at ``to``: straight, or through the points of a route
        around the no-fly zones (flown through without stopping)."""
        via = [] if router is None else router.route(here, to)
        pts = [here, *via, to]
        t = 0.0
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            d = float(np.hypot(*(b - a)))
            if d == 0.0:
                continue
            g = ground_speed(p.cruise_speed_m_s, w, (b - a) / d)
            if g <= 0.0:
                return math.inf, math.inf
            if p.accel_m_s2 is None:
                t += d / g
            elif len(pts) == 2:  # stop-and-go, at most at the ground speed
                acc = p.accel_m_s2
                t += d / g + g / acc if d >= g * g / acc else 2.0 * math.sqrt(d / acc)
            else:
                t += d / g
        if p.accel_m_s2 is not None and len(pts) > 2:
            t += p.cruise_speed_m_s / p.accel_m_s2  # speeding up and braking at the two ends
        return p.power_w(mass) * t, t

    for circles, q in stops:
        for k, c in enumerate(np.asarray(circles, dtype=float)):
            e, t = move(c, p.mass_kg + load)
            if k > 0:
                hops += e
            else:
                transit += e
            time_s += t
            here = c
            ts = q * p.seeding_time_s_per_kg
            if hover:
                sowing += _power_integral(p, p.mass_kg + load, p.mass_kg + load - q) * ts
                photo += p.power_w(p.mass_kg + load - q) * p.photo_time_s
            else:
                sowing += p.seeding_energy_j_per_kg * q
                photo += p.photo_energy_j
            load = max(0.0, load - q)
            time_s += ts + p.photo_time_s
    e, t = move(np.zeros(2), p.mass_kg + load)
    transit += e
    time_s += t
    return Flown(transit, hops, sowing, photo, time_s)


def flown_totals(
    p: UAVProfile,
    stops: Sequence[tuple[np.ndarray, float]],
    winds: np.ndarray,
    router: Any = None,
) -> np.ndarray:
    """:func:`flown_energy`'s ``total_j`` for each wind vector of ``winds`` (k, 2) at once: the
    path and its routes are built once, then every segment's ground speed is taken for every
    wind as arrays (the tolerable-wind search tries 36 directions per speed; a Python move per
    circle and direction was most of a 200-patch plan's CPU)."""
    winds = np.asarray(winds, dtype=float).reshape(-1, 2)
    load = sum(len(c) * q for c, q in stops)
    fixed = 0.0  # sowing and photo: the wind does not change them
    seg_d: list[float] = []
    seg_u: list[np.ndarray] = []
    seg_power: list[float] = []
    seg_stopgo: list[bool] = []
    routed_extra = 0.0  # speeding up and braking at the two ends of a routed move
    acc = p.accel_m_s2
    hover = p.power_model == "hover"
    here = np.zeros(2)

    def move(to: np.ndarray, mass: float) -> None:
        nonlocal routed_extra
        via = [] if router is None else router.route(here, to)
        pts = [here, *via, to]
        power = p.power_w(mass)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            d = float(np.hypot(*(b - a)))
            if d == 0.0:
                continue
            seg_d.append(d)
            seg_u.append((b - a) / d)
            seg_power.append(power)
            seg_stopgo.append(acc is not None and len(pts) == 2)
        if acc is not None and len(pts) > 2:
            routed_extra += power * p.cruise_speed_m_s / acc

    for circles, q in stops:
        for c in np.asarray(circles, dtype=float):
            move(c, p.mass_kg + load)
            here = c
            ts = q * p.seeding_time_s_per_kg
            if hover:
                fixed += _power_integral(p, p.mass_kg + load, p.mass_kg + load - q) * ts
                fixed += p.power_w(p.mass_kg + load - q) * p.photo_time_s
            else:
                fixed += p.seeding_energy_j_per_kg * q + p.photo_energy_j
            load = max(0.0, load - q)
    move(np.zeros(2), p.mass_kg + load)
    if not seg_d:
        return np.full(len(winds), fixed + routed_extra)
    d = np.asarray(seg_d)
    u = np.asarray(seg_u)
    v = p.cruise_speed_m_s
    along = winds @ u.T  # (k, segments)
    cross = winds[:, :1] * u[:, 1] - winds[:, 1:] * u[:, 0]
    room = v * v - cross * cross
    g = np.where(room > 0.0, along + np.sqrt(np.maximum(room, 0.0)), 0.0)
    bad = (g <= 0.0).any(axis=1)
    g = np.where(g > 0.0, g, 1.0)
    t = d / g
    if acc is not None:
        stopgo = np.asarray(seg_stopgo)
        t = np.where(stopgo & (d >= g * g / acc), t + g / acc, t)
        t = np.where(stopgo & (d < g * g / acc), 2.0 * np.sqrt(d / acc), t)
    total = t @ np.asarray(seg_power) + routed_extra + fixed
    return np.where(bad, math.inf, total)


def si_energy(
    profile: UAVProfile,
    legs_m: Sequence[float],
    loads_kg: Sequence[float],
    sigma: Sequence[int],
    degradations: Sequence[float],
    work_power_w: float | None = None,
) -> float:
    """The SI energy of one trip written out directly (for tests: no core constants involved);
    ``work_power_w``: the planning's work power of a ``hover`` profile (``FieldModel``'s)."""
    if profile.power_model == "hover":  # the planning's charge: work power at M + the seed cap
        if work_power_w is None:
            raise ValueError("power_model 'hover' needs the planning's work power")
        eta = work_power_w * profile.seeding_time_s_per_kg
        photo = work_power_w * circle_overhead_s(profile)
    else:
        eta, photo = profile.seeding_energy_j_per_kg, profile.photo_energy_j
    work = sum(
        s * (eta * profile.seed_kg(lv) + photo) for s, lv in zip(sigma, degradations, strict=True)
    )
    flight = sum(
        d / profile.cruise_speed_m_s * profile.power_w(profile.mass_kg + w)
        for d, w in zip(legs_m, loads_kg, strict=True)
    )
    return float(work + flight)
