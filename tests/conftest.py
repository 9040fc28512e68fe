"""Shared fixtures of the test suite."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# The property tests draw the same examples on every run (CI stays repeatable); HYPOTHESIS_PROFILE=explore draws
# new ones, to look for inputs nobody wrote down yet.
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

SLOW: dict[str, set[str] | None] = {
    # whole files: subprocess suites, worker pools, Dask, signals, a browser, training, a wheel build, a soak,
    # FMU builds per property example, fresh numba compilations
    "test_interrupt.py": None, "report/test_report_browser.py": None, "test_executor.py": None,
    "identify/test_identify.py": None, "identify/test_vertices.py": None, "test_bench.py": None,
    "scenario/test_sweep.py": None, "test_bad_input.py": None, "test_docs.py": None, "test_faults.py": None,
    "test_history.py": None, "test_progress.py": None, "test_soak.py": None, "test_install.py": None,
    "plant/test_fmu_build.py": None, "plant/test_plant_kinds.py": None, "controller/test_mpc_closed_loop.py": None,
    "plant/test_fmu.py": None, "plant/test_fmi3.py": None, "plant/test_hifi.py": None,
    "plant/test_connections.py": None, "identify/test_identify_logs.py": None, "reference/test_closed_loop.py": None,
    "test_estimate.py": None, "identify/test_identify_plant.py": None, "plant/test_car.py": None,
    # single tests (every parametrization): `testbench` commands in subprocesses, FMU builds, worker processes,
    # long closed loops or integrations against scipy, a fresh compilation
    "test_cli.py": {"test_usage_errors_exit_2", "test_run_exit_status_and_out_refusal",
                    "test_default_out_is_a_new_timestamped_folder", "test_bad_input_exits_2_with_one_line",
                    "test_init_writes_a_suite_that_validates", "test_fmu_build_and_check",
                    "test_fmu_build_and_check_by_builtin_name", "test_fmu_check_and_info_know_each_kind",
                    "test_fmu_check_hints_at_the_mapping_beside_the_fmu", "test_bench_prints_the_figures_as_json",
                    "test_fmu_build_tells_bad_folders_from_compile_failures", "test_validate_ok_and_schema",
                    "test_validate_and_run_default_to_scenarios_and_hint_at_init"},
    "test_selection.py": {"test_run_k_and_tag_on_the_command_line"},
    "test_scaling.py": {"test_the_shipped_car_model_is_what_identify_plant_learns",
                        "test_the_shipped_car_scenarios_pass_with_the_scaled_defaults",
                        "test_the_car_races_a_full_size_circuit"},
    "identify/test_retrain.py": {"test_identify_onto_a_better_model_keeps_it_and_writes_the_new_one_beside",
                                 "test_against_another_file_leaves_the_out_file_alone_when_the_old_is_better",
                                 "test_an_envelope_that_covers_the_other_one_is_compared",
                                 "test_a_comparison_that_cannot_be_fair_is_refused_before_training"},
    "test_suite.py": {"test_the_report_of_a_suite_is_the_one_made_from_its_files",
                      "test_suite_files_are_not_rewritten_after_every_run", "test_suite_files"},
    "test_compare.py": {"test_compare_flags_regressions_and_lists_new_and_missing", "test_bad_input_exits_2"},
    "test_simulator.py": {"test_stop_condition_ends_the_run_with_the_row_where_it_holds"},
    "test_blocks.py": {"test_a_missing_dependency_only_breaks_its_own_block"},
    "estimator/test_kalman.py": {"test_nominal_estimates_vy_and_filters_the_measured_states",
                                 "test_noisy_and_mismatched_plant_stay_bounded"},
    "estimator/test_mhe.py": {"test_disturbance_removes_the_bias_of_a_mismatched_model"},
    "controller/test_mpc.py": {"test_offset_free_tracking_removes_the_offset_of_a_mismatched_model",
                               "test_qp_matches_an_independent_uncondensed_formulation"},
    "controller/test_terminal.py": {"test_an_infeasible_design_is_left_out_with_its_reason"},
    "plant/test_barc.py": {"test_rk4_matches_solve_ivp_over_ten_seconds",
                           "test_launch_from_rest_while_steering_matches_solve_ivp"},
    "plant/test_faulty_fmu.py": {"test_hang_blocks_the_step_until_the_child_is_killed"},
    "plant/test_third_party.py": {"test_check_rejects_what_is_not_a_plant_and_hints_at_a_mapping",
                                  "test_a_pythonfmu_plant_warns_in_check_and_runs"},
    "test_messages.py": {"test_parameters_of_a_third_party_fmu_are_suggested_by_their_descriptions",
                         "test_a_misspelled_builtin_fmu_gets_the_closest_and_the_list"},
    "test_kernelcache.py": {"test_a_cold_cache_is_said_once_per_process_then_stays_quiet",
                            "test_a_changed_kernel_source_is_cold_again"},
}
"""The slow tests, by file below tests/ (None: all of the file): `python -m pytest -m "not slow"` leaves them out
(the fast tier, README's Development section); CI runs everything. Chosen from `pytest --durations=0`."""

TESTS = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        try:
            file = item.path.resolve().relative_to(TESTS).as_posix()
        except ValueError:
            continue
        if file in SLOW and (SLOW[file] is None or item.originalname in SLOW[file]):  # type: ignore[attr-defined]
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def barc_fmu() -> Path:
    """The BARC plant FMU built from `fmus/barc/` (rebuilt only when its sources changed)."""
    from testbench.plant.build import default_fmu_path

    return default_fmu_path()


@pytest.fixture(scope="session")
def shipped_model():
    """The TS model shipped with the package."""
    from testbench.model.tsmodel import TSModel
    from testbench.resources import shipped_model_path

    return TSModel.load(shipped_model_path())


@pytest.fixture(scope="session")
def fresh_data():
    """A plant data set the shipped model never saw (other seed): ARX fits on 'train', scores on 'test'."""
    from testbench.identify import IdentifySettings, generate_dataset

    return generate_dataset(IdentifySettings(seed=20240607, trajectories=60, split=(0.5, 0.1, 0.4)))
