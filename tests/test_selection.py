"""Selecting runs: -k expressions on names and swept values, --tag, as pytest does."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from scenarios_data import PI, SWEEP

from testbench.errors import InputError
from testbench.scenario import expand, load_scenario
from testbench.selection import keyword, select


@pytest.mark.parametrize("expr, names", [
    ("racing", ["paper_racing", "paper_racing_ekf", "pi_racing"]),
    ("RACING and not ekf", ["paper_racing", "pi_racing"]),
    ("ekf or pi_", ["paper_racing_ekf", "pi_racing", "pi_closed"]),
    ("not (racing or closed)", ["mpc_tracking"]),
    ("(paper and ekf) or mpc", ["paper_racing_ekf", "mpc_tracking"]),
])
def test_keyword_expressions(expr, names):
    every = ["paper_racing", "paper_racing_ekf", "pi_racing", "pi_closed", "mpc_tracking"]
    match = keyword(expr)
    assert [n for n in every if match(n)] == names


@pytest.mark.parametrize("expr, message", [("", "needs an expression"), ("a and", "ends too early"),
                                           ("(a or b", "not closed"), ("a b", "unexpected 'b'"), ("or a", "unexpected")])
def test_bad_expressions_are_input_errors(expr, message):
    with pytest.raises(InputError, match=message):
        keyword(expr)


def test_select_by_name_swept_values_and_tags():
    runs = expand(load_scenario(SWEEP)) + [load_scenario({**PI, "tags": ["pi", "fast"]})]
    assert [r.name for r in select(runs, "mu=0.12 and seed=1")] == ["sweep--002-001", "sweep--003-001"]
    assert [r.name for r in select(runs, tags=["fast"])] == ["pi_short"]
    assert [r.name for r in select(runs, "pi", tags=["slow", "pi"])] == ["pi_short"]
    with pytest.raises(InputError, match="no runs match -k 'nothing' and --tag pi"):
        select(runs, "nothing", ["pi"])


def test_run_k_and_tag_on_the_command_line(barc_fmu, tmp_path):
    (tmp_path / "a.yaml").write_text(json.dumps({**PI, "duration": 1.0, "name": "alpha", "tags": ["x"]}))
    (tmp_path / "b.yaml").write_text(json.dumps({**PI, "duration": 1.0, "name": "beta", "tags": ["y"]}))

    def run(*args):
        return subprocess.run([sys.executable, "-m", "testbench", "run", str(tmp_path / "a.yaml"),
                               str(tmp_path / "b.yaml"), "--overwrite", "--executor", "inline", *args],
                              capture_output=True, text=True, timeout=300)

    done = run("--out", str(tmp_path / "o1"), "-k", "not alpha")
    assert done.returncode == 0 and [s["scenario"] for s in json.loads((tmp_path / "o1/summary.json").read_text())] == ["beta"]
    done = run("--out", str(tmp_path / "o2"), "--tag", "x")
    assert done.returncode == 0 and json.loads((tmp_path / "o2/summary.json").read_text())[0]["scenario"] == "alpha"
    none = run("--out", str(tmp_path / "o3"), "-k", "gamma")
    assert none.returncode == 2 and "no runs match -k 'gamma'" in none.stderr
