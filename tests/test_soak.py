"""Soak: a long sweep of short runs in one process keeps memory flat and produces every result."""
from __future__ import annotations

import json

from testbench.suite import run_suite
from testbench.scenario import expand, load_scenario


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096 / 2**20


def test_200_runs_memory_flat_all_results(barc_fmu, tmp_path):
    sweep = {"name": "soak", "duration": 0.5, "plant": {"initial": {"vx": 1.0}},
             "reference": {"type": "signals", "vx": 1.2, "omega": 0.3}, "controller": {"type": "pi"},
             "sweep": {"grid": {"plant.parameters.mu": [0.09, 0.1, 0.11, 0.12]}, "seeds": 50}}
    runs = expand(load_scenario(sweep))
    assert len(runs) == 200
    run_suite(runs[:40], tmp_path / "warm", executor="inline")  # warm-up: imports, caches, allocator pools
    before = rss_mb()
    results = run_suite(runs, tmp_path / "out", executor="inline")
    growth = rss_mb() - before
    assert [r.status for r in results] == ["passed"] * 200
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert len(summary) == 200 and all((tmp_path / "out" / r.name / "trace.csv").is_file() for r in runs)
    assert growth < 25, f"resident memory grew by {growth:.1f} MB over 200 runs"
