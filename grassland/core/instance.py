"""The problem data: one frozen, validated :class:`Instance` (docs/model.md, docs/formats.md).

Everything derivable is computed once when the instance is built and stored as read-only numpy
arrays. Inside the code, the restorable areas are numbered ``0 .. n-1`` in file order ("area
indices"); the distance matrix uses node 0 for the base and node ``a + 1`` for area index ``a``.
Files and the CLI speak in area *ids* (the ``id`` field of the file).
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from grassland.core.errors import InputError
from grassland.core.io import atomic_write_text, loads_strict, read_text

FORMAT = "grassland-instance/1"

#: Restorable degradation range (paper, section 3.1).
DEGRADATION_MIN = 0.3
DEGRADATION_MAX = 0.8

#: Feasibility tolerance on the battery (docs/model.md).
ENERGY_RTOL = 1e-9

# --- numeric limits (docs/formats.md, "Limits"): every number the code computes with stays finite
#: Areas in one instance (restorable or not): the distance matrix holds (N + 1)^2 doubles and every
#: plan evaluation costs O(N); the time-limit benchmark covers N = 1000.
MAX_AREAS = 2000
#: Capacity c_i of one area (unit circles).
MAX_CAPACITY = 1_000_000
#: Area ids are positive integers up to this value (they travel as 64-bit integers).
MAX_ID = 10**9
#: |x| and |y| of the base and of every area.
MAX_COORDINATE = 1e9
#: battery_capacity (E_max) and seed_capacity (Q).
MAX_ENERGY = 1e18
#: (lowest, highest) of each UAV and seeding constant; the paper's values sit well inside.
#: The four physical UAV constants must be > 0 (``low`` is exclusive for them).
CONSTANT_RANGES: dict[str, tuple[float, float]] = {
    "uav.mass": (0.0, 1e6),
    "uav.gravity": (0.0, 1e6),
    "uav.air_density": (0.0, 1e6),
    "uav.rotor_area": (0.0, 1e6),
    "uav.rotors": (1, 1000),
    "seeding.eta": (0.0, 1e12),
    "seeding.gamma": (0.0, 10.0),
    "seeding.photo_energy": (0.0, 1e12),
}
#: Characters in an instance name.
MAX_NAME_LENGTH = 200
#: The one pattern of an instance name (docs/formats.md): it names files (solutions, references,
#: the run's instance file of an ``exec:`` program), so it is one safe path component: letters,
#: digits, ``.``, ``_`` and ``-``, starting with a letter or a digit (so never ``.``, ``..``, a
#: hidden file or an option), no ``/``, no spaces.
NAME_PATTERN = re.compile(rf"[A-Za-z0-9][A-Za-z0-9._-]{{0,{MAX_NAME_LENGTH - 1}}}")
#: An instance or solution file larger than this is refused before it is read.
MAX_FILE_BYTES = 32 * 2**20
# JSON nesting depth and integer digits: grassland.core.io.MAX_JSON_DEPTH / MAX_INT_DIGITS


@dataclass(frozen=True)
class UAV:
    """Rotary-wing UAV constants of Eq. (1); defaults from the paper, section 5.1.3."""

    mass: float = 1.5  # M = frame + battery weight
    gravity: float = 9.8  # g
    air_density: float = 1.024  # rho
    rotor_area: float = 0.2  # varsigma, area of one spinning blade disc
    rotors: int = 6  # h

    @property
    def k(self) -> float:
        """``sqrt(g^3 / (2 rho varsigma h))`` of Eq. (1)."""
        return math.sqrt(self.gravity**3 / (2.0 * self.air_density * self.rotor_area * self.rotors))


@dataclass(frozen=True)
class Seeding:
    """Seeding and photography constants of Eqs. (2)-(6); defaults from section 5.1.3."""

    eta: float = 1.0e5  # energy per unit seed weight sown (Eq. 2)
    gamma: float = 2.0  # q_i = (1 + l_i) ** gamma (Eq. 3)
    photo_energy: float = 2.0e4  # e_ap, per unit circle (Eq. 6)


@dataclass(frozen=True)
class Area:
    """One degraded area as written in the instance file."""

    id: int
    x: float
    y: float
    degradation: float
    capacity: int

    @property
    def restorable(self) -> bool:
        return DEGRADATION_MIN <= self.degradation <= DEGRADATION_MAX


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Instance:
    """A validated GRP instance. Build with the constructor or :func:`instance_from_dict`.

    Derived, read-only attributes (restorable areas only, in file order):

    ``n``
        number of restorable areas;
    ``ids``
        their ids, shape ``(n,)``;
    ``q``
        seed weight per unit circle, ``(1 + l_i) ** gamma`` (Eq. 3);
    ``unit_energy``
        seeding plus photography energy per unit circle, ``eta q_i + e_ap`` (Eqs. 5-6);
    ``cap``
        capacities ``c_i`` (int);
    ``dist``
        Euclidean distances, shape ``(n + 1, n + 1)``, node 0 the base;
    ``k``
        the power constant of Eq. (1);
    ``skipped``
        ``(id, reason)`` for every area outside the restorable range.
    """

    name: str
    base: tuple[float, float]
    battery_capacity: float
    areas: tuple[Area, ...]
    seed_capacity: float | None = None
    uav: UAV = field(default_factory=UAV)
    seeding: Seeding = field(default_factory=Seeding)
    meta: Mapping[str, Any] = field(default_factory=dict)

    # derived (init=False): filled in __post_init__
    n: int = field(init=False, repr=False, compare=False)
    ids: np.ndarray = field(init=False, repr=False, compare=False)
    q: np.ndarray = field(init=False, repr=False, compare=False)
    unit_energy: np.ndarray = field(init=False, repr=False, compare=False)
    cap: np.ndarray = field(init=False, repr=False, compare=False)
    dist: np.ndarray = field(init=False, repr=False, compare=False)
    k: float = field(init=False, repr=False, compare=False)
    skipped: tuple[tuple[int, str], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _validate(self)
        set_ = object.__setattr__
        set_(self, "areas", tuple(self.areas))
        set_(self, "base", (float(self.base[0]), float(self.base[1])))
        set_(self, "meta", MappingProxyType(dict(self.meta)))
        trip = [a for a in self.areas if a.restorable]
        bounds = f"[{DEGRADATION_MIN}, {DEGRADATION_MAX}]"
        skipped = tuple(
            (a.id, f"degradation {show(a.degradation)} outside {bounds}")
            for a in self.areas
            if not a.restorable
        )
        q = np.array([(1.0 + a.degradation) ** self.seeding.gamma for a in trip], dtype=float)
        xy = np.array([self.base] + [(a.x, a.y) for a in trip], dtype=float).reshape(-1, 2)
        with np.errstate(over="ignore", invalid="ignore"):
            dx = xy[:, None, 0] - xy[None, :, 0]
            sq = dx**2
            del dx
            dy = xy[:, None, 1] - xy[None, :, 1]
            sq += dy**2
            del dy
        if not np.isfinite(sq).all() or not np.isfinite(q).all():
            raise InputError("areas: coordinates or degradations too large to compute with")
        set_(self, "n", len(trip))
        set_(self, "ids", _readonly(np.array([a.id for a in trip], dtype=np.int64)))
        set_(self, "q", _readonly(q))
        set_(self, "unit_energy", _readonly(self.seeding.eta * q + self.seeding.photo_energy))
        set_(self, "cap", _readonly(np.array([a.capacity for a in trip], dtype=np.int64)))
        set_(self, "dist", _readonly(np.sqrt(sq)))
        try:
            k = self.uav.k
        except (ZeroDivisionError, OverflowError):  # constants at the far ends of their ranges
            k = math.inf
        set_(self, "k", k)
        set_(self, "skipped", skipped)
        if not (math.isfinite(self.k) and np.isfinite(self.unit_energy).all()):
            raise InputError("uav/seeding: constants too large to compute with")
        if self.k <= 0:  # positive constants whose product underflows (gravity 1e-164)
            raise InputError("uav: constants too small to compute with (the flight coefficient "
                             "k underflows to 0)")  # fmt: skip
        # the dearest conceivable plan (every area full, every leg the longest, all seeds on
        # board) must have a finite energy, or feasibility would be decided by an overflow
        with np.errstate(over="ignore", invalid="ignore"):
            load = np.float64(self.uav.mass) + np.float64(self.q @ self.cap)
            worst = (
                np.float64(self.k) * np.float64(self.dist.max()) * (self.n + 1) * load**1.5
                + np.float64(self.unit_energy @ self.cap)
            )
        if not np.isfinite(worst):
            raise InputError(
                "instance: its numbers are too large to compute with (the energy of a plan "
                "would overflow)"
            )

    # --- conveniences -------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        return self.uav.mass

    @property
    def energy_limit(self) -> float:
        """The battery with the feasibility tolerance of docs/model.md."""
        return self.battery_capacity * (1.0 + ENERGY_RTOL)

    @property
    def seed_limit(self) -> float:
        """The seed capacity with the feasibility tolerance, ``inf`` when the instance sets none."""
        if self.seed_capacity is None:
            return math.inf
        return self.seed_capacity * (1.0 + ENERGY_RTOL)

    def index_of(self, area_id: int) -> int:
        """Area index of a restorable area id; :class:`InputError` if unknown or skipped."""
        hits = np.flatnonzero(self.ids == area_id)
        if hits.size == 0:
            raise InputError(
                f"area id {area_id} is not a restorable area of instance {self.name!r}"
            )
        return int(hits[0])

    def tour_from_ids(self, tour_ids: list[int]) -> np.ndarray:
        return np.array([self.index_of(int(i)) for i in tour_ids], dtype=np.int64)

    def tour_to_ids(self, tour: np.ndarray) -> list[int]:
        return [int(self.ids[a]) for a in tour]

    def replace(self, **changes: Any) -> Instance:
        """A new validated instance with ``changes`` (``dataclasses.replace``)."""
        return replace(self, **changes)


# --- validation -----------------------------------------------------------------------------


def show(value: Any) -> str:
    """A number as the user wrote it: every digit of a float (``repr``), huge integers shortened."""
    if isinstance(value, float | np.floating):
        return repr(float(value))
    text = str(value)
    return text if len(text) <= 24 else f"{text[:12]}... ({len(text)} digits)"


def _number(
    value: Any,
    where: str,
    low: float | None = None,
    high: float | None = None,
    *,
    integer: bool = False,
    low_open: bool = False,
) -> None:
    """Refuse anything but a finite number (an integer if ``integer``) within ``[low, high]``
    (``(low, high]`` if ``low_open``); the message shows the value with all its digits."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{where}: expected a number, got {type(value).__name__}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an integer beyond the float range
        finite = False
    if not finite:
        if isinstance(value, int | np.integer) and high is not None:
            raise InputError(f"{where}: too large, at most {show(high)}, got {show(value)}")
        raise InputError(f"{where}: must be a finite number, got {show(value)}")
    if high is not None and value > high:
        raise InputError(f"{where}: too large, at most {show(high)}, got {show(value)}")
    if low is not None:
        if low_open and value <= low:
            raise InputError(f"{where}: must be > {show(low)}, got {show(value)}")
        if not low_open and value < low:
            raise InputError(f"{where}: must be >= {show(low)}, got {show(value)}")
    if integer and float(value) != int(value):
        raise InputError(f"{where}: expected an integer, got {show(value)}")


