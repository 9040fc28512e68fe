"""The `fmu` estimator: the BARC FMU as an open-loop model observer (driven by the previous input), wired through
the block's names, against the Python reference."""
from __future__ import annotations

import numpy as np

from testbench.blocks import BlockContext, resolve
from testbench.envelope import STEP
from testbench.plant.barc import BarcPlant


def test_barc_fmu_as_an_open_loop_observer_follows_the_model() -> None:
    """At step k the block sets u_{k-1} and reads the FMU's outputs, then steps it: its estimate at step k is the
    model driven by u_{-1} .. u_{k-2} (the FMU's outputs do not feed through from its inputs)."""
    estimator = resolve("estimator", "fmu")({
        "type": "fmu", "fmu": "BARC", "inputs": {"delta_prev": "delta", "a_prev": "a"},
        "outputs": {"vx_hat": "vx", "vy_hat": "vy", "omega_hat": "omega"}, "parameters": {"mu": 0.12}},
        BlockContext())
    estimator.reset(0, np.zeros(3), np.zeros(2))
    inputs = [np.array([0.1 * np.sin(0.2 * k), 1.0 + 0.5 * np.cos(0.1 * k)]) for k in range(90)]
    model = BarcPlant(params=BarcPlant().params.with_values({"mu": 0.12}))
    u_prev = np.zeros(2)
    for k, u in enumerate(inputs):
        x_hat = estimator.make_step(np.array([9.0, 9.0]), u_prev)  # the measurement is not wired: ignored
        np.testing.assert_allclose(x_hat, model.state[:3], atol=1e-12)
        model.do_step(k * STEP, STEP, u_prev)
        u_prev = u
    estimator.close()


def test_vy_hat_is_nan_where_the_fmu_has_no_output_for_it() -> None:
    estimator = resolve("estimator", "fmu")({
        "type": "fmu", "fmu": "BARC", "outputs": {"vx_hat": "vx", "omega_hat": "omega"}}, BlockContext())
    estimator.reset(0, np.zeros(3), np.zeros(2))
    x_hat = estimator.make_step(np.array([1.0, 0.0]), np.zeros(2))
    assert x_hat[0] == 1.0 and np.isnan(x_hat[1]) and x_hat[2] == 0.0
    estimator.close()
