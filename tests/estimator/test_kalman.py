"""EKF and UKF blocks against the BARC reference plant, and their failure paths."""
from __future__ import annotations

import numpy as np
import pytest
from estimator_data import NOISE_STD, Drive, inside, rmse, run

from testbench.blocks import BlockContext, check_block, resolve
from testbench.errors import InputError
from testbench.estimator.kalman import KalmanEstimator, KalmanSettings

KINDS = ("ekf", "ukf")


@pytest.mark.parametrize("kind", KINDS)
def test_nominal_estimates_vy_and_filters_the_measured_states(kind, nominal: Drive, estimates):
    est, infos = estimates(kind, "nominal")
    err = rmse(est, nominal.x)
    assert err[1] < 1e-3
    assert err[0] < 1.2 * NOISE_STD[0] and err[2] < 1.2 * NOISE_STD[1]
    assert inside(est) and sum(i["kf_failed"] + i["kf_clipped"] for i in infos) == 0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("case, vy_limit", [("noisy", 5e-3), ("mismatch", 0.02)])
def test_noisy_and_mismatched_plant_stay_bounded(kind, case, vy_limit, request, estimates):
    data: Drive = request.getfixturevalue(case)
    est, infos = estimates(kind, case)
    assert inside(est)
    assert rmse(est, data.x)[1] < vy_limit
    assert sum(i["kf_failed"] for i in infos) == 0


def test_ekf_and_ukf_agree(nominal: Drive, estimates):
    """Two different approximations of the same filter: close on smooth driving."""
    ekf, ukf = (estimates(kind, "nominal")[0] for kind in KINDS)
    assert rmse(ekf, ukf)[1] < 1e-4


@pytest.mark.parametrize("kind", KINDS)
def test_ts_model(kind, ts_model, nominal: Drive):
    est, infos = run(KalmanEstimator(ts_model, unscented=kind == "ukf"), nominal)
    assert rmse(est, nominal.x)[1] < 5e-3
    assert inside(est) and sum(i["kf_failed"] for i in infos) == 0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("bad", [[np.nan, 0.3], [50.0, -30.0]], ids=["nan", "impossible"])
def test_bad_measurement_skips_the_update(kind, bad, physics, nominal: Drive):
    k_bad, steps = 20, 40
    short = Drive(nominal.x[:steps], nominal.u[:steps], nominal.y[:steps].copy())
    short.y[k_bad] = bad
    kf = KalmanEstimator(physics, unscented=kind == "ukf")
    est, infos = run(kf, short)
    failed = [i["kf_failed"] for i in infos]
    assert failed[k_bad] == 1 and sum(failed) == 1
    assert inside(est)
    assert np.abs(est[k_bad:] - short.x[k_bad:])[:, 1].max() < 1e-3  # a prediction step, then back on track


@pytest.mark.parametrize("kind", KINDS)
def test_check_block_and_factory(kind):
    kf = resolve("estimator", kind)({"type": kind, "model": "physics", "q_std": [1e-3, 1e-3, 1e-3]}, BlockContext())
    assert isinstance(kf, KalmanEstimator) and kf.unscented == (kind == "ukf")
    check_block(kf, "estimator")
    assert set(kf.info) == {"kf_failed", "kf_clipped"}


@pytest.mark.parametrize("bad", [{"q_std": [1.0, 2.0]}, {"r_std": [0.0, 1e-3]}, {"model": "exact"}, {"alpha": -1},
                                 {"p0": 1}])
def test_bad_settings_are_input_errors(bad):
    with pytest.raises(InputError):
        resolve("estimator", "ekf")({"type": "ekf", "model": "physics", **bad}, BlockContext())


def test_settings_default_to_the_paper_noise():
    assert KalmanSettings().r_std == pytest.approx(tuple(NOISE_STD))
