"""A block's declared info columns end to end: a third-party controller's failure flag is counted, recorded in
metrics.json and drawn in the report with no change to testbench/; a result without declarations draws the
built-in flags as before."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pages import Page  # tests/report is on sys.path

from testbench.columns import InfoColumn, columns_json, declared
from testbench.report import write_report
from testbench.report.figures import UNDECLARED_COLUMNS, column_plots
from testbench.run import run_scenario

USER_CONTROLLER = '''
import numpy as np
from testbench.columns import InfoColumn


class Stubborn:
    """A third-party controller whose solver "fails" on every third step (it then holds its last input)."""

    info_columns = {
        "stub_failed": InfoColumn("failure", "the solver gave up: the last input was held",
                                  metric="stub_failures", label="Stubborn"),
        "stub_effort": InfoColumn("diagnostic", "the step's effort", unit="N", group="stubborn effort"),
    }
    preview = 1

    def reset(self, seed, x0, u0):
        self.k, self.info = 0, {"stub_failed": 0.0, "stub_effort": 0.0}

    def make_step(self, x_hat, ref):
        self.k += 1
        failed = self.k % 3 == 0
        self.info = {"stub_failed": float(failed), "stub_effort": float(self.k)}
        return np.array([0.0, 0.0 if failed else 0.5 * (ref[0, 0] - x_hat[0])])


def stubborn(settings, context):
    return Stubborn()
'''
SCENARIO = {"name": "stubborn", "duration": 1.0, "plant": {"initial": {"vx": 1.0}},
            "reference": {"type": "signals", "vx": 1.2}, "controller": {"type": "userstub:stubborn"},
            "criteria": {"stub_failures": {"max": 100}}, "group": "stubborn"}


@pytest.fixture
def user_controller(tmp_path, monkeypatch):
    (tmp_path / "userstub.py").write_text(USER_CONTROLLER)
    monkeypatch.syspath_prepend(str(tmp_path))


def _figures(out: Path, scenario: str) -> list[dict]:
    return Page((out / "index.html").read_text(encoding="utf-8")).with_attr("data-scenario")[scenario].figures


def _report(out: Path, *records: dict) -> list[dict]:
    (out / "summary.json").write_text(json.dumps(list(records)))
    write_report(out)
    return _figures(out, records[0]["scenario"])


def test_a_third_party_failure_flag_is_counted_recorded_and_plotted(barc_fmu, tmp_path, user_controller):
    result = run_scenario(SCENARIO, tmp_path / "out")
    flags = result.trace["stub_failed"]
    assert result.metrics["stub_failures"] == int(flags.sum()) == 10  # 30 steps, every third
    assert result.checks[0].metric == "stub_failures" and result.checks[0].passed  # a criterion may name it
    record = json.loads((tmp_path / "out" / "stubborn" / "metrics.json").read_text())
    assert record["columns"]["stub_failed"] == {"kind": "failure", "meaning": "the solver gave up: the last input "
                                                "was held", "metric": "stub_failures", "label": "Stubborn"}
    assert list(record)[-1] == "columns"  # after every key the record had before
    figures = _report(tmp_path / "out", record)
    titles = [f["_title"] for f in figures]
    fallbacks = next(f for f in figures if f["_title"].startswith("solver fallbacks"))
    assert [s["name"] for s in fallbacks["series"]] == ["Stubborn"]
    assert np.nansum([v for v in fallbacks["series"][0]["values"] if v is not None]) == 10
    effort = next(f for f in figures if f["_title"] == "stubborn effort")
    assert effort["series"][0]["name"] == "stub_effort" and max(effort["series"][0]["values"]) == 30
    assert not any(t.startswith("low-speed") for t in titles)


def test_a_declared_failure_count_is_a_key_metric_of_a_comparison(barc_fmu, tmp_path, user_controller):
    out = tmp_path / "out"
    records = [run_scenario({**SCENARIO, "name": name, "reference": {"type": "signals", "vx": vx}}, out).to_json()
               for name, vx in (("slow", 1.1), ("fast", 1.3))]
    _report(out, *records)
    group = Page((out / "index.html").read_text(encoding="utf-8")).with_attr("data-group")
    rows = [[c.text for c in row] for row in next(iter(group.values())).table_with("")]
    assert ["Stubborn failures", "steps", "10", "10"] in rows


def test_an_old_result_without_declarations_draws_the_builtin_flags(tmp_path):
    """A result folder written before the declarations (no `columns`): the built-in flags are drawn as before;
    with declarations, only the declared ones are."""
    out = tmp_path / "out"
    (out / "old").mkdir(parents=True)
    t = np.arange(6) / 30
    flag = np.array([0, 1, 1, 0, 0, 1], dtype=float)
    rows = np.column_stack([t, np.ones(6), flag, flag, np.zeros(6)])
    np.savetxt(out / "old" / "trace.csv", rows, delimiter=",", header="time,vx,mpc_failed,stub_failed,kf_failed",
               comments="")
    record = {"scenario": "old", "status": "passed", "error": None, "metrics": {"mpc_failures": 3}, "checks": []}
    (out / "old" / "metrics.json").write_text(json.dumps(record))
    figures = _report(out, record)
    fallbacks = [f for f in figures if f["_title"].startswith("solver fallbacks")]
    assert len(fallbacks) == 1 and [s["name"] for s in fallbacks[0]["series"]] == ["MPC"]  # KF: never raised
    declared_record = {**record, "columns": columns_json({"stub_failed": InfoColumn(
        "failure", "gave up", metric="stub_failures", label="Stubborn")})}
    (out / "old" / "metrics.json").write_text(json.dumps(declared_record))
    fallbacks = [f for f in _report(out, declared_record) if f["_title"].startswith("solver fallbacks")]
    assert [s["name"] for s in fallbacks[0]["series"]] == ["Stubborn"]


def test_the_builtin_declarations_draw_what_the_fixed_lists_drew():
    """The MPC, MHE, Kalman filter and hand-overs declare the flags a result without declarations gets drawn:
    same plots, labels, colours and order."""
    from testbench.controller.handover import LowSpeedHandover
    from testbench.controller.mpc import MPC
    from testbench.estimator.kalman import KalmanEstimator
    from testbench.estimator.kinematic import LowSpeedEstimate
    from testbench.estimator.mhe import TSMHE

    flag = np.array([0.0, 1.0, 0.0])
    trace = {"time": np.arange(3) / 30, **dict.fromkeys(UNDECLARED_COLUMNS, flag)}

    def drawn(columns):
        return [(title, ylabel, [(name, line.color, line.style) for name, line in series.items()])
                for title, (ylabel, series) in column_plots(trace, columns).items()]

    class Wrapped:
        def __init__(self, *parts):
            self.info_columns = {k: v for part in parts for k, v in part.items()}

    for estimator in (TSMHE.info_columns, KalmanEstimator.info_columns):
        columns = declared([Wrapped(MPC.info_columns, LowSpeedHandover.HANDOVER),
                            Wrapped(estimator, LowSpeedEstimate.HANDOVER)])
        legacy = {k: v for k, v in UNDECLARED_COLUMNS.items() if k in columns}
        assert drawn(columns) == drawn(legacy) and len(drawn(columns)) == 2
        assert [name for _, _, series in drawn(columns) for name, _, _ in series] == [
            "MPC", "MHE" if estimator is TSMHE.info_columns else "KF", "PI law drives", "kinematic estimate"]
