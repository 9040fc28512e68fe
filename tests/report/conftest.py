"""Shared fixture of the report tests: one results folder of 4 simulated 120 s scenarios (+1 that errored)."""
from __future__ import annotations

from pathlib import Path

import pytest
from report_fixtures import build_results

from testbench.report import write_report


@pytest.fixture(scope="session")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """(results folder with index.html written, summary records)."""
    out = tmp_path_factory.mktemp("results")
    summary = build_results(out, duration=120.0)
    write_report(out)
    return out, summary
