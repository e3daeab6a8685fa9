"""Mission out: each trip's flight path over its unit circles, the GeoJSON route, the summary, and
QGroundControl ``.plan`` files (with a reader that checks the format).

A trip sows ``sigma`` circles at each of its areas. Each area's circles are flown in the
serpentine order of :func:`grassland.field.packing.pack_circles`, and successive trips take the
next circles of that order, so no circle is sown twice. A stop is flown from the end of the
area's slice nearer to where the UAV comes from.

QGroundControl plan (``fileType: "Plan"``, ``version: 1``, ``mission.version: 2``), one per trip,
MAVLink commands (common message set) as ``SimpleItem`` s at the profile's altitude above take-off
(frame 3, ``MAV_FRAME_GLOBAL_RELATIVE_ALT``; frame 2, ``MAV_FRAME_MISSION``, for the others)::

    22  NAV_TAKEOFF           at the base
    178 DO_CHANGE_SPEED       ground speed = the profile's cruise speed (runs as take-off starts)
    183 DO_SET_SERVO          seed gate closed (a known state before the first hop)
    per unit circle:
    16  NAV_WAYPOINT          circle centre, no hold (a delay follows: the copter stops)
    183 DO_SET_SERVO          seed gate closed (runs as this hop starts: ends the previous sowing)
    93  NAV_DELAY             param 1 = the circle's seed kg x seeding_time_s_per_kg, seconds
    183 DO_SET_SERVO          seed gate open (runs as the delay starts: on arrival)
    203 DO_DIGICAM_CONTROL    one photo of the circle (param 5 = 1: shoot)
    16  NAV_WAYPOINT          back over the base
    183 DO_SET_SERVO          seed gate closed
    21  NAV_LAND              at the base

Why this order (ArduPilot semantics, docs/field.md "QGroundControl plan"): ``AP_Mission`` runs the
DO items that follow a NAV item while that NAV item is active, from its start; so a DO placed after
a waypoint fires as the UAV leaves for it, and a DO placed after ``NAV_DELAY`` fires when the UAV
has stopped. ``NAV_DELAY`` keeps its seconds as a float (``Navigation_Delay_Command.seconds``,
counted in milliseconds by ``do_nav_delay``), whereas a waypoint's hold is stored in whole seconds
(``cmd.p1``, uint16) and would drop 0.29 s to 0. A ``NAV_DELAY`` of 0 s or less means "until a UTC
time of day" to ArduPilot, so the delay is never below 1 ms.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from grassland import Evaluation, InputError, Instance, evaluate

from .geo import split_antimeridian
from .model import FieldModel, Flown, flown_energy, flown_totals
from .trips import Trip

PLAN_FORMAT = "grassland-field-plan/1"

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_DELAY = 93
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_SET_SERVO = 183
MAV_CMD_DO_DIGICAM_CONTROL = 203
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FIRMWARE_ARDUPILOT = 3
VEHICLE_TYPE = {4: 2, 6: 13, 8: 14}  # MAV_TYPE quad-, hexa-, octorotor


@dataclass(frozen=True)
class Stop:
    """One area of a trip: its circles (local metres, in flying order) and the model's numbers."""

    area: int  # site index
    sigma: int
    circles: np.ndarray  # (sigma, 2)
    load_kg: float  # seed on board on arrival
    leg_energy_j: float  # flight of the leg into this stop
    work_energy_j: float  # sowing + photography here
    energy_used_j: float  # cumulative on departure


@dataclass(frozen=True)
class TripPlan:
    """A trip re-scored by the core evaluator, with everything the outputs need."""

    number: int
    trip: Trip
    instance: Instance  # the trip's own problem: its areas, remaining circles as capacities
    tour: np.ndarray  # indices into ``instance``
    sigma: np.ndarray
    evaluation: Evaluation
    stops: tuple[Stop, ...]
    flight_time_s: float
    path: np.ndarray  # the waypoint path in local metres, base first and last
    flown: Flown  # the waypoint path's energy at the actual mass, stop-and-go, in the wind
    vias: tuple[tuple[np.ndarray, ...], ...]  # per move (to each circle, then home): route points
    tolerable_wind_m_s: float  # the largest wind from any direction the trip stays feasible in
    uav: int = 1

    @property
    def seed_kg(self) -> float:
        return self.stops[0].load_kg if self.stops else 0.0

    @property
    def path_m(self) -> float:
        return float(np.hypot(*np.diff(self.path, axis=0).T).sum())


