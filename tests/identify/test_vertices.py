"""The vertex constraint of identification: every vertex system contracts under the sampled gain in one metric,
so the polytopic LMI over the vertices is feasible, and the fit stays close to the unconstrained one (that the
whole pipeline is deterministic: tests/identify/test_identify.py)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from testbench.controller.mpc import PAPER_Q, PAPER_R
from testbench.controller.terminal import design_terminal
from testbench.model.lmi import sampled_models
from testbench.identify import IdentifySettings, generate_dataset
from testbench.identify.learn import _train
from testbench.identify.scoring import one_step_errors
from testbench.identify.vertices import constrain_vertices
from testbench.model.tsmodel import TSModel

CONTRACTION = 0.999


@pytest.fixture(scope="module")
def trained(barc_fmu):
    settings = IdentifySettings(trajectories=40, steps=250, seed=5)
    data = generate_dataset(settings)
    subs, _ = _train(data, settings, settings.anfis)
    model = TSModel.from_anfis(subs, change=True)
    a_s, b_s = sampled_models(model, linearization="blend")
    sampled = design_terminal((a_s, b_s), PAPER_Q, PAPER_R)
    args = (subs, True, sampled.K, a_s + b_s @ sampled.K, sampled.P, CONTRACTION)
    return data, model, sampled, args, constrain_vertices(*args)


def _contraction(model: TSModel, metric: np.ndarray, gain: np.ndarray) -> np.ndarray:
    a_v, b_v, _ = model.vertex_systems()
    root = scipy.linalg.sqrtm(metric).real
    return np.linalg.norm(root @ (a_v + b_v @ gain) @ np.linalg.inv(root), 2, axis=(1, 2))


def test_every_vertex_contracts_and_the_polytopic_lmi_is_feasible(trained):
    _, model, sampled, _, (subs, info) = trained
    constrained = TSModel.from_anfis(subs, change=True)
    metric = np.array(info["metric"])
    assert np.all(np.linalg.eigvalsh(metric) >= 1 - 1e-6)
    assert _contraction(constrained, metric, sampled.K).max() <= CONTRACTION + 1e-5
    assert _contraction(model, metric, sampled.K).max() > 1.0  # the unconstrained vertices do not
    assert info["vertex_contraction_unconstrained"] > 1.0 >= info["vertex_contraction"] - 1e-5
    a_v, b_v, _ = constrained.vertex_systems()
    design = design_terminal((a_v, b_v), PAPER_Q, PAPER_R)
    assert design.info["vertices"] == constrained.rules and design.info["max_decrease_eig"] < 0


def test_the_constrained_fit_stays_accurate(trained):
    data, model, _, _, (subs, _) = trained
    constrained = TSModel.from_anfis(subs, change=True)
    free, fit = one_step_errors(model.predict, data), one_step_errors(constrained.predict, data)
    for state in free:
        assert fit[state] <= 3.0 * free[state] + 0.5, (free, fit)


def test_needs_the_consequent_systems(trained):
    *_, args, _ = trained
    subs = [dataclasses.replace(s, consequents=None) for s in args[0]]
    with pytest.raises(ValueError, match="consequent systems"):
        constrain_vertices(subs, *args[1:])
