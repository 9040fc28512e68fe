"""Fixtures of the model tests: synthetic TS systems with known parameters and a fresh plant data set."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.model.anfis import Anfis, Grid
from testbench.model.tsmodel import TSModel

ZETA_LO = np.array([0.2, -0.14, -2.0, -0.249, -1.0])
ZETA_HI = np.array([2.6, 0.14, 2.0, 0.249, 4.0])


def random_anfis(rng: np.random.Generator, counts: tuple[int, ...] = (2,) * 5) -> Anfis:
    """An ANFIS with random (but sane) premises and consequents on the BARC scheduling range."""
    k = sum(counts)
    centres = np.concatenate([np.linspace(0.1, 0.9, n) if n > 1 else [0.5] for n in counts])
    return Anfis(lo=ZETA_LO, scale=ZETA_HI - ZETA_LO, counts=counts, a=rng.uniform(0.2, 0.8, k),
                 b=rng.uniform(1.0, 4.0, k), c=centres + rng.uniform(-0.1, 0.1, k),
                 theta=rng.normal(scale=0.3, size=(Grid(counts).rules, len(counts) + 1)),
                 theta_arx=np.zeros(len(counts) + 1))


def random_points(rng: np.random.Generator, n: int, widen: float = 0.0) -> np.ndarray:
    span = ZETA_HI - ZETA_LO
    return rng.uniform(ZETA_LO - widen * span, ZETA_HI + widen * span, (n, 5))


@pytest.fixture(scope="session")
def make_anfis():
    """`random_anfis` as a fixture (test modules cannot import conftest)."""
    return random_anfis


@pytest.fixture(scope="session")
def make_points():
    """`random_points` as a fixture."""
    return random_points


@pytest.fixture(scope="session")
def synthetic_subsystems() -> list[Anfis]:
    rng = np.random.default_rng(7)
    return [random_anfis(rng) for _ in range(3)]


@pytest.fixture(scope="session")
def synthetic_model(synthetic_subsystems) -> TSModel:
    return TSModel.from_anfis(synthetic_subsystems, change=True, provenance={"source": "synthetic"})
