"""Fixtures of the estimator tests: plant runs (nominal, noisy, mismatched) and the physics model."""
from __future__ import annotations

import pytest
from estimator_data import Drive, drive, run

from testbench.envelope import STEP
from testbench.estimator.kalman import KalmanEstimator
from testbench.estimator.mhe import TSMHE
from testbench.model.physics import PhysicsModel
from testbench.plant.barc import BarcParameters


@pytest.fixture(scope="session")
def nominal() -> Drive:
    return drive()


@pytest.fixture(scope="session")
def noisy() -> Drive:
    """Measurement noise variances x100."""
    return drive(noise_scale=100.0, seed=1)


@pytest.fixture(scope="session")
def mismatch() -> Drive:
    """The plant's mu and m 20 % above the model's."""
    return drive(params=BarcParameters(mu=0.12, m=1.98 * 1.2), seed=2)


@pytest.fixture(scope="session")
def physics() -> PhysicsModel:
    """The plant's equations with 8 RK4 sub-steps per step instead of the plant's 34: 4x faster, one-step error
    below 1e-6 m/s and 7e-6 rad/s on these drives (far below the noise)."""
    return PhysicsModel(BarcParameters(max_internal_step=STEP / 8))


@pytest.fixture(scope="session")
def estimates(physics, nominal, noisy, mismatch):
    """`get(kind, case)`: estimates and infos of `mhe`/`ekf`/`ukf` (physics model, defaults) on a drive, cached."""
    drives = {"nominal": nominal, "noisy": noisy, "mismatch": mismatch}
    blocks = {"mhe": lambda: TSMHE(physics), "ekf": lambda: KalmanEstimator(physics),
              "ukf": lambda: KalmanEstimator(physics, unscented=True)}
    cache: dict[tuple[str, str], tuple] = {}

    def get(kind: str, case: str):
        if (kind, case) not in cache:
            cache[kind, case] = run(blocks[kind](), drives[case])
        return cache[kind, case]

    return get


@pytest.fixture(scope="session")
def ts_model():
    """The TS model shipped in `models/` (the tests on it skip until it exists)."""
    from testbench.model.tsmodel import TSModel
    from testbench.resources import shipped_model_path

    if not shipped_model_path().exists():
        pytest.skip(f"no TS model at {shipped_model_path()}")
    return TSModel.load(shipped_model_path())