def build_trip_plans(model: FieldModel, trips: Sequence[Trip]) -> list[TripPlan]:
    """Instances, evaluations, circle slices and paths of ``trips`` flown in the order given.

    Raises
    ------
    AssertionError
        If a trip fails the evaluator: planners only hand over feasible trips, so this is a bug.
    """
    areas = model.site.areas
    used = {i: 0 for i in range(len(areas))}  # circles already taken per area
    out: list[TripPlan] = []
    for number, trip in enumerate(trips, start=1):
        members = sorted(trip.members)
        caps = [areas[i].capacity - used[i] for i in members]
        inst = model.instance(members, caps, f"{model.site.name}-trip-{number:02d}")
        tour = np.array([members.index(i) for i in trip.members], dtype=np.int64)
        sigma = np.array(trip.sigma, dtype=np.int64)
        ev = evaluate(inst, tour, sigma)
        assert ev.feasible, f"trip {number} fails the evaluator: {ev.violations}"
        stops: list[Stop] = []
        path = [np.zeros(2)]
        spent = 0.0
        for pos, (i, s) in enumerate(zip(trip.members, trip.sigma, strict=True)):
            block = areas[i].circles[used[i] : used[i] + s]
            used[i] += s
            if np.hypot(*(block[-1] - path[-1])) < np.hypot(*(block[0] - path[-1])):
                block = block[::-1]
            path.extend(block)
            load = ev.loads[pos]
            leg = inst.k * ev.legs[pos] * (inst.mass + load) ** 1.5
            work = s * float(inst.unit_energy[tour[pos]])
            spent += leg + work
            stops.append(Stop(i, s, np.asarray(block), model.kg(load), leg, work, spent))
        targets = [*path[1:], np.zeros(2)]
        here = np.zeros(2)
        vias: list[tuple[np.ndarray, ...]] = []
        routed: list[np.ndarray] = [here]
        for t in targets:
            via = () if model.router is None else tuple(model.router.route(here, t))
            vias.append(via)
            routed.extend([*via, t])
            here = t
        path = routed
        flown_stops = [
            (st.circles, model.profile.seed_kg(areas[st.area].degradation)) for st in stops
        ]
        flown = flown_energy(model.profile, flown_stops, model.wind, model.router)
        out.append(
            TripPlan(
                number=number,
                trip=trip,
                instance=inst,
                tour=tour,
                sigma=sigma,
                evaluation=ev,
                stops=tuple(stops),
                flight_time_s=flown.time_s,
                path=np.array(path),
                flown=flown,
                vias=tuple(vias),
                tolerable_wind_m_s=tolerable_wind(model, flown_stops),
            )
        )
    return out


#: Wind directions tried for the worst case (every 10 degrees).
WIND_DIRECTIONS = tuple(range(0, 360, 10))


def tolerable_wind(model: FieldModel, stops: Sequence[tuple[np.ndarray, float]]) -> float:
    """The largest wind speed (m/s, 0.1 m/s steps down) at which the trip's flown energy stays
    within the usable battery from every direction tried, at most the profile's wind limit
    (or the cruise speed); 0 when it does not fit even in calm air."""
    p = model.profile
    top = p.max_wind_m_s if p.max_wind_m_s is not None else p.cruise_speed_m_s

    rad = np.radians(np.asarray(WIND_DIRECTIONS, dtype=float) + 180.0)
    to = np.column_stack([np.sin(rad), np.cos(rad)])  # where each wind blows to, unit vectors

    def fits(w: float) -> bool:
        winds = np.zeros((1, 2)) if w == 0.0 else w * to  # calm air: one direction is all
        return bool((flown_totals(p, stops, winds, model.router) <= p.usable_energy_j).all())

    if not fits(0.0):
        return 0.0
    if fits(top):
        return top
    lo, hi = 0.0, top
    while hi - lo > 0.05:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return math.floor(lo * 10.0) / 10.0


def model_path_m(plan: TripPlan, model: FieldModel) -> float:
    """What the energy model charges for: legs between seeding centres + a circle hop per circle."""
    return float(sum(plan.evaluation.legs)) + float(plan.sigma.sum()) * 2.0 * (
        model.profile.circle_radius_m
    )


# --- QGroundControl plan ------------------------------------------------------------------------


def _item(seq: int, command: int, frame: int, params: Sequence[Any]) -> dict[str, Any]:
    item: dict[str, Any] = {
        "autoContinue": True,
        "command": command,
        "doJumpId": seq,
        "frame": frame,
        "params": list(params),
        "type": "SimpleItem",
    }
    if frame == FRAME_GLOBAL_RELATIVE_ALT:
        item.update(AMSLAltAboveTerrain=None, Altitude=params[6], AltitudeMode=1)
    return item


