"""The results root's history: each run appends to history.sqlite; `testbench history` prints the trends."""
from __future__ import annotations

import json
import sqlite3
import subprocess
import sys

from scenarios_data import PI

from testbench.history import SERIES, change, history_text, sparkline, trend

GOOD = {**PI, "duration": 2.0, "name": "pi"}


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "testbench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_each_run_appends_and_history_prints_the_trend(barc_fmu, tmp_path):
    (tmp_path / "scenarios").mkdir()
    values = []
    for vx in (1.2, 1.3, 1.4):
        (tmp_path / "scenarios" / "pi.yaml").write_text(json.dumps({**GOOD, "reference": {**GOOD["reference"], "vx": vx}}))
        assert cli("run", "--executor", "inline", cwd=tmp_path).returncode == 0
        values.append(json.loads((tmp_path / "reports" / "latest" / "pi" / "metrics.json").read_text())["metrics"])
    db = tmp_path / "reports" / "history.sqlite"
    con = sqlite3.connect(db)
    assert con.execute("SELECT count(*), sum(passed) FROM runs").fetchone() == (3, 3)
    stored = [v for (v,) in con.execute("SELECT value FROM metrics WHERE scenario='pi' AND metric='rmse_vx' ORDER BY run_id")]
    assert stored == [m["rmse_vx"] for m in values]
    commit, = con.execute("SELECT git_commit FROM runs LIMIT 1").fetchone()
    assert commit and len(commit) == 40

    runs = cli("history", cwd=tmp_path)
    assert runs.returncode == 0 and "3 runs" in runs.stdout and runs.stdout.count(commit[:10]) == 3
    one = cli("history", "--scenario", "pi", cwd=tmp_path)  # default columns: the metrics its criteria check
    assert one.returncode == 0 and "rmse_vx" in one.stdout and "rate_violations" in one.stdout
    assert f"{values[2]['rmse_vx']:.4g}" in one.stdout and f"rmse_vx: {trend(stored)}" in one.stdout
    every = cli("history", "--metric", "rmse_vx", "--last", "2", cwd=tmp_path)
    assert every.returncode == 0 and f"{stored[1]:.4g}" in every.stdout and f"{stored[0]:.4g}" not in every.stdout
    report = (tmp_path / "reports" / "latest" / "index.html").read_text()
    assert 'id="history"' in report and "../" in report  # the history plot and links to the earlier reports
    assert f"rmse_vx <code>{trend(stored)}</code>" in report  # the scenario's trend of each criterion
    plan = str(con.execute("EXPLAIN QUERY PLAN " + SERIES, ("rmse_vx", "pi")).fetchall())
    assert "USING INDEX results_of" in plan and "SCAN" not in plan  # a scenario's rows, not the whole history
    missing = cli("history", "--root", "elsewhere", cwd=tmp_path)
    assert missing.returncode == 2 and "no history here yet" in missing.stderr


def test_sparkline():
    assert sparkline([0.0, 0.5, 1.0, None]) == "▁▅█ "
    assert sparkline([2.0, 2.0]) == "▄▄" and sparkline([0.0, 0.0]) == "▁▁"  # flat: no change to show


def test_a_tiny_change_stays_flat_and_the_change_is_printed(tmp_path):
    """+0.4 % and +121 % once drew the same ▁█: the scale spans at least 10 % of the values, and the relative
    change is printed beside the sparkline, in `history --scenario` and `history --metric`."""
    from testbench.history import append_run
    from testbench.results import RunRecord, Status

    db = tmp_path / "history.sqlite"
    for tiny, big in ((0.08094, 0.08094), (0.08126, 0.179)):
        append_run(db, tmp_path / "r", [RunRecord("tiny", Status.PASSED, metrics={"rmse_vx": tiny}),
                                        RunRecord("big", Status.PASSED, metrics={"rmse_vx": big})])
    assert sparkline([0.08094, 0.08126]) == "▄▄" and sparkline([0.08094, 0.179]) == "▁█"
    assert change([0.08094, 0.08126]) == "+0.4%" and change([0.08094, 0.179]) == "+121.2%"
    assert sparkline([1.0, 1.1, 1.2]) == "▁▅█"  # a range of 10 % or more: the whole height
    assert sparkline([1.0, 1.02, 1.04]) == "▄▆▇"  # a 4 % rise: up from the middle, not the whole height
    assert change([0.0, 0.3]) == "+0.3" and change([0.0, 0.0]) == "±0" and change([1.0]) == ""
    one = history_text(db, "tiny", ["rmse_vx"])
    assert one.splitlines()[-1] == "rmse_vx: ▄▄ +0.4%"
    every = history_text(db, None, ["rmse_vx"]).splitlines()
    (big,), (tiny,) = [[r for r in every if r.startswith(n + " ")] for n in ("big", "tiny")]
    assert big.split()[4:] == ["+121.2%", "0.08094", "0.179", "▁█"]  # change, min, max, trend
    assert tiny.split()[4:] == ["+0.4%", "0.08094", "0.08126", "▄▄"]
