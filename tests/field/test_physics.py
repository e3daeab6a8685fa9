"""Issue 27: operating limits, energy at the actual mass, stop-and-go hops, wind."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from grassland import UAV, Seeding, evaluate
from grassland.cli import main
from grassland.field.geo import read_site
from grassland.field.model import (
    FieldModel,
    flown_energy,
    flown_totals,
    ground_speed,
    seed_cap_kg,
    wind_vector,
)
from grassland.field.profiles import PROFILES

ROOT = Path(__file__).resolve().parents[2]
XILINGOL = ROOT / "examples" / "field" / "xilingol.geojson"
BASE = (116.6690, 43.5530)
T40 = PROFILES["agras-t40"]


@pytest.fixture(scope="module")
def model() -> FieldModel:
    return FieldModel(read_site(XILINGOL, BASE, T40.circle_radius_m), T40)


def test_an_8_m_hop_is_a_stop_and_go_of_at_least_3_6_s() -> None:
    # ArduCopter WPNAV_ACCEL 250 cm/s^2: accelerate over half the hop, brake over the other
    assert T40.accel_m_s2 == 2.5
    assert T40.hop_time_s(8.0) == pytest.approx(2 * math.sqrt(8.0 / 2.5))
    assert T40.hop_time_s(8.0) >= 3.57
    # a long leg reaches cruise: d / v plus v / a for speeding up and braking
    assert T40.hop_time_s(100.0) == pytest.approx(100 / 7 + 7 / 2.5)


def test_t40_limits() -> None:
    assert (T40.max_radius_m, T40.max_wind_m_s) == (2000.0, 6.0)
    assert T40.max_altitude_m is not None and T40.altitude_m <= T40.max_altitude_m


def test_paper_profile_reproduces_the_benchmark_model_exactly(model: FieldModel) -> None:
    paper = FieldModel(model.site, PROFILES["paper"])
    assert paper.uav == UAV() and paper.seeding == Seeding()
    assert paper.work_power_w is None and paper.seed_cap_kg is None
    assert PROFILES["paper"].power_model == "constant" and PROFILES["paper"].accel_m_s2 is None
    inst = paper.full_instance()
    # same numbers as the core's own default constants on the same coordinates
    assert inst.uav == UAV() and inst.seeding == Seeding() and inst.battery_capacity == 3.635e7


def test_the_planning_charge_bounds_the_work_at_actual_mass(model: FieldModel) -> None:
    """Sowing and photo as flown (falling mass) never exceed what the planning charged."""
    assert model.work_power_w is not None and model.seed_cap_kg is not None
    assert T40.hopper_kg is not None and model.seed_cap_kg < T40.hopper_kg  # battery, not hopper
    i = model.restorable[0]
    a = model.site.areas[i]
    q = T40.seed_kg(a.degradation)
    n = min(a.capacity, int(model.seed_cap_kg / q))
    fl = flown_energy(T40, [(a.circles[:n], q)])
    charged = n * model.work_power_w * (q * T40.seeding_time_s_per_kg + T40.photo_time_s)
    assert fl.sowing_j + fl.photo_j < charged
    # at the empty mass the sowing costs at least P(M) x the gate time
    assert fl.sowing_j >= n * q * T40.seeding_time_s_per_kg * T40.power_w(T40.mass_kg)


def test_seed_cap_is_the_batterys_fixed_point() -> None:
    q = T40.seed_kg(0.8)
    cap = seed_cap_kg(T40, q)
    t = q * T40.seeding_time_s_per_kg + T40.photo_time_s + T40.hop_time_s(8.0)
    assert cap == pytest.approx(q * T40.usable_energy_j / (T40.power_w(50 + cap) * t), rel=1e-6)


def test_ground_speed_and_wind_cost() -> None:
    east = np.array([1.0, 0.0])
    assert ground_speed(7.0, wind_vector(3.0, 270.0), east) == pytest.approx(10.0)  # from west
    assert ground_speed(7.0, wind_vector(3.0, 90.0), east) == pytest.approx(4.0)  # headwind
    assert ground_speed(7.0, wind_vector(3.0, 0.0), east) == pytest.approx(math.sqrt(40.0))
    circles = np.array([[300.0, 0.0], [308.0, 0.0]])
    calm = flown_energy(T40, [(circles, 0.2)]).total_j
    wind = flown_energy(T40, [(circles, 0.2)], wind_vector(4.0, 90.0)).total_j
    assert wind > calm  # out and back along the wind costs more than calm air


@pytest.mark.parametrize("routed", [False, True])
def test_flown_totals_equal_flown_energy_in_every_wind(routed: bool) -> None:
    # the vectorised costing of the tolerable-wind search against the per-move one, with a
    # no-fly square in the way of the first leg (routed moves) or none; 12 kt crosswinds and
    # above the cruise speed (a leg it cannot fly: infinite energy) included
    import shapely

    from grassland.field.nofly import NoFly

    router = NoFly([], shapely.box(140.0, -20.0, 160.0, 20.0).buffer(5.0)) if routed else None
    rng = np.random.default_rng(4)
    stops = [(np.array([[300.0, 0.0], [308.0, 0.0], [308.0, 8.0]]), 0.25),
             (rng.uniform(-400, 400, (6, 2)), 0.4)]  # fmt: skip
    winds = [np.zeros(2)] + [wind_vector(s, d) for s in (2.0, 5.5, 9.0) for d in (0, 95, 230)]
    got = flown_totals(T40, stops, np.array(winds), router)
    want = [flown_energy(T40, stops, w, router).total_j for w in winds]
    assert np.isinf(got[-1]) == np.isinf(want[-1])
    finite = np.isfinite(want)
    assert finite.sum() >= 7
    assert np.allclose(got[finite], np.array(want)[finite], rtol=1e-12)
    assert np.all(np.isinf(got[~finite]))
    if routed:
        assert router is not None and router.route(np.zeros(2), stops[0][0][0])


def test_core_energy_and_feasibility_in_the_wind(model: FieldModel) -> None:
    windy = FieldModel(model.site, T40, wind_m_s=4.0, wind_from_deg=90.0)
    inst = windy.instance([model.restorable[0]], [1], "t")
    calm = model.instance([model.restorable[0]], [1], "t")
    t = np.array([0])
    assert evaluate(inst, t, np.array([1])).total > evaluate(calm, t, np.array([1])).total


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(["field", "plan", str(XILINGOL), *args])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--base", "116.6790,43.5730"], "flight radius of 2000 m (max_radius_m)"),
        (["--base", "116.6690,43.5530", "--wind", "7,0"], "wind limit of 6 m/s"),
        (["--base", "116.6690,43.5530", "--wind", "x"], "--wind: expected SPEED,FROM_DEG"),
        (["--base", "116.6690,43.5530", "--uav", "HIGH"], "above its limit of 30 m"),
    ],
)
def test_limits_are_one_line_refusals(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    if "HIGH" in extra:
        f = tmp_path / "high.json"
        f.write_text(json.dumps({"format": "grassland-uav-profile/1", "base": "agras-t40",
                                 "altitude_m": 40.0}))  # fmt: skip
        extra = [str(f) if x == "HIGH" else x for x in extra]
    out = tmp_path / "m"
    rc, _, err = _run([*extra, "--out-dir", str(out)], capsys)
    assert rc == 2 and err.count("\n") == 1 and message in err, err
    assert not out.exists()


def test_wind_plan_reports_tolerable_wind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m"
    rc, stdout, _ = _run(
        ["--base", "116.6690,43.5530", "--out-dir", str(out), "--until-done", "--wind", "3,270",
         "-a", "greedy"], capsys)  # fmt: skip
    assert rc == 0, stdout
    summary = json.loads((out / "plan.json").read_text())
    assert summary["wind"] == {"speed_m_s": 3.0, "from_deg": 270.0, "planned": "round-trip"}
    for trip in summary["trips"]:
        assert trip["flown_energy_J"]["total"] <= summary["trips"][0]["battery_J"]
        assert 3.0 <= trip["tolerable_wind_m_s"] <= 6.0
    assert "tolerates wind up to" in stdout and "within the usable battery" in stdout
