"""`testbench bench`: the performance figures (docs/results.md), measured on this machine.

A benchmark, not a test: machines are shared and noisy, so every figure is a median (and p99) over many samples.
A figure that cannot be measured (e.g. its scenario does not exist yet) is reported as {"error": reason}.
`against` measures the same figures for another git revision side by side (alternating rounds in fresh
processes, medians over the rounds): speed is compared as ratios within one invocation, never across days.
`write_markdown` puts a set of figures, with the date and the machine, into a Markdown file
(docs/performance.md): the figures the documentation quotes come from this command, not from prose.
"""
from __future__ import annotations

import datetime
import io
import json
import math
import os
import platform
import re
import subprocess
import sys
import tarfile
import tempfile
import tomllib
import time
from pathlib import Path
from typing import Any, Callable, Iterable

from testbench.resources import examples

FIGURES = {
    "mpc_step_ms": "median and p99 of one TS-MPC call inside the closed loop of paper_racing [ms]",
    "mhe_step_ms": "the same for the TS-MHE [ms]",
    "fmu_step_us": "median and p99 of one set inputs + doStep + get outputs on the BARC FMU [us]",
    "fmu_kinds_step_us": "the same per FMU kind (FMI 2.0 / 3.0, model exchange: RK4 / CVode), side by side [us]",
    "closed_loop_realtime_factor": "simulated seconds of paper_racing per wall second, one process",
    "identify_s": "wall time of `testbench identify` [s]",
    "first_run_s": "wall time of `testbench run` on one example scenario with an empty numba cache (the first run "
                   "after an install: the kernels compile) and again with the cache it left [s]",
    "suite_s": "wall time of `testbench run` on the example suite with 1 and 2 jobs, and the speed-up [s]",
    "sweep_runs_per_s": "runs per second of `testbench run` on a 200-run sweep of 5 s TS-MHE + TS-MPC runs with "
                        "1 and 2 jobs, the speed-up, and simulated seconds per wall second per worker beside a "
                        "single run's real-time factor",
    "cores": "the cores this machine gives the bench (printed with every set of figures)",
}
"""The figures `testbench bench` measures, with what each is (also its --help)."""


def _closed_loop() -> Any:
    from testbench.run import run_scenario

    return run_scenario(examples() / "paper_racing.yaml")


def _stats(values_s: Any, scale: float) -> dict[str, float]:
    import numpy as np

    values = values_s[np.isfinite(values_s)] * scale
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)), "samples": int(values.size)}


def fmu_step_us(steps: int = 20000) -> dict[str, float]:
    """Median round trip of set inputs + doStep + get outputs on the BARC FMU, in microseconds."""
    import numpy as np

    from testbench.plant.build import default_fmu_path
    from testbench.plant.fmuplant import FMUPlant

    with FMUPlant(default_fmu_path()) as plant:
        u = np.array([0.05, 1.0])
        samples = np.empty(steps)
        perf = time.perf_counter
        for k in range(steps):
            if k % 600 == 0:
                plant.reset()
            t0 = perf()
            plant.do_step((k % 600) / 30, 1 / 30, u)
            plant.outputs()
            samples[k] = perf() - t0
    return _stats(samples, 1e6)


FMU_KINDS: dict[str, tuple[str, dict[str, Any]]] = {
    "fmi2_cs": ("BARC", {}),
    "fmi3_cs": ("BARC_FMI3", {}),
    "me_rk4": ("BARC", {"interface": "model-exchange", "solver": {"method": "rk4"}}),
    "me_cvode": ("BARC", {"interface": "model-exchange", "solver": {"method": "cvode"}}),
}
"""The FMU kinds `fmu_kinds_step_us` compares: our BARC model behind each front end and master integration
(model exchange with the default solver settings: RK4 with 10 sub-steps, CVode at rtol 1e-6)."""


