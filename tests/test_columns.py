"""Blocks declare their info columns (`testbench.columns`): the checker judges the declarations, the run counts
the declared flags where it counted the built-in ones, and the declarations read back from metrics.json."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from testbench.blocks import check_block
from testbench.columns import InfoColumn, columns_from_json, columns_json, counted, declared
from testbench.run import run_scenario


PAPER_RACING_METRICS = [
    "rmse_vx", "rmse_omega", "rmse_vx_hat", "rmse_vy_hat", "rmse_omega_hat", "rmse_vx_meas", "rmse_omega_meas",
    "steady_error_vx", "input_violations", "rate_violations", "ctrl_time_ms_median", "ctrl_time_ms_p99",
    "est_time_ms_median", "est_time_ms_p99", "steps", "min_vx", "max_vx", "max_abs_vy", "max_abs_omega",
    "distance_m", "final_lateral_offset_m", "max_abs_lateral_offset_m", "final_heading_error_rad",
    "vx_hat_over_meas", "omega_hat_over_meas", "estimate_outside_envelope", "max_abs_vy_hat_error",
    "mpc_failures", "mhe_failures", "ctrl_low_speed_steps", "est_low_speed_steps", "lap_times_s", "sector_times_s",
    "laps_completed", "best_lap_s", "max_abs_ey", "track_violations", "min_border_distance", "rmse_vx_racing",
    "rmse_omega_racing", "rmse_vx_cruise", "rmse_omega_cruise", "wall_time_s", "realtime_factor",
    "track_half_width"]
"""The metrics paper_racing recorded, in order, before the flags were counted from declarations."""


def test_paper_racing_counts_the_same_flags_in_the_same_place(barc_fmu):
    scenario = Path(__file__).parents[1] / "scenarios" / "paper_racing.yaml"
    result = run_scenario(scenario)
    assert list(result.metrics) == PAPER_RACING_METRICS
    for column, metric in (("mpc_failed", "mpc_failures"), ("mhe_failed", "mhe_failures"),
                           ("ctrl_low_speed", "ctrl_low_speed_steps"), ("est_low_speed", "est_low_speed_steps")):
        assert result.metrics[metric] == int(np.nansum(result.trace[column]))
    assert list(result.meta["columns"])[:4] == ["mpc_failed", "mhe_failed", "ctrl_low_speed", "est_low_speed"]


class Declares:
    """A controller whose declarations the checker is given to judge."""

    preview = 1

    def __init__(self, columns):
        self.info_columns, self.info = columns, {}

    def reset(self, seed, x0, u0):
        self.info = {}

    def make_step(self, x_hat, ref):
        self.info = {"mine_failed": 0.0}
        return np.zeros(2)


def test_the_checker_judges_the_declarations():
    check_block(Declares({"mine_failed": InfoColumn("failure", "gave up", metric="mine_failures")}), "controller")
    with pytest.raises(AssertionError, match="declares 'other'"):
        check_block(Declares({"other": InfoColumn("diagnostic", "never set")}), "controller")
    with pytest.raises(AssertionError, match="must be an InfoColumn"):
        check_block(Declares({"mine_failed": {"kind": "failure"}}), "controller")
    with pytest.raises(ValueError, match="unknown info column kind 'flag'"):
        InfoColumn("flag", "gave up")
    with pytest.raises(ValueError, match="names the metric"):
        InfoColumn("failure", "gave up")


def test_declarations_round_trip_and_flags_come_first():
    class A:
        info_columns = {"a_diag": InfoColumn("diagnostic", "d", unit="s"),
                        "a_low": InfoColumn("handover", "h", metric="a_low_steps")}

    class B:
        info_columns = {"b_failed": InfoColumn("failure", "f", metric="b_failures"),
                        "a_diag": InfoColumn("diagnostic", "another")}

    columns = declared([A(), B(), object()])
    assert list(columns) == ["b_failed", "a_low", "a_diag"] and columns["a_diag"].meaning == "d"
    assert counted(columns) == {"b_failed": "b_failures", "a_low": "a_low_steps"}
    assert columns_from_json(json.loads(json.dumps(columns_json(columns)))) == columns
    assert columns_from_json(None) is None and columns_from_json({"x": {"kind": "nonsense"}}) is None
