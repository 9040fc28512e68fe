"""Shared fixtures of the test suite."""
from __future__ import annotations

from pathlib import Path

import pytest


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