def fmu_kinds_step_us(steps: int = 6000, block: int = 100) -> dict[str, dict[str, float]]:
    """Per-step cost of each FMU kind (FMI 2.0 and 3.0 co-simulation, model exchange with RK4 and CVode),
    measured side by side: the kinds take turns in blocks of `block` steps, so load changes hit them alike.
    Each entry: median and p99 in microseconds and the median's ratio to FMI 2.0 co-simulation."""
    import numpy as np

    from testbench.plant.build import plant_fmu
    from testbench.plant.fmuplant import FMUPlant
    from testbench.plant.solver import SolverSettings

    plants = {name: FMUPlant(plant_fmu(fmu), interface=kw.get("interface"),
                             solver=SolverSettings(**kw["solver"]) if "solver" in kw else None)
              for name, (fmu, kw) in FMU_KINDS.items()}
    samples = {name: np.empty(steps) for name in plants}
    u, h, perf = np.array([0.05, 1.0]), 1 / 30, time.perf_counter
    try:
        for start in range(0, steps, block):
            for name, plant in plants.items():
                out = samples[name]
                for k in range(start, min(start + block, steps)):
                    if k % 600 == 0:
                        plant.reset()
                    t0 = perf()
                    plant.do_step((k % 600) * h, h, u)
                    plant.outputs()
                    out[k] = perf() - t0
    finally:
        for plant in plants.values():
            plant.close()
    stats = {name: _stats(values, 1e6) for name, values in samples.items()}
    for entry in stats.values():
        entry["ratio_to_fmi2_cs"] = entry["median"] / stats["fmi2_cs"]["median"]
    return stats


def _timed_command(args: list[str], env: dict[str, str] | None = None) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "testbench", *args], check=True, stdout=subprocess.DEVNULL, env=env)
    return time.perf_counter() - start


def first_run_s(scenario: str = "mpc_tracking.yaml") -> dict[str, float]:
    """Wall time of `testbench run SCENARIO` with an empty numba cache (NUMBA_CACHE_DIR a new folder: what the
    first run after an install or upgrade pays, the kernels compiled) and then with the cache that run left (what
    every later run pays). The plant FMU comes from the per-user cache in both (built before, if need be)."""
    from testbench.plant.build import default_fmu_path

    default_fmu_path()
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")}
        return {side: _timed_command(["run", str(examples() / scenario), "--out", str(Path(tmp) / side)], env)
                for side in ("cold", "warm")}


def identify_s() -> float:
    """Wall time of `testbench identify` (into a temporary file, the shipped model is left alone)."""
    with tempfile.TemporaryDirectory() as tmp:
        return _timed_command(["identify", "--out", str(Path(tmp) / "model.json"), "--report", tmp])


def _run_command(target: Path, jobs: int, cwd: str) -> tuple[float, str, list[dict[str, Any]]]:
    """Wall time, stderr and the run records (summary.json) of `testbench run TARGET --jobs N` into a fresh
    folder. Runs that fail their criteria count like the others (a wall time does not care); a run that ended in
    `error`, or a command that did not finish its suite, makes the figure an error."""
    out = Path(cwd) / f"out-{jobs}"
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "testbench", "run", str(target), "--out", str(out), "--jobs",
                           str(jobs)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    summary = out / "summary.json"
    finished = done.returncode in (0, 1) and summary.exists()
    records = json.loads(summary.read_text(encoding="utf-8")) if finished else None
    errors = [r["scenario"] for r in records or () if r["status"] == "error"]
    if records is None or errors:
        what = f"runs ended in error: {', '.join(errors[:5])}" if errors else f"exited {done.returncode}"
        raise RuntimeError(f"testbench run {target.name} --jobs {jobs}: {what}: {done.stderr.strip()[-500:]}")
    return wall, done.stderr, records


def suite_s() -> dict[str, float]:
    """Wall time of `testbench run` on the example suite with one and two worker processes, and the speed-up."""
    times = {}
    for jobs in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            times[f"jobs{jobs}"] = _run_command(examples(), jobs, tmp)[0]
    return {**times, "speedup": times["jobs1"] / times["jobs2"]}


SWEEP = """\
name: bench_sweep
extends: {base}
duration: 5.0
criteria: null
sweep:
  grid:
    plant.parameters.mu: [0.08, 0.09, 0.10, 0.11, 0.12]
  seeds: {seeds}
"""
"""5 x `seeds` short runs (5 s each) of the example TS-MHE + TS-MPC tracking scenario, its criteria removed."""
_RAN = re.compile(r"^ran (\d+) runs? in ([0-9.]+) s", re.M)


