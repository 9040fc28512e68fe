"""The shipped models/barc_ts.json meets the accuracy targets on a test set it has never seen."""
from __future__ import annotations

import numpy as np

from testbench.envelope import STATE_NAMES
from testbench.identify.scoring import fit_arx, linearization_errors, one_step_errors, open_loop_rmse
from testbench.model.physics import PhysicsModel
from testbench.model.tsmodel import FORMAT, TSModel
from testbench.resources import shipped_model_path

TARGET_ONE_STEP_PCT = {"vx": 1.0, "vy": 2.0, "omega": 2.0}


def test_one_step_errors_meet_the_targets(shipped_model, fresh_data):
    errors = one_step_errors(shipped_model.predict, fresh_data)
    for s in STATE_NAMES:
        assert errors[s] <= TARGET_ONE_STEP_PCT[s], errors


def test_open_loop_is_20_times_better_than_arx(shipped_model, fresh_data):
    horizon = 30
    ts = open_loop_rmse(shipped_model.predict, fresh_data, horizon)
    arx = open_loop_rmse(fit_arx(fresh_data), fresh_data, horizon)
    for s in STATE_NAMES:
        assert 20.0 * ts[s] <= arx[s], (ts, arx)


def test_open_loop_is_20_times_better_than_arx_on_another_excitation(shipped_model, fresh_data):
    """On independent runs of another excitation (`testbench.identify.retrain.held_out_settings`: slower steering,
    longer holds, another random stream) the shipped model keeps its 30-step lead over ARX on every state."""
    from dataclasses import replace

    from testbench.identify import IdentifySettings
    from testbench.identify.retrain import independent_dataset

    other = independent_dataset(replace(IdentifySettings(), trajectories=100))  # 20 runs: the test split's count
    arx = open_loop_rmse(fit_arx(fresh_data), other, 30)
    ts = open_loop_rmse(shipped_model.predict, other, 30)
    for s in STATE_NAMES:
        assert 20.0 * ts[s] <= arx[s], (ts, arx)


def test_blended_matrices_are_close_to_the_plant_linearization(shipped_model, fresh_data):
    """TS-MPC predicts with A(zeta), B(zeta): they must approximate the plant's local slopes, not only x+."""
    zeta, _ = fresh_data.pairs("test", measured=False)
    errors = linearization_errors(shipped_model, zeta[::50])
    assert errors["blended_vs_plant_jacobian"]["vy"] <= 20.0, errors
    assert errors["blended_vs_plant_jacobian"]["omega"] <= 20.0, errors
    b_mat = shipped_model.matrices(zeta[::50])[1]
    p_b = PhysicsModel().matrices(zeta[::50])[1]
    rel = np.sqrt(np.mean((b_mat[:, 2, 0] - p_b[:, 2, 0]) ** 2) / np.mean(p_b[:, 2, 0] ** 2))
    assert rel < 0.25  # d omega+/d delta, the steering authority the MPC sees


def test_file_is_complete_and_learned_on_the_fmu(shipped_model):
    doc_model = TSModel.load(shipped_model_path())
    assert doc_model.to_dict()["format"] == FORMAT
    prov = shipped_model.provenance
    assert prov["plant"]["kind"] == "fmu" and len(prov["plant"]["sha256"]) == 64
    assert prov["training"]["method"] == "lm" and prov["data"]["seed"] == 1
    assert shipped_model.counts == (2,) * 5 and shipped_model.rules == 32
    assert np.all(shipped_model.bounds[:, 0] < shipped_model.bounds[:, 1])
