"""The co-simulation master on the Python plant with scripted blocks."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.trace import COLUMNS


class _Echo:
    """A block whose info keys change over the run (one appears at step 2) and that fails at step `fail_at`."""

    preview = 1

    def __init__(self, kind: str, fail_at: int | None = None):
        self.kind, self.fail_at, self.k = kind, fail_at, 0
        self.info: dict[str, float] = {}

    def reset(self, seed, x0, u0):
        self.k = 0

    def make_step(self, *args):
        k, self.k = self.k, self.k + 1
        if k == self.fail_at:
            raise RuntimeError("block failed")
        self.info = {f"{self.kind}_k": float(k), **({f"{self.kind}_late": 10.0 * k} if k >= 2 else {})}
        if self.kind == "est":
            return np.array([args[0][0], np.nan, args[0][1]])
        if self.kind == "ref":
            return np.array([[1.0 + 0.1 * k, 0.0]])
        return np.array([0.01 * k, 0.5])


def test_master_collects_rows_and_info_columns_and_keeps_them_on_failure():
    """The master's trace: one row per step, info columns in the order first seen (NaN before a key appears),
    and on a failure the rows recorded before it, with the step and time in the message."""
    from testbench.plant.barc import BarcPlant
    from testbench.simulator import Loop, RunAborted, simulate

    def loop(fail_at=None):
        return Loop(plant=BarcPlant(initial={"vx": 1.0}), reference=_Echo("ref"), estimator=_Echo("est"),
                    controller=_Echo("ctrl", fail_at), noise_std={"vx": 0.0, "omega": 0.0})

    trace = simulate(loop(), 5, 1 / 30, np.random.default_rng(0))
    assert len(trace) == 5 and trace.columns == [*COLUMNS, "est_k", "ctrl_k", "ref_k", "est_late", "ctrl_late",
                                                 "ref_late"]
    np.testing.assert_array_equal(trace["ctrl_k"], np.arange(5.0))
    np.testing.assert_array_equal(trace["ref_late"], [np.nan, np.nan, 20.0, 30.0, 40.0])
    np.testing.assert_array_equal(trace["delta"], 0.01 * np.arange(5))
    np.testing.assert_array_equal(trace["vx_ref"], 1.0 + 0.1 * np.arange(5))
    assert np.array_equal(trace["vx_hat"], trace["vx_meas"]) and np.all(np.isnan(trace["vy_hat"]))
    assert np.all(trace["ctrl_time_s"] > 0) and np.all(trace["est_time_s"] > 0)
    with pytest.raises(RunAborted, match=r"RuntimeError: block failed \(step 3, t=0.100 s\)") as exc:
        simulate(loop(fail_at=3), 5, 1 / 30, np.random.default_rng(0))
    partial = exc.value.trace
    assert len(partial) == 3 and partial.columns == trace.columns
    np.testing.assert_array_equal(partial["vx"], trace["vx"][:3])
