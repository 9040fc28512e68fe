"""`testbench bench`: the per-kind FMU figure, every kind measured side by side in the same units; `--against`
measures another git revision in the same invocation."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from testbench.bench import FMU_KINDS, _run_command, fmu_kinds_step_us, sweep_runs_per_s

ROOT = Path(__file__).resolve().parents[1]
TESTBENCH = str(Path(sys.executable).with_name("testbench"))


def test_fmu_kinds_are_measured_side_by_side() -> None:
    figures = fmu_kinds_step_us(steps=300, block=50)
    assert list(figures) == list(FMU_KINDS) == ["fmi2_cs", "fmi3_cs", "me_rk4", "me_cvode"]
    for entry in figures.values():
        assert entry["samples"] == 300 and 0 < entry["median"] <= entry["p99"]
        assert entry["ratio_to_fmi2_cs"] == entry["median"] / figures["fmi2_cs"]["median"]
    assert figures["fmi2_cs"]["ratio_to_fmi2_cs"] == 1.0
    # integrating 6 states with 10 RK4 sub-steps through ctypes costs far more than one compiled doStep
    assert figures["me_rk4"]["ratio_to_fmi2_cs"] > 3


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout.strip()


def test_against_measures_another_revision_side_by_side(tmp_path: Path) -> None:
    """`bench --against REV` runs REV's own code: a revision of this package whose FMU figure takes fewer samples
    reports them, this package its own, and the ratio is this / REV."""
    repo = tmp_path / "repo"
    for part in ("testbench", "fmus", "models", "scenarios"):
        shutil.copytree(ROOT / part, repo / part, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    shutil.copy(ROOT / "pyproject.toml", repo)
    bench = repo / "testbench" / "bench.py"
    source = bench.read_text(encoding="utf-8")
    assert "def fmu_step_us(steps: int = 20000)" in source
    bench.write_text(source.replace("def fmu_step_us(steps: int = 20000)", "def fmu_step_us(steps: int = 700)"))
    _git(tmp_path, "init", "-q", str(repo))
    _git(repo, "add", "-A")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "fewer samples")
    out = tmp_path / "against.json"
    # the installed command, as a user runs it in their checkout (`python -m` would import the checkout's copy)
    done = subprocess.run([TESTBENCH, "bench", "fmu_step_us", "--against", "HEAD",
                           "--rounds", "2", "--out", str(out)], cwd=repo, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    assert result["against"] == {"rev": "HEAD", "commit": _git(repo, "rev-parse", "HEAD")}
    assert result["rounds"] == 2
    figure = result["figures"]["fmu_step_us"]
    assert figure["this"]["samples"] == 20000 and figure["against"]["samples"] == 700
    assert figure["ratio"]["median"] == figure["this"]["median"] / figure["against"]["median"]
    assert 0 < figure["this"]["median"] <= figure["this"]["p99"]


def test_against_a_revision_that_does_not_exist_is_an_input_error(tmp_path: Path) -> None:
    for cwd, reason in ((ROOT, "nosuchrev"), (tmp_path, "not a git repository")):
        done = subprocess.run([TESTBENCH, "bench", "--against", "nosuchrev"], cwd=cwd,
                              capture_output=True, text=True)
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert done.stderr.startswith("error: --against nosuchrev: ") and reason in done.stderr


def test_sweep_figure_runs_the_sweep_with_one_and_two_workers() -> None:
    """Every run of the sweep runs with both worker counts (the base scenario's criteria removed: all pass),
    and the per-worker figures follow from the same wall times."""
    figure = sweep_runs_per_s(seeds=2)
    assert figure["runs"] == 10
    assert figure["speedup"] == figure["jobs2"] / figure["jobs1"]
    for jobs in (1, 2):
        per_worker = figure["realtime_factor_per_worker"][f"jobs{jobs}"]
        assert per_worker["command"] == pytest.approx(figure[f"jobs{jobs}"] * 5.0 / jobs)
        assert per_worker["command"] <= per_worker["run_phase"]
    assert figure["single_run_realtime_factor"] > 1


def _scenario(folder: Path, name: str, text: str) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(f"extends: {ROOT / 'scenarios' / 'mpc_tracking.yaml'}\nname: {name}\nduration: 5.0\n{text}",
                    encoding="utf-8")
    return path


def test_wall_time_counts_runs_that_fail_their_criteria_not_runs_that_error(tmp_path: Path) -> None:
    """Exit status 1 for a failed criterion is a result like any other; a run that ended in `error` (here its
    time limit) or an input error (exit 2) is no figure."""
    wall, _, records = _run_command(_scenario(tmp_path, "failing", "criteria:\n  rmse_vx: {max: 0.0}\n"), 1,
                                    str(tmp_path / "a"))
    assert wall > 0 and [r["status"] for r in records] == ["failed"]
    with pytest.raises(RuntimeError, match="runs ended in error: slow"):
        _run_command(_scenario(tmp_path, "slow", "time_limit: 0.000001\n"), 1, str(tmp_path / "b"))
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: broken\nduration: -1\n", encoding="utf-8")
    with pytest.raises(RuntimeError, match="exited 2"):
        _run_command(broken, 1, str(tmp_path / "c"))


def test_markdown_table_is_written_with_the_machine_and_replaced_in_place(tmp_path: Path) -> None:
    """`bench --markdown FILE` writes the figures it printed, with the date, cores, CPU model and library
    versions, into the file's generated block; a second run replaces that block and keeps the prose around it."""
    import platform

    import numpy

    from testbench.bench import MARKDOWN_BEGIN, MARKDOWN_END, _cpu_model, cores

    doc = tmp_path / "performance.md"
    doc.write_text(f"# Performance\n\nbefore\n\n{MARKDOWN_BEGIN}\nold figures\n{MARKDOWN_END}\n\nafter\n")
    for _ in range(2):
        done = subprocess.run([TESTBENCH, "bench", "cores", "--markdown", str(doc)], capture_output=True, text=True,
                              timeout=120, check=False)
        assert done.returncode == 0, done.stderr
    text = doc.read_text()
    assert text.startswith("# Performance\n\nbefore\n\n") and text.endswith("\n\nafter\n")
    assert text.count(MARKDOWN_BEGIN) == 1 and text.count(MARKDOWN_END) == 1 and "old figures" not in text
    assert f"| `cores` | {cores()} |" in text and json.loads(done.stdout) == {"cores": cores()}
    assert f"on {_cpu_model()} ({cores()} cores" in text
    assert f"Python {platform.python_version()}, numpy {numpy.__version__}" in text
    assert f"by `testbench bench cores --markdown {doc}`" in text


def test_markdown_cells_and_bad_files(tmp_path: Path) -> None:
    from testbench.bench import MARKDOWN_BEGIN, _cell, markdown, write_markdown
    from testbench.errors import InputError

    assert _cell({"median": 0.06012, "p99": 0.1234, "samples": 3600}) == "median 0.0601; p99 0.123; samples 3600"
    assert _cell({"error": "RuntimeError: no FMU"}) == "not measured (RuntimeError: no FMU)"
    assert _cell({"fmi2_cs": {"median": 16.0, "ratio": 1.0}, "me_rk4": {"median": 149.2, "ratio": 9.38}}) == \
        "fmi2_cs: (median 16, ratio 1); me_rk4: (median 149, ratio 9.38)"
    where = {"date": "D", "cores": 2, "cpu": "C", "load_average": [0.5, 0, 0], "python": "P", "numpy": "N",
             "numba": "B", "fmpy": "F", "testbench": "T"}
    table = markdown({"identify_s": 25.04}, where, "testbench bench identify_s")
    assert "on C (2 cores, load average 0.50), Python P, numpy N, numba B, fmpy F, testbench T." in table
    assert table.splitlines()[-1].startswith("| `identify_s` | 25 | wall time of `testbench identify`")
    fresh = tmp_path / "new.md"
    write_markdown(fresh, {"cores": 2}, "testbench bench cores", where)
    assert fresh.read_text().startswith(MARKDOWN_BEGIN) and "| `cores` | 2 |" in fresh.read_text()
    broken = tmp_path / "broken.md"
    broken.write_text(f"{MARKDOWN_BEGIN}\nno end\n")
    with pytest.raises(InputError, match="markers are incomplete"):
        write_markdown(broken, {"cores": 2}, "testbench bench cores", where)
    done = subprocess.run([TESTBENCH, "bench", "cores", "--markdown", str(broken)], capture_output=True, text=True,
                          check=False)
    assert done.returncode == 2 and "broken.md" in done.stderr and "Traceback" not in done.stderr
    assert done.stdout == ""  # refused before measuring


def test_first_run_compiles_the_kernels_and_later_runs_load_them() -> None:
    """`first_run_s`: the cold run (an empty numba cache) pays the compilation the warm run, with the cache it
    left, does not."""
    from testbench.bench import first_run_s

    figures = first_run_s()
    assert set(figures) == {"cold", "warm"} and 0 < figures["warm"] < figures["cold"]
