"""Shared fixtures of the test suite."""
from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def barc_fmu() -> Path:
    """The BARC plant FMU built from `fmus/barc/` (rebuilt only when its sources changed)."""
    from testbench.plant.fmu import default_fmu_path

    return default_fmu_path()
