"""The results root's history: each run appends to history.sqlite; `testbench history` prints the trends."""
from __future__ import annotations

import json
import sqlite3
import subprocess
import sys

from scenarios_data import PI

from testbench.history import SERIES, sparkline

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
    assert f"{values[2]['rmse_vx']:.4g}" in one.stdout and f"rmse_vx: {sparkline(stored)}" in one.stdout
    every = cli("history", "--metric", "rmse_vx", "--last", "2", cwd=tmp_path)
    assert every.returncode == 0 and f"{stored[1]:.4g}" in every.stdout and f"{stored[0]:.4g}" not in every.stdout
    report = (tmp_path / "reports" / "latest" / "index.html").read_text()
    assert 'id="history"' in report and "../" in report  # the history plot and links to the earlier reports
    assert f"rmse_vx <code>{sparkline(stored)}</code>" in report  # the scenario's trend of each criterion
    plan = str(con.execute("EXPLAIN QUERY PLAN " + SERIES, ("rmse_vx", "pi")).fetchall())
    assert "USING INDEX results_of" in plan and "SCAN" not in plan  # a scenario's rows, not the whole history
    missing = cli("history", "--root", "elsewhere", cwd=tmp_path)
    assert missing.returncode == 2 and "no history here yet" in missing.stderr


def test_sparkline():
    assert sparkline([0.0, 0.5, 1.0, None]) == "▁▅█ "
    assert sparkline([2.0, 2.0]) == "▁▁"
