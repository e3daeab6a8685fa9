"""UAV profiles for field planning: SI constants of one aircraft, validated, frozen.

A :class:`UAVProfile` holds the physical numbers of one seeding UAV in SI units (kg, m, s, J). The
core model (energy, evaluator, solvers) is unit-free; :func:`core_constants` turns a profile into
the constants of a normal core :class:`~grassland.Instance`, so the one evaluator scores every trip
in joules (see ``docs/field.md`` for the derivation).

Two profiles ship:

- ``agras-t40`` (the default): a DJI Agras T40-class octocopter spreading seed. Every number names
  its source in :attr:`UAVProfile.sources`: the DJI AGRAS T40 specification page where the sheet
  gives it, and "engineering estimate" where it does not.
- ``paper``: the paper's constants (section 5.1.3) in the paper's uniform units, kept so a field
  plan can be compared with the benchmark model; its seed loads are tens of times the UAV mass.

A profile file is JSON (``"format": "grassland-uav-profile/1"``); ``"base": NAME`` starts from a
named profile and overrides the fields given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from grassland import InputError

FORMAT = "grassland-uav-profile/1"
DEFAULT_PROFILE = "agras-t40"


@dataclass(frozen=True)
class UAVProfile:
    """One UAV's constants. SI units unless ``units`` says otherwise (the ``paper`` profile).

    Energy model (per trip, SI)::

        E = sum_i sigma_i (seeding_energy_j_per_kg * q_i + photo_energy_j)
          + sum_legs (d_leg / cruise_speed) * P(mass_kg + load_leg) / power_efficiency
        P(m) = sqrt(g^3 / (2 rho A h)) * m^1.5           ideal hover power (momentum theory)
        q_i  = seed_kg_per_circle * (1 + l_i) ** gamma   seed mass per unit circle

    and ``E <= battery_j * (1 - battery_reserve)``, take-off seed mass ``<= hopper_kg``.
    """

    name: str
    description: str
    mass_kg: float  # M: airframe + battery, no seed
    rotor_area_m2: float  # varsigma: disc area of one rotor
    rotors: int  # h
    air_density_kg_m3: float  # rho
    gravity_m_s2: float  # g
    power_efficiency: float  # ideal hover power / electrical power drawn, in (0, 1]
    battery_j: float  # full battery energy
    battery_reserve: float  # share of the battery kept at landing, in [0, 1)
    hopper_kg: float | None  # seed capacity; None = no limit
    cruise_speed_m_s: float  # transit speed between areas (flight time = distance / speed)
    altitude_m: float  # mission altitude above the take-off point
    circle_radius_m: float  # radius of one unit circle (the seeding footprint)
    seed_kg_per_circle: float  # seed mass per unit circle at degradation 0
    gamma: float  # q_i = seed_kg_per_circle * (1 + l_i) ** gamma (paper Eq. 3)
    seeding_energy_j_per_kg: float  # eta: energy per kg of seed sown (paper Eq. 2)
    photo_energy_j: float  # e_ap: energy per unit circle photographed (paper Eq. 6)
    seeding_time_s_per_kg: float  # time spent sowing one kg (for flight time)
    photo_time_s: float  # time per unit circle besides sowing: the hop to it and the photo
    turnaround_s: float = 0.0  # battery swap and hopper refill between two trips
    # "constant": the paper's Eq. 2/6 work energies as given (seeding_energy_j_per_kg,
    # photo_energy_j); "hover": every phase at hover power at the mass flown then (docs/field.md)
    power_model: str = "constant"
    accel_m_s2: float | None = None  # stop-and-go between circles; None: the hop is in photo_time_s
    max_radius_m: float | None = None  # operating limits, checked before planning; None: none
    max_wind_m_s: float | None = None
    max_altitude_m: float | None = None
    servo_channel: int = 9  # autopilot servo output that opens the seed gate
    servo_open_pwm: int = 1900
    servo_closed_pwm: int = 1100
    units: str = "SI"
    sources: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _validate(self)
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))

    # --- derived quantities (SI) --------------------------------------------------------------
    @property
    def k_power(self) -> float:
        """``sqrt(g^3 / (2 rho A h))``: ideal hover power per ``kg^1.5`` (W kg^-1.5)."""
        g = self.gravity_m_s2
        return math.sqrt(g**3 / (2.0 * self.air_density_kg_m3 * self.rotor_area_m2 * self.rotors))

    def power_w(self, mass_kg: float) -> float:
        """Electrical power drawn in hover at total mass ``mass_kg``."""
        return self.k_power * mass_kg**1.5 / self.power_efficiency

    @property
    def usable_energy_j(self) -> float:
        """The battery a plan may use: ``battery_j * (1 - battery_reserve)``."""
        return self.battery_j * (1.0 - self.battery_reserve)

    def hover_time_s(self, mass_kg: float) -> float:
        """Hover time on a full battery at ``mass_kg`` (checked against the spec sheet)."""
        return self.battery_j / self.power_w(mass_kg)

    def hop_time_s(self, d: float) -> float:
        """Time of a hop of ``d`` metres from rest to rest: accelerate at ``accel_m_s2`` to the
        cruise speed (or as far as half the hop allows) and brake again; ``d / v`` without an
        acceleration."""
        v, a = self.cruise_speed_m_s, self.accel_m_s2
        if d <= 0.0:
            return 0.0
        if a is None:
            return d / v
        return d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)

    def seed_kg(self, degradation: float) -> float:
        """Seed mass of one unit circle at degradation ``l``: ``q(l)`` in kg."""
        return self.seed_kg_per_circle * (1.0 + degradation) ** self.gamma

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["sources"] = dict(self.sources)
        return {"format": FORMAT, **d}


# --- validation -------------------------------------------------------------------------------

#: The documented range of every number of a profile (docs/field.md, "Profile files"):
#: ``(low, high, low_included)``; ``high`` is always included. Generous for any real aircraft;
#: what lies beyond is a typing mistake (and would overflow the energy model's powers).
RANGES: dict[str, tuple[float, float, bool]] = {
    "mass_kg": (0.0, 1e5, False),
    "rotor_area_m2": (0.0, 1e3, False),
    "air_density_kg_m3": (0.0, 5.0, False),
    "gravity_m_s2": (0.0, 100.0, False),
    "power_efficiency": (0.0, 1.0, False),
    "battery_j": (0.0, 1e12, False),
    "battery_reserve": (0.0, 1.0, True),  # 1 itself refused: nothing left to fly
    "hopper_kg": (0.0, 1e5, False),
    "cruise_speed_m_s": (0.0, 200.0, False),
    "altitude_m": (0.0, 10_000.0, False),
    "circle_radius_m": (0.1, 1000.0, True),
    "seed_kg_per_circle": (1e-6, 1e4, True),
    "gamma": (0.0, 10.0, True),
    "seeding_energy_j_per_kg": (0.0, 1e12, True),
    "photo_energy_j": (0.0, 1e12, True),
    "seeding_time_s_per_kg": (0.0, 1e6, True),
    "photo_time_s": (0.0, 1e6, True),
    "turnaround_s": (0.0, 1e6, True),
    "accel_m_s2": (0.0, 100.0, False),
    "max_radius_m": (0.0, 1e6, False),
    "max_wind_m_s": (0.0, 200.0, False),
    "max_altitude_m": (0.0, 10_000.0, False),
}
#: Fields that may be ``None`` (no limit, not modelled).
OPTIONAL = frozenset({"hopper_kg", "accel_m_s2", "max_radius_m", "max_wind_m_s", "max_altitude_m"})
POWER_MODELS = ("constant", "hover")
#: Integer fields and their ranges (both ends included).
INTEGER_RANGES: dict[str, tuple[int, int]] = {
    "rotors": (1, 64),
    "servo_channel": (1, 32),
    "servo_open_pwm": (500, 2500),
    "servo_closed_pwm": (500, 2500),
}


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: expected a number, got {value!r}"[:300])
    if not math.isfinite(value):
        raise InputError(f"{where}: must be a finite number, got {value!r}")
    return float(value)


def _in_range(value: Any, name: str, where: str) -> None:
    low, high, closed = RANGES[name]
    x = _number(value, f"{where}: {name}")
    if name == "power_efficiency" and not 0.0 < x <= 1.0:
        raise InputError(f"{where}: power_efficiency must lie in (0, 1], got {value!r}")
    if name == "battery_reserve" and not 0.0 <= x < 1.0:
        raise InputError(f"{where}: battery_reserve must lie in [0, 1), got {value!r}")
    if name == "hopper_kg" and x <= 0:
        raise InputError(f"{where}: hopper_kg must be > 0 or null, got {value!r}")
    if not ((x >= low) if closed else (x > low)):
        raise InputError(
            f"{where}: {name} must be {'>=' if closed else '>'} {low:g}, got {value!r}"
        )
    if x > high:
        raise InputError(f"{where}: {name} must be at most {high:g}, got {value!r}")


def _validate(p: UAVProfile) -> None:
    where = f"UAV profile {p.name!r}"
    if not isinstance(p.name, str) or not p.name:
        raise InputError("UAV profile: name must be a non-empty string")
    if not isinstance(p.description, str):
        raise InputError(f"{where}: description must be a string")
    for name in RANGES:
        if name in OPTIONAL and getattr(p, name) is None:
            continue
        _in_range(getattr(p, name), name, where)
    for name, (low, high) in INTEGER_RANGES.items():
        value = getattr(p, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"{where}: {name} must be a positive integer, got {value!r}"[:300])
        if not low <= value <= high:
            raise InputError(f"{where}: {name} must be an integer in [{low}, {high}], got {value}")
    if p.power_model not in POWER_MODELS:
        raise InputError(
            f"{where}: power_model must be one of {', '.join(POWER_MODELS)}, got {p.power_model!r}"
        )
    if p.power_model == "hover" and (p.seeding_energy_j_per_kg or p.photo_energy_j):
        raise InputError(
            f"{where}: with power_model 'hover' the sowing and photo energies come from the hover "
            "power; set seeding_energy_j_per_kg and photo_energy_j to 0 (or power_model "
            "'constant' to give them)"
        )
    if not isinstance(p.units, str) or not p.units:
        raise InputError(f"{where}: units must be a non-empty string")
    if not isinstance(p.sources, Mapping) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in p.sources.items()
    ):
        raise InputError(f"{where}: sources must map field names to strings")


# --- the shipped profiles ---------------------------------------------------------------------

T40_SHEET = "DJI AGRAS T40 specifications (dji.com/support/product/t40)"


def _agras_t40() -> UAVProfile:
    """A DJI Agras T40-class octocopter with the spreading system (derivation: docs/field.md)."""
    mass = 50.0  # kg with battery (sheet: 38 kg without, 50 kg with)
    diameter = 54 * 0.0254  # 54-inch propellers (sheet)
    battery_j = 30.0 * 52.22 * 3600.0  # 30000 mAh (sheet) at 52.22 V nominal -> 1566.6 Wh
    hopper = 50.0  # kg spreading payload; sheet: 101 kg spreading take-off weight - 50 kg
    radius = 4.0  # m, unit circle = an 8 m seeding footprint
    seed_rate = 15.0 / 10_000.0  # kg per m2 at degradation 0 (15 kg/ha)
    cruise = 7.0  # m/s
    efficiency = 0.37  # calibrated on the sheet's hover times, see docs/field.md
    base = UAVProfile(
        name="agras-t40",
        description="DJI Agras T40-class seeding octocopter (spreading system), SI units",
        mass_kg=mass,
        rotor_area_m2=math.pi * (diameter / 2.0) ** 2,
        rotors=8,
        air_density_kg_m3=1.225,
        gravity_m_s2=9.80665,
        power_efficiency=efficiency,
        battery_j=battery_j,
        battery_reserve=0.2,
        hopper_kg=hopper,
        cruise_speed_m_s=cruise,
        altitude_m=5.0,
        circle_radius_m=radius,
        seed_kg_per_circle=seed_rate * math.pi * radius**2,
        gamma=2.0,
        seeding_energy_j_per_kg=0.0,  # power_model "hover": from the hover power
        photo_energy_j=0.0,
        seeding_time_s_per_kg=2.0,  # a 0.5 kg/s seed gate
        photo_time_s=0.5,  # the photo pause; the hop to the next circle is costed apart
        turnaround_s=180.0,
    )
    # Every phase is charged at hover power at the mass flown at that moment (power_model
    # "hover"), and each hop between two circles is a stop-and-go at ArduCopter's default
    # waypoint acceleration (WPNAV_ACCEL 250 cm/s^2): see docs/field.md, section 2.
    return replace(
        base,
        photo_time_s=0.5,
        power_model="hover",
        accel_m_s2=2.5,
        max_radius_m=2000.0,
        max_wind_m_s=6.0,
        max_altitude_m=30.0,
        sources={
            "mass_kg": f"{T40_SHEET}: total weight 50 kg with battery",
            "rotor_area_m2": f"{T40_SHEET}: 54 in propeller diameter, disc of one rotor",
            "rotors": f"{T40_SHEET}: rotor quantity 8 (four coaxial pairs, entered as 8 discs)",
            "air_density_kg_m3": "ISA sea level; the sheet's hover times are at sea level",
            "gravity_m_s2": "standard gravity",
            "power_efficiency": (
                f"calibrated: ideal hover power / (battery / hover time) at the {T40_SHEET} "
                "hover points 18 min at 50 kg (0.386) and 6 min at 101 kg (0.370); the lower kept"
            ),
            "battery_j": (
                f"{T40_SHEET}: 30000 mAh; 52.22 V nominal of the DB1560 battery (battery "
                "datasheet value, not on the aircraft page) -> 1566.6 Wh"
            ),
            "battery_reserve": "operating choice: land with 20 % of the battery left",
            "hopper_kg": (
                f"{T40_SHEET}: max spreading take-off weight 101 kg minus 50 kg with battery "
                "(51 kg); 50 kg used"
            ),
            "cruise_speed_m_s": f"{T40_SHEET}: spray width stated at flight speed 7 m/s",
            "altitude_m": "engineering choice: 5 m above take-off (sheet sprays at 2.5 m)",
            "circle_radius_m": "engineering estimate: an 8 m spreading footprint per hover point",
            "seed_kg_per_circle": (
                "engineering estimate: 15 kg/ha at degradation 0, so 25-49 kg/ha over the "
                "restorable range 0.3-0.8 with gamma 2; set it from your seed mix"
            ),
            "gamma": "the paper's exponent of Eq. 3, q = (1 + l)^2",
            "seeding_energy_j_per_kg": "0: power_model 'hover' derives it (hover power x time)",
            "photo_energy_j": "0: power_model 'hover' derives it (hover power x time)",
            "seeding_time_s_per_kg": "engineering estimate: a seed gate of 0.5 kg/s",
            "photo_time_s": "engineering estimate: 0.5 s stopped for the photo",
            "power_model": "every phase at hover power at the mass flown then (docs/field.md)",
            "accel_m_s2": (
                "ArduCopter default WPNAV_ACCEL = 250 cm/s^2 (waypoint acceleration); an 8 m "
                "hop from rest to rest takes 2 sqrt(8 / 2.5) = 3.58 s"
            ),
            "max_radius_m": f"{T40_SHEET}: max operating radius 2000 m (as quoted in issue 27)",
            "max_wind_m_s": f"{T40_SHEET}: max wind resistance 6 m/s (as quoted in issue 27)",
            "max_altitude_m": (
                "engineering choice: 30 m above take-off for a spreading mission (the sheet's "
                "service ceiling is above sea level, not above take-off, and is not checked)"
            ),
            "turnaround_s": "engineering estimate: 3 min to swap the battery and refill seed",
        },
    )


def _paper() -> UAVProfile:
    """The paper's constants (section 5.1.3), in the paper's uniform units."""
    return UAVProfile(
        name="paper",
        description="the paper's constants (section 5.1.3) in the paper's uniform units, not SI",
        mass_kg=1.5,
        rotor_area_m2=0.2,
        rotors=6,
        air_density_kg_m3=1.024,
        gravity_m_s2=9.8,
        power_efficiency=1.0,
        battery_j=3.635e7,
        battery_reserve=0.0,
        hopper_kg=None,
        cruise_speed_m_s=1.0,
        altitude_m=10.0,
        circle_radius_m=5.0,
        seed_kg_per_circle=1.0,
        gamma=2.0,
        seeding_energy_j_per_kg=1.0e5,
        photo_energy_j=2.0e4,
        seeding_time_s_per_kg=0.0,
        photo_time_s=0.0,
        units="paper uniform units (energy, weight and distance as in the paper's section 5.1.3)",
        sources={
            "mass_kg": "paper 5.1.3: M = 1.5",
            "rotor_area_m2": "paper 5.1.3: varsigma = 0.2",
            "rotors": "paper 5.1.3: h = 6",
            "air_density_kg_m3": "paper 5.1.3: rho = 1.024",
            "gravity_m_s2": "paper 5.1.3: g = 9.8",
            "power_efficiency": "1: the paper's Eq. 1 has no efficiency",
            "battery_j": "paper 5.1.3: E_max of the 1000 x 1000 scenario, 3.635e7",
            "battery_reserve": "0: the paper spends the whole battery",
            "hopper_kg": "none: the paper sets no seed capacity",
            "cruise_speed_m_s": "1: the paper charges flight energy per unit distance",
            "altitude_m": "not in the paper (fixed altitude H unstated); 10 chosen for the .plan",
            "circle_radius_m": "not in the paper; 5 chosen to turn polygons into circles",
            "seed_kg_per_circle": "paper Eq. 3: q = (1 + l)^gamma, no scale",
            "gamma": "paper 5.1.3: gamma = 2",
            "seeding_energy_j_per_kg": "paper 5.1.3: eta = 1e5",
            "photo_energy_j": "paper 5.1.3: e_ap = 2e4",
            "seeding_time_s_per_kg": "not in the paper: 0",
            "photo_time_s": "not in the paper: 0",
        },
    )


PROFILES: dict[str, UAVProfile] = {p.name: p for p in (_agras_t40(), _paper())}


# --- files ------------------------------------------------------------------------------------

_FIELDS = {f.name for f in fields(UAVProfile)}


def profile_from_dict(data: Any, source: str = "<profile>") -> UAVProfile:
    """Parse a ``grassland-uav-profile/1`` object; errors name ``source`` and the field."""
    if not isinstance(data, Mapping):
        raise InputError(f"{source}: expected a JSON object")
    d = dict(data)
    fmt = d.pop("format", None)
    if fmt != FORMAT:
        raise InputError(f"{source}: format: expected {FORMAT!r}, got {fmt!r}")
    base_name = d.pop("base", None)
    if "battery_wh" in d:  # operators think in Wh
        if "battery_j" in d:
            raise InputError(f"{source}: give battery_j or battery_wh, not both")
        d["battery_j"] = _number(d.pop("battery_wh"), f"{source}: battery_wh") * 3600.0
    unknown = sorted(set(d) - _FIELDS)
    if unknown:
        raise InputError(f"{source}: unknown field {unknown[0]!r}")
    try:
        if base_name is not None:
            if base_name not in PROFILES:
                raise InputError(
                    f"{source}: base: unknown profile {base_name!r}; "
                    f"choose from {', '.join(PROFILES)}"
                )
            base = PROFILES[base_name]
            sources = dict(base.sources)
            for key in d:  # an overridden number no longer has the base's source
                sources.pop(key, None)
            sources.update(d.pop("sources", {}) or {})
            d.setdefault("name", f"{base_name} (from {source})")
            return replace(base, sources=sources, **d)
        missing = sorted(
            f.name
            for f in fields(UAVProfile)
            if f.name not in d and f.default is MISSING and f.default_factory is MISSING
        )
        if missing:
            raise InputError(f"{source}: missing field {missing[0]!r}")
        return UAVProfile(**d)
    except TypeError as exc:  # a field of the wrong kind reaching the dataclass
        raise InputError(f"{source}: {exc}") from None
    except InputError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def load_profile(spec: str | Path | None) -> UAVProfile:
    """A profile by name (``agras-t40``, ``paper``) or from a JSON file path; None: the default."""
    if spec is None:
        return PROFILES[DEFAULT_PROFILE]
    text = str(spec)
    if text in PROFILES:
        return PROFILES[text]
    path = Path(text)
    if not path.suffix and not path.exists():
        raise InputError(
            f"--uav: unknown profile {text!r}; choose from {', '.join(PROFILES)} or a .json file"
        )
    # deferred: this module loads with the command line, grassland.core.io costs 0.14 s
    from grassland.core.io import loads_strict, read_text

    raw = read_text(path)
    data = loads_strict(raw, str(path))
    return profile_from_dict(data, str(path))