def _finite(value: Any, where: str, *, positive: bool = False, integer: bool = False) -> None:
    """A finite number (kept for callers outside this module)."""
    _number(value, where, 0.0 if positive else None, integer=integer, low_open=positive)


def _constant(value: Any, where: str) -> None:
    low, high = CONSTANT_RANGES[where]
    physical = where.startswith("uav.") and where != "uav.rotors"
    _number(value, where, low, high, integer=where == "uav.rotors", low_open=physical)


def _area_id(value: Any, where: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{where}.id: expected a positive integer, got {value!r}"[:160])
    if not 1 <= value <= MAX_ID:
        raise InputError(
            f"{where}.id: expected a positive integer up to {MAX_ID}, got {show(value)}"
        )


def check_name(name: Any) -> str:
    """``name`` if it is a valid instance name (:data:`NAME_PATTERN`), else :class:`InputError`.

    Every instance built or read passes here; code that makes a file name of a name that comes
    from elsewhere (a store row, a ``.solu`` line) calls it too."""
    if not isinstance(name, str) or not name:
        raise InputError("name: expected a non-empty string")
    if len(name) > MAX_NAME_LENGTH:
        raise InputError(f"name: at most {MAX_NAME_LENGTH} characters, got {len(name)}")
    if NAME_PATTERN.fullmatch(name) is None:
        shown = repr(name) if len(name) <= 60 else repr(name[:57]) + "..."
        raise InputError(
            f"name: {shown} is not a valid instance name (letters, digits, '.', '_' and '-', "
            "starting with a letter or digit; no '/' or spaces)"
        )
    return name



def _validate(inst: Instance) -> None:
    check_name(inst.name)
    if len(inst.base) != 2:
        raise InputError("base: expected x and y")
    _number(inst.base[0], "base.x", -MAX_COORDINATE, MAX_COORDINATE)
    _number(inst.base[1], "base.y", -MAX_COORDINATE, MAX_COORDINATE)
    _number(inst.battery_capacity, "battery_capacity", 0.0, MAX_ENERGY, low_open=True)
    if inst.seed_capacity is not None:
        _number(inst.seed_capacity, "seed_capacity", 0.0, MAX_ENERGY, low_open=True)
    for f in fields(UAV):
        _constant(getattr(inst.uav, f.name), f"uav.{f.name}")
    for f in fields(Seeding):
        _constant(getattr(inst.seeding, f.name), f"seeding.{f.name}")
    if not inst.areas:
        raise InputError("areas: at least one area is required")
    if len(inst.areas) > MAX_AREAS:
        raise InputError(f"areas: at most {MAX_AREAS} areas, got {len(inst.areas)}")
    seen: set[int] = set()
    for pos, a in enumerate(inst.areas):
        _area_id(a.id, f"areas[{pos}]")
        label = f"areas[{pos}] (id {a.id})"
        if a.id in seen:
            raise InputError(f"{label}.id: duplicate id {a.id}")
        seen.add(a.id)
        _area_values(a.x, a.y, a.degradation, a.capacity, label)
    if not any(a.restorable for a in inst.areas):
        raise InputError(
            f"areas: no area has degradation in [{DEGRADATION_MIN}, {DEGRADATION_MAX}]; "
            "there is nothing to restore"
        )


def _area_values(x: Any, y: Any, degradation: Any, capacity: Any, label: str) -> None:
    _number(x, f"{label}.x", -MAX_COORDINATE, MAX_COORDINATE)
    _number(y, f"{label}.y", -MAX_COORDINATE, MAX_COORDINATE)
    _number(degradation, f"{label}.degradation")
    if not 0.0 <= degradation <= 1.0:
        raise InputError(f"{label}.degradation: must lie in [0, 1], got {show(degradation)}")
    _number(capacity, f"{label}.capacity", 1, MAX_CAPACITY, integer=True)


# --- dict / JSON ----------------------------------------------------------------------------

_TOP_KEYS = {
    "format",
    "name",
    "base",
    "battery_capacity",
    "seed_capacity",
    "uav",
    "seeding",
    "areas",
    "meta",
}
_UAV_KEYS = {f.name for f in fields(UAV)}
_SEEDING_KEYS = {f.name for f in fields(Seeding)}
_AREA_KEYS = {"id", "x", "y", "degradation", "capacity"}


def _require(d: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in d:
        raise InputError(f"{where}{key}: missing field")
    return d[key]


def _mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InputError(f"{where}: expected an object, got {type(value).__name__}")
    return value


def _unknown(d: Mapping[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(d) - allowed)
    if extra:
        raise InputError(f"{where}: unknown field {extra[0]!r}")


def instance_from_dict(data: Any) -> Instance:
    """Parse and validate the ``grassland-instance/1`` format (docs/formats.md)."""
    d = _mapping(data, "instance")
    fmt = _require(d, "format", "")
    if fmt != FORMAT:
        raise InputError(f"format: expected {FORMAT!r}, got {fmt!r}"[:200])
    _unknown(d, _TOP_KEYS, "instance")
    name = _require(d, "name", "")
    check_name(name)
    base = _mapping(_require(d, "base", ""), "base")
    _unknown(base, {"x", "y"}, "base")
    bx, by = _require(base, "x", "base."), _require(base, "y", "base.")
    _number(bx, "base.x", -MAX_COORDINATE, MAX_COORDINATE)
    _number(by, "base.y", -MAX_COORDINATE, MAX_COORDINATE)
    battery = _require(d, "battery_capacity", "")
    _number(battery, "battery_capacity", 0.0, MAX_ENERGY, low_open=True)
    seed_capacity = d.get("seed_capacity")
    if seed_capacity is not None:
        _number(seed_capacity, "seed_capacity", 0.0, MAX_ENERGY, low_open=True)
    uav_d = _mapping(d.get("uav", {}), "uav")
    _unknown(uav_d, _UAV_KEYS, "uav")
    for key, value in uav_d.items():
        _constant(value, f"uav.{key}")
    uav = UAV(**{k: (int(v) if k == "rotors" else float(v)) for k, v in uav_d.items()})  # type: ignore[arg-type]
    seeding_d = _mapping(d.get("seeding", {}), "seeding")
    _unknown(seeding_d, _SEEDING_KEYS, "seeding")
    for key, value in seeding_d.items():
        _constant(value, f"seeding.{key}")
    seeding = Seeding(**{k: float(v) for k, v in seeding_d.items()})
    areas_raw = _require(d, "areas", "")
    if not isinstance(areas_raw, list):
        raise InputError(f"areas: expected a list, got {type(areas_raw).__name__}")
    if len(areas_raw) > MAX_AREAS:
        raise InputError(f"areas: at most {MAX_AREAS} areas, got {len(areas_raw)}")
    areas = []
    for pos, a in enumerate(areas_raw):
        a = _mapping(a, f"areas[{pos}]")
        area_id = _require(a, "id", f"areas[{pos}].")
        _area_id(area_id, f"areas[{pos}]")
        where = f"areas[{pos}] (id {area_id})"
        _unknown(a, _AREA_KEYS, where)
        vals = {key: _require(a, key, f"{where}.") for key in ("x", "y", "degradation", "capacity")}
        _area_values(vals["x"], vals["y"], vals["degradation"], vals["capacity"], where)
        areas.append(
            Area(
                id=area_id,
                x=float(vals["x"]),
                y=float(vals["y"]),
                degradation=float(vals["degradation"]),
                capacity=int(vals["capacity"]),
            )
        )
    meta = _mapping(d.get("meta", {}), "meta")
    return Instance(
        name=name,
        base=(float(bx), float(by)),
        battery_capacity=float(battery),
        areas=tuple(areas),
        seed_capacity=None if seed_capacity is None else float(seed_capacity),
        uav=uav,
        seeding=seeding,
        meta=dict(meta),
    )


def instance_to_dict(inst: Instance) -> dict[str, Any]:
    """The ``grassland-instance/1`` dict of ``inst`` (all optional blocks written out)."""
    return {
        "format": FORMAT,
        "name": inst.name,
        "base": {"x": inst.base[0], "y": inst.base[1]},
        "battery_capacity": inst.battery_capacity,
        "seed_capacity": inst.seed_capacity,
        "uav": {f.name: getattr(inst.uav, f.name) for f in fields(UAV)},
        "seeding": {f.name: getattr(inst.seeding, f.name) for f in fields(Seeding)},
        "areas": [
            {"id": a.id, "x": a.x, "y": a.y, "degradation": a.degradation, "capacity": a.capacity}
            for a in inst.areas
        ],
        "meta": dict(inst.meta),
    }


def parse_instance(text: str, source: str = "<string>") -> Instance:
    """Parse instance JSON text; errors are :class:`InputError` naming ``source``."""
    data = loads_strict(text, source)
    try:
        return instance_from_dict(data)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None


def check_regular_file(path: str | Path, what: str = "instance file") -> None:
    """Refuse anything but a regular file (or a symlink to one) with one line, without ever
    blocking: a named pipe (FIFO), a ``<(...)`` process substitution (``/dev/fd/N``), a device
    or a socket is refused, since reading it could wait forever and it can be read only once."""
    p = Path(path)
    try:
        mode = os.stat(p).st_mode  # follows symlinks; never opens, so never blocks
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except PermissionError:
        raise InputError(f"{p}: cannot read (permission denied)") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(mode):
        raise InputError(f"{p}: is a directory, expected a file")
    if not stat.S_ISREG(mode):
        kind = (
            "a named pipe or a <(...) substitution" if stat.S_ISFIFO(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "a device"
        )  # fmt: skip
        raise InputError(
            f"{p}: is {kind}, not a regular file; an {what} must be a regular file "
            "(save it first: cmd > file.json)"
        )


def read_instance(path: str | Path) -> Instance:
    """Read and validate an instance file (a regular file: :func:`check_regular_file`)."""
    check_regular_file(path)
    return parse_instance(read_text(path, MAX_FILE_BYTES), str(path))


def dumps_instance(inst: Instance) -> str:
    return json.dumps(instance_to_dict(inst), indent=2, allow_nan=False) + "\n"


def write_instance(inst: Instance, path: str | Path) -> None:
    """Write ``inst`` atomically."""
    atomic_write_text(path, dumps_instance(inst))
