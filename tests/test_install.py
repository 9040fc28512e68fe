"""The package as a user installs it: a wheel, used from a folder outside the repository.

The wheel is installed into a folder of its own and run with `python -S` and that folder first on the path (the
dependencies come from this environment's site-packages; -S keeps this checkout's editable install out), so
everything it uses must be inside the wheel: FMU sources, the shipped model, tracks, schema, example scenarios.
"""
from __future__ import annotations

import os
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """(the wheel, the environment that runs it from its own install folder)."""
    tmp = tmp_path_factory.mktemp("install")
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(tmp / "dist"), str(REPO)], capture_output=True, text=True, timeout=300)
    assert built.returncode == 0, built.stderr
    wheel = next((tmp / "dist").glob("testbench-*.whl"))
    target = tmp / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                           str(wheel)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), *site.getsitepackages()]),
           "TESTBENCH_CACHE_DIR": str(tmp / "cache")}
    return wheel, env


def _testbench(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-S", "-m", "testbench", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def test_the_wheel_carries_what_a_run_needs(installed):
    wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("testbench/plant/fmus/barc/sources/barc.c", "testbench/plant/fmus/barc/modelDescription.xml",
                   "testbench/plant/fmus/common/fmi2_slave.c", "testbench/plant/fmus/include/fmi2Functions.h",
                   "testbench/plant/fmus/barc_hifi/mapping.yaml", "testbench/model/shipped/barc_ts.json",
                   "testbench/model/shipped/identify.yaml", "testbench/reference/tracks/l_shape.yaml",
                   "testbench/scenario/scenario.schema.json", "testbench/examples/paper_racing.yaml",
                   "testbench/report/static/uPlot.iife.min.js", "testbench/py.typed"):
        assert needed in names
    assert not [n for n in names if n.endswith((".fmu", ".so"))]  # nothing built is shipped


def test_init_then_run_from_another_folder(installed, tmp_path):
    _, env = installed
    version = _testbench(env, tmp_path, "--version")
    assert version.returncode == 0 and version.stdout.startswith("testbench 0.")
    where = subprocess.run([sys.executable, "-S", "-c", "import testbench; print(testbench.__file__)"], cwd=tmp_path,
                           env=env, capture_output=True, text=True)
    assert REPO not in Path(where.stdout.strip()).parents  # the installed copy runs, not the checkout

    init = _testbench(env, tmp_path, "init", "mysuite")
    assert init.returncode == 0, init.stderr
    suite = tmp_path / "mysuite"
    assert (suite / "README.md").is_file() and (suite / "scenarios" / "paper_racing.yaml").is_file()
    again = _testbench(env, tmp_path, "init", "mysuite")
    assert again.returncode == 2 and "not an empty folder" in again.stderr and "Traceback" not in again.stderr

    run = _testbench(env, suite, "run", "--jobs", "2")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "7 passed, 0 failed, 0 error" in run.stdout  # estimation/base.yaml is abstract
    latest = suite / "reports" / "latest"
    assert (latest / "index.html").is_file() and (latest / "paper_racing" / "trace.csv").is_file()
    cached = sorted(p.name for p in (Path(env["TESTBENCH_CACHE_DIR"]) / "fmus").glob("*/*.fmu"))
    assert cached == ["BARC.fmu", "BARC_HiFi.fmu", "Car.fmu"]  # built on first use into the cache, not the package
    assert not list((Path(env["PYTHONPATH"].split(os.pathsep)[0])).rglob("*.fmu"))


NO_DASK = ("import sys; sys.modules['distributed'] = None  # as where dask.distributed is not installed\n"
           "from testbench.cli import main; sys.exit(main(sys.argv[1:]))")


def _without_dask(python_args: list[str], env: dict[str, str] | None, cwd: Path, *args: str):
    return subprocess.run([sys.executable, *python_args, "-c", NO_DASK, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("where", ["installed", "checkout"])
def test_dask_missing_is_refused_first_with_the_install_command_that_fits(installed, tmp_path, where):
    """Refused before the suite is validated, before "running ... on Dask" and before the results folder is
    made; the wheel's user is told `pip install 'testbench[dask]'`, a checkout's the editable form."""
    _, env = installed
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "s.yaml").write_text("name: s\nduration: 1\n")
    args = ("run", "--executor", "dask", "--jobs", "2", "--out", "results")
    done = _without_dask(["-S"], env, tmp_path, *args) if where == "installed" else \
        _without_dask([], None, tmp_path, *args)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --executor dask needs dask.distributed"), done.stderr
    assert "running" not in done.stderr + done.stdout and not (tmp_path / "results").exists()
    assert not (tmp_path / "reports").exists()
    if where == "installed":
        assert lines[0].endswith(": pip install 'testbench[dask]'")
    else:
        assert lines[0].endswith(f": pip install -e '{REPO}[dask]'")
        here = _without_dask([], None, REPO, "run", "--executor", "dask", "--out", str(tmp_path / "r2"))
        assert here.stderr.strip().endswith(": pip install -e '.[dask]'"), here.stderr