def sweep_runs_per_s(seeds: int = 40) -> dict[str, Any]:
    """Runs per wall second of `testbench run` on a sweep of 5 x `seeds` short runs (200 by default) with one
    and two worker processes, and the speed-up; also the simulated seconds per wall second per worker, over the
    whole command and over its run phase (dispatch to last result), beside a single run's real-time factor (the
    median of the runs' own `realtime_factor`, with one worker): the gap is the per-run overhead."""
    import numpy as np

    runs = 5 * seeds
    out: dict[str, Any] = {}
    per_worker: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "bench_sweep.yaml"
        target.write_text(SWEEP.format(base=examples() / "mpc_tracking.yaml", seeds=seeds), encoding="utf-8")
        for jobs in (1, 2):
            wall, log, records = _run_command(target, jobs, tmp)
            if len(records) != runs:
                raise RuntimeError(f"the sweep made {len(records)} runs, expected {runs}")
            out[f"jobs{jobs}"] = runs / wall
            ran = _RAN.search(log)
            phase = float(ran.group(2)) if ran else math.nan
            per_worker[f"jobs{jobs}"] = {"command": runs * 5.0 / wall / jobs,
                                         "run_phase": runs * 5.0 / phase / jobs}
            if jobs == 1:
                factors = [r["metrics"]["realtime_factor"] for r in records]
    return {**out, "speedup": out["jobs2"] / out["jobs1"], "runs": runs,
            "realtime_factor_per_worker": per_worker, "single_run_realtime_factor": float(np.median(factors))}


def cores() -> int:
    """The cores this process may run on (the machine's, unless an affinity mask limits it)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def run_bench(names: Iterable[str] | None = None) -> dict[str, Any]:
    """Measure the named figures (all by default); returns {figure: value or {"error": reason}}."""
    cache: dict[str, Any] = {}

    def loop() -> Any:
        if "result" not in cache:
            cache["result"] = _closed_loop()
        return cache["result"]

    figures: dict[str, Callable[[], Any]] = {
        "mpc_step_ms": lambda: _stats(loop().trace["ctrl_time_s"], 1e3),
        "mhe_step_ms": lambda: _stats(loop().trace["est_time_s"], 1e3),
        "fmu_step_us": fmu_step_us,
        "fmu_kinds_step_us": fmu_kinds_step_us,
        "closed_loop_realtime_factor": lambda: loop().metrics["realtime_factor"],
        "identify_s": identify_s,
        "first_run_s": first_run_s,
        "suite_s": suite_s,
        "sweep_runs_per_s": sweep_runs_per_s,
        "cores": cores,
    }
    assert set(figures) == set(FIGURES)
    wanted = list(names) if names else list(figures)
    if "cores" not in wanted:
        wanted.append("cores")
    unknown = [n for n in wanted if n not in figures]
    if unknown:
        from testbench.errors import InputError

        raise InputError(f"unknown figure(s) {', '.join(unknown)}; known: {', '.join(figures)}")
    out: dict[str, Any] = {}
    for name in wanted:
        try:
            out[name] = figures[name]()
        except Exception as exc:  # a figure that cannot be measured is reported, the others still are
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


AGAINST_FIGURES = ("closed_loop_realtime_factor", "mpc_step_ms", "mhe_step_ms", "fmu_step_us")
"""What `against` measures unless figures are named: the closed loop's, cheap enough to repeat every round."""
_MEASURE = """\
import json, sys
from testbench.bench import run_bench
names = sys.argv[1:]
try:
    out = run_bench(names)
except Exception:  # a revision that lacks one of the figures: measure those it has
    out = {}
    for name in names:
        try:
            out.update(run_bench([name]))
        except Exception as exc:
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
print(json.dumps(out))
"""
"""Run in a fresh interpreter per round and revision: the figures of the `testbench` found first on sys.path."""


