"""The `fmu` controller: PI_Controller (the pi law in C) against the Python PI block, preview rows, names and
errors."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.blocks import BlockContext, resolve
from testbench.controller.fmu import preview_inputs
from testbench.errors import InputError, SimulationError


def _controller(**settings):
    return resolve("controller", "fmu")({"type": "fmu", "fmu": "PI_Controller", **settings}, BlockContext())


def test_pi_fmu_equals_the_python_pi_step_by_step() -> None:
    """Saturation, rate limits and anti-windup included: random estimates and references over 600 steps."""
    rng = np.random.default_rng(1)
    python = resolve("controller", "pi")({"type": "pi", "kp_speed": 3.0}, BlockContext())
    fmu = _controller(parameters={"kp_speed": 3.0})
    for block in (python, fmu):
        block.reset(0, np.array([1.0, 0.0, 0.0]), np.zeros(2))
    saturated, u_prev = 0, np.zeros(2)
    for _ in range(600):
        x_hat = np.array([rng.uniform(0.05, 2.5), np.nan, rng.uniform(-2, 2)])
        ref = np.array([[rng.uniform(0.5, 2.5), rng.uniform(-2, 2)]])
        u_py, u_fmu = python.make_step(x_hat, ref), fmu.make_step(x_hat, ref)
        np.testing.assert_array_equal(u_fmu, u_py)
        saturated += abs(u_py[0]) == 0.249 or np.any(np.isclose(np.abs(u_py - u_prev), [0.05, 0.5]))
        u_prev = u_py
    assert saturated > 300  # the input and rate bounds (and so the anti-windup) were exercised
    fmu.reset(0, np.zeros(3), np.zeros(2))  # reset: back to the start (integrators and previous output)
    python.reset(0, np.zeros(3), np.zeros(2))
    x_hat, ref = np.array([1.0, 0.0, 0.1]), np.array([[1.5, 0.3]])
    np.testing.assert_array_equal(fmu.make_step(x_hat, ref), python.make_step(x_hat, ref))
    fmu.close()


def test_preview_rows_follow_the_mapping() -> None:
    assert preview_inputs({}) == ("vx_ref", "omega_ref")
    assert preview_inputs({"vx_ref[2]": "v2", "vx_hat": "v"}) == (
        "vx_ref", "omega_ref", "vx_ref[1]", "omega_ref[1]", "vx_ref[2]", "omega_ref[2]")
    # the PI FMU reads row 2's speed as its reference: the preview is 3 rows and row 2 drives it
    fmu = _controller(inputs={"vx_ref[2]": "vx_ref"}, parameters={"da_max": 10.0})
    assert fmu.preview == 3
    fmu.reset(0, np.zeros(3), np.zeros(2))
    x_hat = np.array([1.0, 0.0, 0.0])
    slow = fmu.make_step(x_hat, np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]))
    fmu.reset(0, np.zeros(3), np.zeros(2))
    fast = fmu.make_step(x_hat, np.array([[1.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))
    assert fast[1] > slow[1]
    fmu.close()


def test_names_and_values_are_checked() -> None:
    with pytest.raises(InputError, match="unknown block input 'speed'") as err:
        _controller(inputs={"speed": "vx_hat"})
    assert err.value.key == "controller.inputs.speed"
    with pytest.raises(InputError, match="the FMU has no variable 'v_est'") as err:
        _controller(inputs={"vx_hat": "v_est"})
    assert err.value.key == "controller.inputs.vx_hat"
    with pytest.raises(InputError, match="no parameter 'gain'"):
        _controller(parameters={"gain": 1.0})
    with pytest.raises(InputError, match="sample_time > 0"):
        _controller(parameters={"sample_time": 0.0})
    with pytest.raises(InputError, match="no variable 'delta'"):  # BARC has inputs delta, a, not outputs
        resolve("controller", "fmu")({"type": "fmu", "fmu": "BARC_HiFi"}, BlockContext())
    with pytest.raises(InputError, match="no such file") as err:
        resolve("controller", "fmu")({"type": "fmu", "fmu": "missing.fmu"}, BlockContext())
    assert err.value.key == "controller.fmu"
    fmu = _controller()
    fmu.reset(0, np.zeros(3), np.zeros(2))
    with pytest.raises(SimulationError, match="non-finite"):
        fmu.make_step(np.array([np.nan, 0.0, 0.0]), np.array([[1.0, 0.0]]))
    fmu.close()
