"""Shared fixtures of the report tests: a results folder of simulated BARC runs (scenarios, a comparison group,
a baseline regression, a track run and a 6-run sweep); made from it, a 200-run sweep folder, a sweep whose heat
map is wider than the page, runs with long names and a results root with a one-run history; a 2000-run sweep
folder made from real runs, and the page of a small real identification."""
from __future__ import annotations

import copy
import io
import itertools
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from report_fixtures import PARAMS, SWEEP_BASE, build_results

from testbench.atomic import write_json
from testbench.history import HISTORY_FILE, append_run
from testbench.metrics import check_criteria
from testbench.model.anfis import AnfisSettings
from testbench.identify import IdentifySettings, identify
from testbench.plant.barc import BarcPlant
from testbench.report import write_report
from testbench.results import RunRecord, Status
from testbench.scenario import expand, load_scenario
from testbench.suite import SuiteFiles, run_suite
from testbench.report.identification import write_identification_report

LARGE_SWEEP = "big_sweep"
LARGE_RUNS = 200


@pytest.fixture(scope="session")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """(results folder with index.html written, summary records)."""
    out = tmp_path_factory.mktemp("results")
    summary = build_results(out, duration=120.0)
    write_report(out)
    return out, summary


@pytest.fixture(scope="session")
def large_sweep(results, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """A folder with a 200-run sweep and one scenario, made from the fixture's runs: run i reuses the trace of
    sweep run i % 6 (hard links) with its metrics scaled by a run-dependent factor and checked again."""
    src, summary = results
    out = tmp_path_factory.mktemp("large")
    runs = [r for r in summary if (r.get("sweep") or {}).get("base") == SWEEP_BASE]
    rng = np.random.default_rng(7)
    records = [copy.deepcopy(summary[0])]
    (out / records[0]["scenario"]).mkdir()
    for file in ("trace.csv", "metrics.json"):
        os.link(src / records[0]["scenario"] / file, out / records[0]["scenario"] / file)
    for i in range(LARGE_RUNS):
        rec = copy.deepcopy(runs[i % len(runs)])
        name = f"{LARGE_SWEEP}--{i:03d}"
        scale = float(rng.uniform(0.5, 2.0))
        for key in ("rmse_vx", "rmse_omega", "rmse_vy_hat"):
            rec["metrics"][key] *= scale
        for check in rec["checks"]:
            check["value"] = rec["metrics"][check["metric"]]
            check["passed"] = check["value"] <= check["limit"]
        rec.update(scenario=name, status="passed" if all(c["passed"] for c in rec["checks"]) else "failed",
                   sweep={"base": LARGE_SWEEP, "index": i, "repetition": i % 2,
                          "point": {"estimator.d": round(6.0 + 0.02 * (i // 2), 2), "label": f"<p{i}>"}})
        folder = out / name
        folder.mkdir()
        os.link(src / runs[i % len(runs)]["scenario"] / "trace.csv", folder / "trace.csv")
        (folder / "metrics.json").write_text(json.dumps(rec))
        records.append(rec)
    (out / "summary.json").write_text(json.dumps(records))
    write_report(out)
    return out, records


def _copy_run(src: Path, out: Path, rec: dict) -> None:
    """The folder of run `rec` in `out`: hard links to the files of run folder `src` (its trace, baseline,
    track), and rec as its metrics.json."""
    dst = out / rec["scenario"]
    dst.mkdir()
    for file in src.iterdir():
        if file.is_file() and file.name != "metrics.json":
            os.link(file, dst / file.name)
    (dst / "metrics.json").write_text(json.dumps(rec))


WIDE_SWEEP = "wide"
WIDE_ROWS = [0.05, 0.1, 0.15]
WIDE_COLUMNS = [round(0.01 * j, 2) for j in range(24)]
WIDE_LIMIT = 0.0315
"""A 3 x 24 sweep whose rmse_omega, 0.01 * (1 + j / 10) in column j, fails its limit in the last two columns."""


@pytest.fixture(scope="session")
def wide_sweep(results, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a 72-run sweep over two keys (a heat map of 24 columns), made from the fixture's sweep runs
    (run i reuses the trace of sweep run i % 6), its rmse_omega failing only in the last two columns."""
    src, summary = results
    runs = [r for r in summary if (r.get("sweep") or {}).get("base") == SWEEP_BASE]
    out = tmp_path_factory.mktemp("wide")
    records = []
    for i, (mu, gain) in enumerate(itertools.product(WIDE_ROWS, WIDE_COLUMNS)):
        rec = copy.deepcopy(runs[i % len(runs)])
        value = 0.01 * (1 + WIDE_COLUMNS.index(gain) / 10)
        rec["metrics"]["rmse_omega"] = value
        rec["checks"] = [{"metric": "rmse_omega", "op": "<=", "limit": WIDE_LIMIT, "value": value,
                          "passed": value <= WIDE_LIMIT}]
        rec.update(scenario=f"{WIDE_SWEEP}--{i:03d}", status="passed" if value <= WIDE_LIMIT else "failed",
                   sweep={"base": WIDE_SWEEP, "index": i, "repetition": 0,
                          "point": {"plant.parameters.mu": mu, "controller.kp_yaw": gain}})
        _copy_run(src / runs[i % len(runs)]["scenario"], out, rec)
        records.append(rec)
    (out / "summary.json").write_text(json.dumps(records))
    write_report(out)
    return out


LONG_NAMES = {
    "open_loop_steering_steps": "openloopsteeringstepswithaverylongnamethathasnoseparatorsatall",
    "pi_tracking_observer": "pi_tracking_with_the_vy_observer_and_an_inexactmodelofthetyreforces_a",
    "pi_tracking_exact_observer": "pi_tracking_with_the_vy_observer_and_an_exactmodelofthetyreforces-b",
}
"""Scenarios of the fixture under long names: one word of 62 letters; words of 30 and 28 between separators."""


@pytest.fixture(scope="session")
def long_names(results, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with three of the fixture's runs (two of them a comparison group) renamed to `LONG_NAMES`."""
    src, summary = results
    out = tmp_path_factory.mktemp("long")
    records = []
    for rec in summary:
        if rec["scenario"] in LONG_NAMES:
            renamed = {**copy.deepcopy(rec), "scenario": LONG_NAMES[rec["scenario"]]}
            _copy_run(src / rec["scenario"], out, renamed)
            records.append(renamed)
    (out / "summary.json").write_text(json.dumps(records))
    write_report(out)
    return out


@pytest.fixture(scope="session")
def one_run_history(results, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder (one of the fixture's runs) in a results root whose history holds that one run."""
    src, summary = results
    root = tmp_path_factory.mktemp("root")
    out = root / "only"
    out.mkdir()
    rec = summary[0]
    _copy_run(src / rec["scenario"], out, rec)
    (out / "summary.json").write_text(json.dumps([rec]))
    append_run(root / HISTORY_FILE, out, [RunRecord.from_json(rec)])
    write_report(out)
    return out


@pytest.fixture(scope="session")
def identification(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """(identification.html, report) of a real but tiny identification: 5 excitation runs of 40 steps on the
    reference plant, 2 epochs per method (both methods). The model is poor; the page is what is tested."""
    settings = IdentifySettings(trajectories=5, steps=40, horizon=10, anfis=AnfisSettings(epochs=2),
                                compare_methods=True, compare_epochs=2)
    _, report = identify(settings, plant=lambda: BarcPlant(PARAMS),
                         plant_info={"kind": "reference", "file": "barc.py <reference>"})
    path = write_identification_report(report, tmp_path_factory.mktemp("identification") / "identification.html")
    return path, report


HUGE_SWEEP = "huge"
HUGE_MUS = [0.05, 0.06, 0.07, 0.08, 0.09, 0.10, 0.11, 0.12, 0.13, 0.14]
HUGE_SCALES = [1.0, 10.0, 100.0, 1000.0]
HUGE_SEEDS = 50
"""A 2000-run sweep: 10 friction values x 4 noise scales x 50 seeds."""


@pytest.fixture(scope="session")
def huge_sweep(tmp_path_factory: pytest.TempPathFactory, barc_fmu) -> tuple[Path, list[str], float]:
    """(folder, run names, report seconds) of a 2000-run sweep as `testbench run` writes it, made cheaply: 8
    real runs of the sweep's scenario on the BARC FMU (the suite's own runner and writers), then every run of the
    2000 written by the same writers from the real run of its friction and noise (its metrics scaled by a
    seed-dependent factor and its criteria checked again; its trace.csv a hard link of that run's)."""
    real = tmp_path_factory.mktemp("huge-real")
    out = tmp_path_factory.mktemp("huge")
    spec = {"name": HUGE_SWEEP, "duration": 5.0, "seed": 3, "plant": {"initial": {"vx": 1.0}},
            "reference": {"type": "signals", "vx": 1.3, "omega": {"type": "sine", "amplitude": 0.5, "frequency": 0.3}},
            "controller": {"type": "pi"}, "criteria": {"rmse_vx": {"max": 0.02}, "rmse_omega": {"max": 0.05}},
            "sweep": {"grid": {"plant.parameters.mu": HUGE_MUS, "noise.scale": HUGE_SCALES}, "seeds": HUGE_SEEDS}}
    runs = expand(load_scenario(spec))
    sources = {(sc.sweep_point["point"]["plant.parameters.mu"], sc.sweep_point["point"]["noise.scale"]): sc
               for sc in runs if sc.sweep_point["repetition"] == 0 and
               sc.sweep_point["point"]["plant.parameters.mu"] in (0.05, 0.14)}
    done = {r.scenario: r for r in run_suite(list(sources.values()), real, executor="inline", log=io.StringIO())}
    rng = np.random.default_rng(11)
    files = SuiteFiles(out)
    for i, sc in enumerate(runs):
        point = sc.sweep_point["point"]
        mu = point["plant.parameters.mu"]
        source = sources[(0.05 if mu < 0.1 else 0.14, point["noise.scale"])]
        rec = done[source.name]
        metrics = dict(rec.metrics)
        for key in ("rmse_vx", "rmse_omega"):
            metrics[key] *= float(rng.uniform(0.5, 1.5)) * mu / 0.1
        checks = check_criteria(metrics, sc.criteria)
        meta = {**rec.meta, "seed": sc.seed, "sweep": sc.sweep_point}
        record = RunRecord(sc.name, Status.of(None, checks), None, metrics, checks, meta)
        folder = out / sc.name
        folder.mkdir()
        os.link(real / source.name / "trace.csv", folder / "trace.csv")
        files.add(i, record, write_json(folder / "metrics.json", record.to_json(), durable=False))
    files.write()
    started = time.perf_counter()
    write_report(out)
    return out, [sc.name for sc in runs], time.perf_counter() - started