def _checkout(rev: str, folder: Path) -> str:
    """Extract revision `rev` of the git repository in the current folder into `folder` as an importable tree
    (the pyproject's package-dir mappings, e.g. `testbench.plant.fmus` = `fmus`, linked into place as a wheel
    would install them); returns the full commit id."""
    from testbench.errors import InputError

    def git(*args: str) -> bytes:
        done = subprocess.run(["git", *args], capture_output=True)
        if done.returncode:
            raise InputError(f"--against {rev}: git {' '.join(args)}: {done.stderr.decode().strip()}")
        return done.stdout

    commit = git("rev-parse", "--verify", "--end-of-options", f"{rev}^{{commit}}").decode().strip()
    with tarfile.open(fileobj=io.BytesIO(git("archive", "--format=tar", commit))) as tar:
        tar.extractall(folder, filter="data")
    pyproject = folder / "pyproject.toml"
    config = tomllib.loads(pyproject.read_text(encoding="utf-8")) if pyproject.exists() else {}
    for package, source in config.get("tool", {}).get("setuptools", {}).get("package-dir", {}).items():
        target = folder / package.replace(".", "/")
        if package and not target.exists():
            target.symlink_to((folder / source).resolve(), target_is_directory=True)
    return commit


def _measure(names: list[str], tree: Path | None) -> dict[str, Any]:
    """The figures measured in a fresh interpreter, of the `testbench` in `tree` (None: this one)."""
    env = dict(os.environ)
    first = tree if tree is not None else Path(__file__).resolve().parents[1]  # the folder holding `testbench`
    env["PYTHONPATH"] = os.pathsep.join([str(first), *filter(None, [env.get("PYTHONPATH")])])
    with tempfile.TemporaryDirectory() as tmp:  # a revision's bench may read paths relative to its checkout
        done = subprocess.run([sys.executable, "-c", _MEASURE, *names], cwd=tree or tmp, env=env,
                              capture_output=True, text=True)
    try:
        return json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        reason = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}, no output"])[-1]
        return {name: {"error": reason} for name in names}


def _median_leaves(values: list[Any]) -> Any:
    """The median over rounds of every number in same-shaped figures (an error or text: the first round's)."""
    import numpy as np

    first = values[0]
    if isinstance(first, dict) and "error" not in first and all(isinstance(v, dict) for v in values):
        return {key: _median_leaves([v.get(key) for v in values]) for key in first}
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return float(np.median(values))
    return first


def _ratio(this: Any, other: Any) -> Any:
    """this / other for every number the two share (the speed-up of a real-time factor, the cost of a time)."""
    if isinstance(this, dict) and isinstance(other, dict):
        shared = {key: _ratio(this[key], other[key]) for key in this if key in other}
        return {key: value for key, value in shared.items() if value is not None} or None
    if isinstance(this, (int, float)) and isinstance(other, (int, float)) and other:
        return this / other
    return None


def against(rev: str, names: Iterable[str] | None = None, rounds: int = 3) -> dict[str, Any]:
    """The figures (default `AGAINST_FIGURES`) of this testbench and of git revision `rev` (of the repository in
    the current folder, run with this interpreter and its packages), measured in alternating rounds (this, rev;
    then rev, this; ...) so load changes hit both alike: per figure the medians over the rounds and their
    ratio this / rev."""
    from testbench.errors import InputError

    wanted = list(names) if names else list(AGAINST_FIGURES)
    unknown = [n for n in wanted if n not in FIGURES or n == "cores"]
    if unknown:
        raise InputError(f"unknown figure(s) {', '.join(unknown)}; known: {', '.join(FIGURES)}")
    if rounds < 1:
        raise InputError(f"--rounds {rounds}: at least one round")
    samples: dict[str, list[dict[str, Any]]] = {"this": [], "against": []}
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        tree.mkdir()
        commit = _checkout(rev, tree)
        for k in range(rounds):
            order = [("this", None), ("against", tree)]
            for side, folder in order if k % 2 == 0 else reversed(order):
                samples[side].append(_measure(wanted, folder))
    this, other = (_median_leaves(samples[side]) for side in ("this", "against"))
    figures = {name: {"this": this.get(name), "against": other.get(name),
                      "ratio": _ratio(this.get(name), other.get(name))} for name in wanted}
    return {"against": {"rev": rev, "commit": commit}, "rounds": rounds, "figures": figures, "cores": cores()}


