"""Shared fixtures of the test suite."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# The property tests draw the same examples on every run (CI stays repeatable); HYPOTHESIS_PROFILE=explore draws
# new ones, to look for inputs nobody wrote down yet.
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.fixture(scope="session")
def barc_fmu() -> Path:
    """The BARC plant FMU built from `fmus/barc/` (rebuilt only when its sources changed)."""
    from testbench.plant.build import default_fmu_path

    return default_fmu_path()


@pytest.fixture(scope="session")
def shipped_model():
    """The TS model shipped with the package."""
    from testbench.model.tsmodel import TSModel
    from testbench.resources import shipped_model_path

    return TSModel.load(shipped_model_path())


@pytest.fixture(scope="session")
def fresh_data():
    """A plant data set the shipped model never saw (other seed): ARX fits on 'train', scores on 'test'."""
    from testbench.identify import IdentifySettings, generate_dataset

    return generate_dataset(IdentifySettings(seed=20240607, trajectories=60, split=(0.5, 0.1, 0.4)))