def sowing_delay_s(seconds: float) -> float:
    """A ``NAV_DELAY`` duration: rounded up to the millisecond ArduPilot counts in, never below
    1 ms (0 or less would be read as a UTC time of day)."""
    return max(0.001, math.ceil(seconds * 1000.0 - 1e-6) / 1000.0)


def qgc_plan(
    plan: TripPlan, model: FieldModel, fence: Mapping[str, Any] | None = None,
    dem: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """The QGroundControl plan of one trip (format in the module docstring). With ``dem``
    (:class:`grassland.field.dem.Dem`) every positioned item stays ``altitude_m`` above the
    ground: ``altitude_m + ground(point) - ground(base)`` above the take-off point, the ground
    read at the item's own rounded position."""
    p = model.profile
    alt = float(p.altitude_m)
    base_lon, base_lat = model.site.base_lonlat
    items: list[dict[str, Any]] = []
    base_ground = None if dem is None else float(dem.ground(base_lon, base_lat)[0])

    def nav(command: int, lonlat: Sequence[float]) -> None:
        lon, lat = round(float(lonlat[0]), 8), round(float(lonlat[1]), 8)
        z = alt
        if dem is not None and base_ground is not None:
            z = round(alt + float(dem.ground(lon, lat)[0]) - base_ground, 3)
        items.append(
            _item(
                len(items) + 1,
                command,
                FRAME_GLOBAL_RELATIVE_ALT,
                [0, 0, 0, None, lat, lon, z],
            )  # fmt: skip
        )

    def do(command: int, params: Sequence[float]) -> None:
        items.append(_item(len(items) + 1, command, FRAME_MISSION, params))

    def gate(pwm: int) -> None:
        do(MAV_CMD_DO_SET_SERVO, [p.servo_channel, pwm, 0, 0, 0, 0, 0])

    def move(k: int, lonlat: Sequence[float]) -> None:
        """Fly move ``k`` (through its route points, if any) to ``lonlat``; the gate-close item
        follows the move's first NAV item, so it fires as the UAV leaves."""
        via = plan.vias[k] if plan.vias else ()
        pts = [*model.site.to_lonlat(np.array(via)), lonlat] if via else [lonlat]
        nav(MAV_CMD_NAV_WAYPOINT, pts[0])
        gate(p.servo_closed_pwm)
        for ll in pts[1:]:
            nav(MAV_CMD_NAV_WAYPOINT, ll)

    nav(MAV_CMD_NAV_TAKEOFF, (base_lon, base_lat))
    # param 1 = 1: ground speed; param 3 = -1: throttle unchanged
    do(MAV_CMD_DO_CHANGE_SPEED, [1, p.cruise_speed_m_s, -1, 0, 0, 0, 0])
    gate(p.servo_closed_pwm)
    k = 0
    for stop in plan.stops:
        lonlat = model.site.to_lonlat(stop.circles)
        area = model.site.areas[stop.area]
        delay = sowing_delay_s(p.seed_kg(area.degradation) * p.seeding_time_s_per_kg)
        for ll in lonlat:
            move(k, ll)
            k += 1
            items.append(_item(len(items) + 1, MAV_CMD_NAV_DELAY, FRAME_MISSION,
                               [delay, -1, -1, -1, 0, 0, 0]))  # fmt: skip
            gate(p.servo_open_pwm)
            do(MAV_CMD_DO_DIGICAM_CONTROL, [0, 0, 0, 0, 1, 0, 0])
    move(k, (base_lon, base_lat))
    nav(MAV_CMD_NAV_LAND, (base_lon, base_lat))
    return {
        "fileType": "Plan",
        "geoFence": dict(fence) if fence else {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": p.cruise_speed_m_s,
            "firmwareType": FIRMWARE_ARDUPILOT,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": p.cruise_speed_m_s,
            "items": items,
            "plannedHomePosition": [round(base_lat, 8), round(base_lon, 8), 0],
            "vehicleType": VEHICLE_TYPE.get(p.rotors, 2),
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def read_qgc_plan(data: Any) -> list[dict[str, Any]]:
    """Check a QGroundControl plan object and return its mission items.

    Checks the documented structure: ``fileType == "Plan"``, integer ``version``, a ``mission``
    with ``version``, ``plannedHomePosition`` [lat, lon, alt] and ``items``, every item a
    ``SimpleItem`` with integer ``command`` and ``frame``, 7 ``params`` (numbers or null) and, for
    positioned commands, latitude/longitude in range.
    """
    if not isinstance(data, Mapping) or data.get("fileType") != "Plan":
        raise InputError("not a QGroundControl plan: fileType must be 'Plan'")
    if not isinstance(data.get("version"), int):
        raise InputError("plan: version must be an integer")
    mission = data.get("mission")
    if not isinstance(mission, Mapping) or not isinstance(mission.get("version"), int):
        raise InputError("plan: mission with an integer version required")
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise InputError("plan: mission.plannedHomePosition must be [lat, lon, alt]")
    items = mission.get("items")
    if not isinstance(items, list) or not items:
        raise InputError("plan: mission.items must be a non-empty list")
    for k, item in enumerate(items):
        where = f"plan: mission.items[{k}]"
        if not isinstance(item, Mapping) or item.get("type") != "SimpleItem":
            raise InputError(f"{where}: expected a SimpleItem")
        if not isinstance(item.get("command"), int) or not isinstance(item.get("frame"), int):
            raise InputError(f"{where}: command and frame must be integers")
        params = item.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise InputError(f"{where}: params must hold 7 values")
        if any(v is not None and not isinstance(v, int | float) for v in params):
            raise InputError(f"{where}: params must be numbers or null")
        if item["frame"] == FRAME_GLOBAL_RELATIVE_ALT:
            lat, lon = params[4], params[5]
            if not (isinstance(lat, int | float) and -90 <= lat <= 90):
                raise InputError(f"{where}: latitude out of range")
            if not (isinstance(lon, int | float) and -180 <= lon <= 180):
                raise InputError(f"{where}: longitude out of range")
    return list(items)


# --- GeoJSON route and summary ------------------------------------------------------------------


def _lonlat_list(model: FieldModel, xy: np.ndarray) -> list[list[float]]:
    return [[round(float(a), 8), round(float(b), 8)] for a, b in model.site.to_lonlat(xy)]


def _line_geojson(model: FieldModel, xy: np.ndarray) -> dict[str, Any]:
    """A path as a GeoJSON LineString, or a MultiLineString cut at the antimeridian."""
    lonlat = model.site.to_lonlat(xy, continuous=True)
    if lonlat.shape[0] < 2 or (np.abs(lonlat[:, 0]) <= 180.0).all():
        return {"type": "LineString", "coordinates": _lonlat_list(model, xy)}
    line = split_antimeridian(shapely.LineString(lonlat))
    data: dict[str, Any] = json.loads(shapely.to_geojson(_rfc7946(line)))
    return data


def _rfc7946(geom: Any) -> Any:
    """Rounded to 1e-8 degrees, then exterior rings counter-clockwise and holes clockwise
    (RFC 7946, section 3.1.6): ``set_precision`` may reverse rings, so orient after it."""
    return shapely.orient_polygons(shapely.set_precision(geom, 1e-8), exterior_cw=False)


def route_geojson(
    model: FieldModel, plans: Sequence[TripPlan], restored: Mapping[int, int]
) -> dict[str, Any]:
    """RFC 7946 GeoJSON: the base, each area, a LineString per trip and a Point per stop."""
    feats: list[dict[str, Any]] = []
    lon, lat = model.site.base_lonlat
    feats.append(
        {
            "type": "Feature",
            "properties": {"kind": "base"},
            "geometry": {"type": "Point", "coordinates": [lon, lat]},
        }
    )
    skipped = dict(model.skipped)
    for i, a in enumerate(model.site.areas):
        geom = split_antimeridian(
            shapely.transform(a.polygon, lambda xy: model.site.to_lonlat(xy, continuous=True))
        )
        feats.append(
            {
                "type": "Feature",
                "properties": {
                    "kind": "area",
                    "id": a.id,
                    "name": a.name,
                    "degradation": a.degradation,
                    "capacity": a.capacity,
                    "restored": int(restored.get(i, 0)),
                    "skipped": skipped.get(a.id),
                },
                "geometry": json.loads(shapely.to_geojson(_rfc7946(geom))),
            }
        )
    for plan in plans:
        ev = plan.evaluation
        feats.append(
            {
                "type": "Feature",
                "properties": {
                    "kind": "trip",
                    "trip": plan.number,
                    "uav": plan.uav,
                    "areas": [model.site.areas[s.area].id for s in plan.stops],
                    "sigma": [s.sigma for s in plan.stops],
                    "restored": ev.restored,
                    "seed_kg": round(plan.seed_kg, 6),
                    "energy_J": {k: round(v, 3) for k, v in ev.energy_dict().items()},
                    "flight_time_s": round(plan.flight_time_s, 3),
                    "path_m": round(plan.path_m, 3),
                    "feasible": ev.feasible,
                },
                "geometry": _line_geojson(model, plan.path),
            }
        )
        for order, stop in enumerate(plan.stops, start=1):
            area = model.site.areas[stop.area]
            feats.append(
                {
                    "type": "Feature",
                    "properties": {
                        "kind": "stop",
                        "trip": plan.number,
                        "order": order,
                        "area": area.id,
                        "sigma": stop.sigma,
                        "load_kg": round(stop.load_kg, 6),
                        "leg_energy_J": round(stop.leg_energy_j, 3),
                        "work_energy_J": round(stop.work_energy_j, 3),
                        "energy_used_J": round(stop.energy_used_j, 3),
                    },
                    "geometry": {
                        "type": "Point",
                        "coordinates": _lonlat_list(model, np.array([area.centre]))[0],
                    },
                }
            )
    return {"type": "FeatureCollection", "features": feats}


# --- KML / KMZ for DJI's own tools ---------------------------------------------------------------


def trip_kml(plan: TripPlan, model: FieldModel) -> str:
    """One trip as KML 2.2 (simplekml): the areas it sows (polygons), the flight path (a line at
    the mission altitude above ground) and one point per unit circle with its seed, in WGS 84
    lon/lat as KML requires. DJI's planning tools (DJI Terra, the Agras remote controller) import
    KML/KMZ field boundaries and lines; the sowing itself is set up there.

    KML 2.2 keeps longitudes in [-180, 180] (OGC 07-147r2, ``kml:longitude``): an area or a path
    across the antimeridian is cut there, as in ``route.geojson`` (:func:`split_antimeridian`),
    an area into one polygon per side, the path into a ``MultiGeometry`` of lines."""
    import simplekml  # deferred: only the KML needs it (0.04 s)

    p = model.profile
    kml = simplekml.Kml(name=f"{model.site.name} trip {plan.number:02d}")
    doc = kml.document
    for stop in plan.stops:
        area = model.site.areas[stop.area]
        geom = split_antimeridian(
            shapely.transform(area.polygon, lambda xy: model.site.to_lonlat(xy, continuous=True))
        )
        for poly in getattr(geom, "geoms", [geom]):
            pol = doc.newpolygon(
                name=f"area {area.id}: {area.name}",
                outerboundaryis=_kml_coords(poly.exterior.coords),
                innerboundaryis=[_kml_coords(r.coords) for r in poly.interiors],
            )  # fmt: skip
            pol.description = (
                f"degradation {area.degradation:g}; {stop.sigma} unit circles this trip"
            )
    path = model.site.to_lonlat(plan.path, continuous=True)
    parts = [path]
    if path.shape[0] >= 2 and not (np.abs(path[:, 0]) <= 180.0).all():
        cut = split_antimeridian(shapely.LineString(path))
        parts = [np.asarray(g.coords) for g in getattr(cut, "geoms", [cut])]
    name = f"trip {plan.number:02d} path"
    holder = doc if len(parts) == 1 else doc.newmultigeometry(name=name)
    for part in parts:
        line = holder.newlinestring(name=name) if holder is doc else holder.newlinestring()
        line.coords = [(*xy, float(p.altitude_m)) for xy in _kml_coords(part)]
        line.altitudemode = simplekml.AltitudeMode.relativetoground
    for stop in plan.stops:
        area = model.site.areas[stop.area]
        q = p.seed_kg(area.degradation)
        for k, (x, y) in enumerate(model.site.to_lonlat(stop.circles), start=1):
            pt = doc.newpoint(name=f"{area.id}.{k}", coords=_kml_coords([(x, y)]))
            pt.description = f"area {area.id}, circle {k}: {q:.4f} kg seed"
    return str(kml.kml())


def _kml_coords(coords: Any) -> list[tuple[float, float]]:
    return [(round(float(x), 8), round(float(y), 8)) for x, y in coords]


def kmz_bytes(kml_text: str) -> bytes:
    """A KMZ: the KML as ``doc.kml`` in a zip (deterministic: fixed timestamp)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        info = zipfile.ZipInfo("doc.kml", date_time=(1980, 1, 1, 0, 0, 0))
        info.compress_type = zipfile.ZIP_DEFLATED
        z.writestr(info, kml_text.encode())
    return buf.getvalue()


def dumps(data: Any) -> str:
    return json.dumps(data, indent=1, allow_nan=False) + "\n"