MARKDOWN_BEGIN = "<!-- testbench bench --markdown: begin (generated, do not edit) -->"
MARKDOWN_END = "<!-- testbench bench --markdown: end -->"
"""The markers of the block `write_markdown` replaces; the rest of the file is left as it is."""


def _cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo; elsewhere what `platform` knows)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine() -> dict[str, Any]:
    """Where and when figures are measured: UTC time, cores, CPU model, load average, Python and the versions of
    the libraries the closed loop runs on."""
    from importlib.metadata import PackageNotFoundError, version

    def of(package: str) -> str:
        try:
            return version(package)
        except PackageNotFoundError:
            return "not installed"

    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "cores": cores(), "cpu": _cpu_model(), "load_average": list(load) if load else None,
            "python": platform.python_version(), "platform": platform.platform(),
            "numpy": of("numpy"), "numba": of("numba"), "fmpy": of("fmpy"), "testbench": of("testbench")}


def _cell(value: Any, nested: bool = False) -> str:
    """A figure as table text: numbers to three significant digits, a figure's parts as `key value`, a part
    with parts of its own as `key: (key value, ...)`."""
    if isinstance(value, bool) or value is None or isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, dict):
        if "error" in value:
            return f"not measured ({value['error']})"
        parts = [f"{key}: ({_cell(item, True)})" if isinstance(item, dict) and "error" not in item
                 else f"{key} {_cell(item, True)}" for key, item in value.items()]
        return (", " if nested else "; ").join(parts)
    return str(value)


def markdown(figures: dict[str, Any], where: dict[str, Any], command: str) -> str:
    """The block `write_markdown` writes: how and where the figures were measured, then one row per figure."""
    load = where.get("load_average")
    rows = [f"Measured {where['date']} by `{command}` on {where['cpu']} ({where['cores']} cores"
            + (f", load average {load[0]:.2f}" if load else "") + f"), Python {where['python']}, numpy "
            f"{where['numpy']}, numba {where['numba']}, fmpy {where['fmpy']}, testbench {where['testbench']}.",
            "", "| figure | value | what |", "|---|---|---|"]
    for name, value in figures.items():
        rows.append(f"| `{name}` | {_cell(value).replace('|', '/')} | {FIGURES.get(name, '')} |")
    return "\n".join(rows)


def markdown_text(path: Path) -> str:
    """The Markdown file's text ('' for a missing file), checked for a complete generated block (checked before
    measuring: a bad file is an input error, not minutes of measurement lost)."""
    from testbench.errors import InputError

    try:
        text = path.read_text(encoding="utf-8") if path.exists() else ""
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the Markdown file: {exc}", file=str(path)) from None
    begin, end = text.find(MARKDOWN_BEGIN), text.find(MARKDOWN_END)
    if (begin < 0) != (end < 0) or end < begin:
        raise InputError(f"the generated block's markers are incomplete ({MARKDOWN_BEGIN!r} ... {MARKDOWN_END!r})",
                         file=str(path))
    return text


def write_markdown(path: Path, figures: dict[str, Any], command: str, where: dict[str, Any] | None = None) -> None:
    """Replace the generated block of the Markdown file `path` (between `MARKDOWN_BEGIN` and `MARKDOWN_END`)
    with these figures; a file without the block gets it at its end, a missing file is created."""
    from testbench.atomic import write_text

    text = markdown_text(path)
    block = f"{MARKDOWN_BEGIN}\n{markdown(figures, where or machine(), command)}\n{MARKDOWN_END}"
    begin, end = text.find(MARKDOWN_BEGIN), text.find(MARKDOWN_END)
    if begin < 0:
        text = (text.rstrip("\n") + "\n\n" if text.strip() else "") + block + "\n"
    else:
        text = text[:begin] + block + text[end + len(MARKDOWN_END):]
    write_text(path, text)
