"""`testbench bench`: the performance figures (docs/results.md), measured on this machine.

A benchmark, not a test: machines are shared and noisy, so every figure is a median (and p99) over many samples.
A figure that cannot be measured (e.g. its scenario does not exist yet) is reported as null with the reason.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from testbench.resources import examples

FIGURES = {
    "mpc_step_ms": "median and p99 of one TS-MPC call inside the closed loop of paper_racing [ms]",
    "mhe_step_ms": "the same for the TS-MHE [ms]",
    "fmu_step_us": "median and p99 of one set inputs + doStep + get outputs on the BARC FMU [us]",
    "fmu_kinds_step_us": "the same per FMU kind (FMI 2.0 / 3.0, model exchange: RK4 / CVode), side by side [us]",
    "closed_loop_realtime_factor": "simulated seconds of paper_racing per wall second, one process",
    "identify_s": "wall time of `testbench identify` [s]",
    "suite_s": "wall time of `testbench run` on the example suite with 1 and 2 jobs, and the speed-up [s]",
}
"""The figures `testbench bench` measures, with what each is (also its --help)."""


def _closed_loop() -> Any:
    from testbench.run import run_scenario

    return run_scenario(examples() / "paper_racing.yaml")


def _stats(values_s: np.ndarray, scale: float) -> dict[str, float]:
    values = values_s[np.isfinite(values_s)] * scale
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)), "samples": int(values.size)}


def fmu_step_us(steps: int = 20000) -> dict[str, float]:
    """Median round trip of set inputs + doStep + get outputs on the BARC FMU, in microseconds."""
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


FMU_KINDS = {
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


def _timed_command(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "testbench", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def identify_s() -> float:
    """Wall time of `testbench identify` (into a temporary file, the shipped model is left alone)."""
    with tempfile.TemporaryDirectory() as tmp:
        return _timed_command(["identify", "--out", str(Path(tmp) / "model.json"), "--report", tmp])


def suite_s() -> dict[str, float]:
    """Wall time of `testbench run` on the example suite with one and two worker processes, and the speed-up."""
    times = {}
    for jobs in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "testbench", "run", str(examples()), "--out", tmp, "--jobs", str(jobs)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
            times[f"jobs{jobs}"] = time.perf_counter() - start
    return {**times, "speedup": times["jobs1"] / times["jobs2"]}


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
        "suite_s": suite_s,
    }
    assert set(figures) == set(FIGURES)
    wanted = list(names) if names else list(figures)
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
