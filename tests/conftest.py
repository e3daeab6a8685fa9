"""Shared fixtures: small hand-built instances whose numbers are worked out in the tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from grassland.core.instance import UAV, Area, Instance, Seeding

ROOT = Path(__file__).resolve().parents[1]
INSTANCES = ROOT / "instances"

# k = sqrt(g^3 / (2 rho varsigma h)) = sqrt(8 / (2 * 1 * 1 * 4)) = 1, M = 1
HAND_UAV = UAV(mass=1.0, gravity=2.0, air_density=1.0, rotor_area=1.0, rotors=4)
# q_i = (1 + l_i) ** 1; seeding energy 10 q_i and photo 1 per unit circle
HAND_SEEDING = Seeding(eta=10.0, gamma=1.0, photo_energy=1.0)


def hand_instance(n_areas: int, battery: float = 1000.0) -> Instance:
    """A (0,0) base; A(3,4) l=0.5, B(3,0) l=0.6, C(0,4) l=0.8, D(9,9) l=0.9 (not restorable)."""
    areas = [
        Area(1, 3.0, 4.0, 0.5, 3),
        Area(2, 3.0, 0.0, 0.6, 3),
        Area(3, 0.0, 4.0, 0.8, 3),
    ][:n_areas] + [Area(4, 9.0, 9.0, 0.9, 5)]
    return Instance(
        name=f"hand-{n_areas}",
        base=(0.0, 0.0),
        battery_capacity=battery,
        areas=tuple(areas),
        uav=HAND_UAV,
        seeding=HAND_SEEDING,
    )


@pytest.fixture
def two_areas() -> Instance:
    return hand_instance(2)


@pytest.fixture
def three_areas() -> Instance:
    return hand_instance(3)


#: Long cross-checks kept out of the quick loop (``make test``) but run by CI (``make test-slow``):
#: each took 8-17 s on the 2-core machine (``pytest --durations``), a third of the quick suite.
LONG_CROSS_CHECKS = (
    "tests/formulations/test_exact.py::test_time_limit_returns_a_feasible_plan_and_a_bound",
    "tests/formulations/test_exact.py::test_committed_references_match_brute_force",
    "tests/formulations/test_exact.py::test_cli_solve_exact_on_unseen_instance",
    "tests/formulations/test_exact_auto.py::test_cli_exact_matches_the_committed_reference",
    "tests/formulations/test_labelling.py::test_small_instances_match_brute_force",
    "tests/formulations/test_labelling.py::test_weak_incumbent_is_raised_round_by_round",
    "tests/baselines/test_shortest_tour.py::test_shortest_tours_on_the_small_set",
    "tests/app/test_resume.py::test_sigkill_mid_campaign_then_restart",
    # one parameter of a family (the others stay quick): 22 s of CPU, the hardest random tiny
    # instance for the full enumeration; seeds 1000-1028 and test_tiny_instances_* cover the rest
    "tests/formulations/test_labelling.py::test_random_tiny_instances_match_full_enumeration[1029]",
    # end-to-end campaigns and regenerations, 30-50 s each on the loaded 2-core machine (the
    # quick loop keeps smaller tests of the same code: test_first_day.py's other cases,
    # test_claims_tables.py's recomputation from the committed tables, test_frontier.py's bounds)
    "tests/app/test_claims_tables.py::test_the_page_matches_the_code_that_wrote_it",
    "tests/app/test_first_day.py::test_a_campaign_never_replaces_another_one",
    "tests/app/test_first_day_baseline.py::test_compare_against_a_baseline_runs_only_the_new_algorithm",
    "tests/formulations/test_frontier.py::test_exact_ngroute_method_plan_rescored_and_bound_valid",
    "tests/app/test_plugins.py::test_the_example_through_compare_and_its_gap_table",
    # whole campaigns, field missions and report regenerations end to end, 13-49 s each at load 7
    # (--durations): the quick loop keeps their unit-level tests (report tables, field model,
    # trips, mission items, store, score's checks); CI runs these in make test-slow
    "tests/app/test_first_day_report.py::test_score_on_paper_instances_prints_no_rows_of_dashes",
    "tests/app/test_report_bytes.py::test_two_reports_from_one_store_are_byte_identical",
    "tests/app/test_campaign.py::test_cli_compare_end_to_end",
    "tests/app/test_campaign_readme.py::test_the_campaign_readme_lists_every_file_written",
    "tests/field/test_cli.py::test_same_seed_same_mission",
    "tests/field/test_cli.py::test_single_trip_then_stale_trip_files_go",
    "tests/field/test_nofly.py::test_plan_with_no_fly_zones",
    "tests/app/test_score_export.py::test_score_writes_gap_tables_for_outside_files",
    "tests/field/test_trust_field.py::test_until_done_honours_the_time_limit_with_progress",
    "tests/app/test_first_day.py::test_require_references_passes_with_shipped_references",
    "tests/app/test_plot_anytime.py::test_anytime_figures_are_byte_stable",
    "tests/app/test_first_day.py::test_no_reference_is_said_once_and_labelled_the_best_run",
    "tests/app/test_first_day_report.py::test_a_greedy_only_campaign_draws_no_empty_convergence_figure",
    "tests/app/test_campaign.py::test_serial_joblib_and_dask_give_the_same_rows",
    # 5-13 s of CPU each on a quiet machine (issue 22, --durations of 2026-12-20): the whole report
    # of a campaign written twice, a campaign README's links, a compare through --instances, the
    # hardest brute-force family and the N = 7 quality check. The quick loop keeps the report
    # tables (test_reports.py, test_report_stats.py), test_sources.py's other cases, the other
    # eight families and the two N = 6 quality checks
    "tests/app/test_report_bytes.py::test_timings_are_kept_apart",
    "tests/app/test_report_bytes.py::test_claims_verdicts_follow_from_the_gaps_table",
    "tests/app/test_report_bytes.py::test_records_of_the_store_keep_their_evaluation_counts",
    "tests/app/test_campaign_readme.py::test_every_relative_link_resolves",
    "tests/app/test_sources.py::test_compare_instances_flag",
    "tests/formulations/test_unseen_families.py::test_labelling_equals_brute_force_at_n6[hard]",
    "tests/heuristics/test_cooperative.py::test_quality_against_proven_optima[small-s800-n7-i2]",
    # whole field missions, 3-5 s each quiet: the quick loop keeps the worked example end to end
    # and the unit tests of the model, trips, wind and mission items
    "tests/field/test_cli.py::test_profile_file_from_the_examples",
    "tests/field/test_cli.py::test_unseen_generated_site",
    "tests/field/test_physics.py::test_wind_plan_reports_tolerable_wind",
    "tests/app/test_first_day_paper_baseline.py::test_a_plugin_against_the_shipped_paper_runs",
    # outside probes through a fresh `grassland` or `python -m benchmarks...` process per case
    # (34 and 17 cases, 0.6-1 s of CPU each): the refusals they drive are unit-tested in-process
    # by test_probe.py's 621 cases and test_cli_fuzz.py; CI runs the probes in make test-slow
    "tests/app/test_probe_2026.py::test_probe_2026",
    "tests/app/test_probe_limits.py::test_benchmark_entry_points_refuse_bad_input_in_one_line",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``slow``: everything under ``tests/slow/`` and the :data:`LONG_CROSS_CHECKS`."""
    slow = ROOT / "tests" / "slow"
    for item in items:
        long_check = {item.nodeid, item.nodeid.split("[")[0]} & set(LONG_CROSS_CHECKS)
        if long_check or slow in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.slow)
