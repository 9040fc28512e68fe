"""Shared fixtures of the report tests: a results folder of simulated BARC runs (scenarios, a comparison group,
a baseline regression, a track run and a 6-run sweep), a 200-run sweep folder made from it, and the page of a
small real identification."""
from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest
from report_fixtures import PARAMS, SWEEP_BASE, build_results

from testbench.model.anfis import AnfisSettings
from testbench.identify import IdentifySettings, identify
from testbench.plant.barc import BarcPlant
from testbench.report import write_report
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
