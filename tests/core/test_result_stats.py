"""Typed statistics, the run's stop and the history's stored form (grassland.core.result).

``Stats`` is the typed record of what a run reports besides its plan; its JSON form is the flat
dict the solution files have always carried, and ``from_dict(to_dict(x)) == x``. ``stop`` is
checked against ``STOPS`` and kept apart from the exact solver's ``status``.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from grassland.core.generator import generate
from grassland.core.result import (
    STOPS,
    ExactRunStats,
    ExactStats,
    History,
    Result,
    SearchStats,
    Stats,
)
from grassland.core.solution import build_solution

#: The flat forms the solvers write today (keys as in heuristics/, baselines/, formulations/).
COOPERATIVE = {"evaluations": 1234.5, "generations_run": 20, "allocation": "pbilm"}
BASELINE = {
    "tour_method": "ortools", "allocation": "ils", "ortools_stop": "solution_limit",
    "ortools_scaled_cost": 123456, "tour_cached": True, "tour_length": 812.5, "tour_s": 0.02,
    "restored_solver_direction": 30, "direction": "solver", "evaluations": 5000.0,
    "history_s": 0.001,
}  # fmt: skip
LABELLING = {
    "method": "labelling", "threads": 1, "bound": "hk-radial-extras", "incumbent_source": "coop-dp",
    "incumbent_restored": 31, "incumbent_rejected": 0, "incumbent_s": 7.47,
    "upper_bound_source": "proof", "labels": 18299, "labels_kept": 11171, "rounds": 1,
    "round_targets": [32], "target_proved_infeasible": 32, "lowest_target_proved_infeasible": None,
    "cpu_s": 1.529,
}  # fmt: skip
PLUGIN = {"evaluations": 7, "note": "hello", "temperature": 0.5}


@pytest.mark.parametrize("flat", [COOPERATIVE, BASELINE, LABELLING, PLUGIN, {}])
def test_the_flat_form_round_trips(flat):
    st = Stats.from_dict(flat)
    assert st.to_dict() == flat  # the same keys and values as written before
    back = Stats.from_dict(st.to_dict())
    assert back == st
    # typed equality, not only the JSON form's
    assert (back.evaluations, back.search, back.exact, dict(back.extra)) == (
        st.evaluations, st.search, st.exact, dict(st.extra))  # fmt: skip


def test_each_key_lands_in_its_typed_part():
    coop = Stats.from_dict(COOPERATIVE)
    assert coop.evaluations == 1234.5 and coop.exact is None and not coop.extra
    assert coop.search == SearchStats(generations_run=20, allocation="pbilm")
    lab = Stats.from_dict(LABELLING)
    assert lab.search is None and not lab.extra
    assert lab.exact is not None and lab.exact.method == "labelling"
    assert lab.exact.upper_bound_source == "proof" and lab.exact.incumbent_restored == 31
    # the labelling's own numbers: one mapping, lists held as tuples
    assert lab.exact.details["labels"] == 18299 and lab.exact.details["round_targets"] == (32,)
    assert lab.exact.details["rounds"] == 1  # the labelling's rounds, not coop-dp's
    plug = Stats.from_dict(PLUGIN)
    assert plug.evaluations == 7 and dict(plug.extra) == {"note": "hello", "temperature": 0.5}


def test_typed_stats_read_as_their_flat_mapping():
    st = Stats(evaluations=3.0, stopped="why", search=SearchStats(rounds=2))
    assert st["evaluations"] == 3.0 and "rounds" in st and st.get("labels") is None
    assert dict(st) == {"evaluations": 3.0, "stopped": "why", "rounds": 2}
    assert st == {"evaluations": 3.0, "stopped": "why", "rounds": 2}
    assert st.replace(evaluations=None, error="x") == {"stopped": "why", "rounds": 2, "error": "x"}


def test_a_part_may_not_repeat_a_typed_key():
    with pytest.raises(ValueError, match="repeats the typed key"):
        Stats(extra={"evaluations": 1})
    with pytest.raises(ValueError, match="repeats the typed key"):
        Stats(exact=ExactRunStats(method="milp", details={"passes": 3}))
    with pytest.raises(ValueError, match="exact.details"):
        Stats(exact=ExactRunStats(method="milp"), extra={"note": 1})


def test_result_reads_a_plain_dict_once_given_or_assigned():
    res = Result(None, None, stats=dict(COOPERATIVE))
    assert isinstance(res.stats, Stats) and res.stats.search.generations_run == 20
    res.stats = {**{"incumbent_s": 1.0}, **res.stats}  # as formulations/exact.py merges
    assert isinstance(res.stats, Stats) and res.stats["incumbent_s"] == 1.0
    back = pickle.loads(pickle.dumps(res))
    assert back.stats == res.stats and back.stop is None


def test_stop_is_checked_and_kept_apart_from_status():
    assert STOPS == ("done", "time_limit", "memory_limit", "budget", "interrupted")
    for stop in STOPS:
        assert Result(None, None, stop=stop).stop == stop
    with pytest.raises(ValueError, match="not one of"):
        Result(None, None, stop="optimal")  # an exact status is no stop
    res = Result(None, None)
    with pytest.raises(ValueError):
        res.stop = "killed"


def test_solution_files_carry_stop_and_the_exact_status_only_from_exact():
    inst = generate(500, 5, 1, "paper")
    tour, sigma = np.arange(inst.n), np.ones(inst.n, dtype=np.int64)
    heur, _ = build_solution(inst, "chapbilm", 0, Result(tour, sigma, stats=COOPERATIVE,
                                                         stop="time_limit"))  # fmt: skip
    assert heur["stop"] == "time_limit" and "status" not in heur
    assert heur["generations_run"] == 20 and heur["evaluations"] == 1234.5
    exact, _ = build_solution(inst, "exact", 0, Result(
        tour, sigma, stats=LABELLING, stop="done",
        exact=ExactStats("feasible", upper_bound=inst.n + 1, lower_bound=inst.n)))  # fmt: skip
    assert exact["stop"] == "done" and exact["status"] == "feasible"
    assert exact["round_targets"] == [32]  # the JSON form again: a list
    # a reference read back is no run: no stop, and its keys in the order given
    ref = {"status": "optimal", "reference": "x.csv", "upper_bound": 5, "gap": 0.0}
    data, _ = build_solution(inst, "exact", None, Result(tour, sigma, 1.0, None, ref))
    assert "stop" not in data and list(data)[-4:] == list(ref)


def test_history_round_trips_through_its_stored_form():
    h = History(generations=[1, 3, 3])
    h.record(10, 1, 0.5)
    h.record(20, 3, 0.75)
    back = History.from_dict(h.to_dict())
    assert back == h and back.seconds == [0.5, 0.75] and back.timed
    assert back.points() == h.points() == [(10, 0.5, 1), (20, 0.75, 3)]
    untimed = History(generations=[2], evaluations=[(5, 2)])
    again = History.from_dict(untimed.to_dict())
    assert again == untimed and not again.timed and "seconds" not in again.to_dict()
    # a plugin's list of points is read too
    assert History.from_dict([[1, 0.0, 1], [5, 0.25, 3]]).points() == [(1, 0.0, 1), (5, 0.25, 3)]


@pytest.mark.parametrize(("value", "match"), [
    ({"generations": 3, "evaluations": []}, "not lists"),
    ({"evaluations": [[1, 2]], "seconds": [0.1, 0.2]}, "not aligned"),
    ([[1, 0.5, 2], [2, 0.25, 3]], "went back"),
    ([[1.5, 2]], "expected an integer"),
    ("history", "neither a list nor an object"),
])  # fmt: skip
def test_history_from_dict_refuses_what_is_no_history(value, match):
    with pytest.raises(ValueError, match=match):
        History.from_dict(value, "plugin returned")
