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


class _Coast:
    """Reference, estimator and controller of a straight coast-down: zero inputs, the estimate is the measurement."""

    preview = 1
    info: dict[str, float] = {}

    def reset(self, seed, x0, u0):
        pass

    def make_step(self, first, second, n=None):
        if n is not None:  # reference: (t, plant, n)
            return np.zeros((n, 2))
        if np.ndim(second) == 2:  # controller: (x_hat, ref rows)
            return np.zeros(2)
        return np.array([first[0], np.nan, first[1]])  # estimator: (y, u_prev)


def test_stop_condition_ends_the_run_with_the_row_where_it_holds():
    """A coast-down on the Python plant: vx = 1 - mu g t; `vx < 0.5` holds first at the first row with vx < 0.5
    (t = 0.5097 s: row 16, t = 0.5333 s); with `hold: 0.1` three rows later; nothing is stepped after it."""
    import math

    from testbench.plant.barc import BarcParameters, BarcPlant
    from testbench.simulator import Loop, StopWhen, simulate

    def run(stop):
        loop = Loop(plant=BarcPlant(initial={"vx": 1.0}), reference=_Coast(), estimator=_Coast(),
                    controller=_Coast(), noise_std={}, open_loop=True)
        return simulate(loop, 60, 1 / 30, np.random.default_rng(0), stop=stop)

    first = math.ceil(0.5 / (BarcParameters().mu * BarcParameters().g) * 30)
    trace = run(StopWhen({"vx": (-math.inf, 0.5)}, time_after=0.2))
    assert len(trace) == first + 1 and trace["vx"][-1] < 0.5 <= trace["vx"][-2]
    assert len(run(StopWhen({"vx": (-math.inf, 0.5)}, hold=0.1))) == first + 4
    assert len(run(StopWhen({"vx": (-math.inf, 2.0)}, time_after=1.0))) == 31  # armed from t = 1 s: row 30
    assert len(run(StopWhen({"vx": (0.9, 2.0)}))) == 1  # inside the band at t = 0
    assert len(run(StopWhen({"vx_hat": (-math.inf, 0.5)}))) == first + 1  # any row signal, here the estimate
    assert len(run(StopWhen({"omega": (0.1, math.inf)}))) == 60  # never holds: the whole duration


def test_stop_condition_describes_itself_and_refuses_unknown_signals():
    import math

    from testbench.simulator import StopWhen

    assert StopWhen({"vx": (-math.inf, 0.05)}, time_after=2.0).describe() == "vx < 0.05 from t = 2 s"
    assert StopWhen({"vx": (1.9, 2.1), "omega": (-math.inf, 0.1)}, hold=1.0).describe() == \
        "1.9 < vx < 2.1 and omega < 0.1 for 1 s"
    with pytest.raises(ValueError, match="stop conditions need signals among vx, vy"):
        StopWhen({"speed": (0.0, 1.0)})


class _Columns:
    """A reference with named columns, or a controller asking for some (None: neither declares any)."""

    info: dict[str, float] = {}

    def __init__(self, columns=None, preview_columns=None):
        if columns is not None:
            self.columns = columns
        if preview_columns is not None:
            self.preview_columns = preview_columns
        self.preview, self.seen = 2, []

    def reset(self, seed, x0, u0):
        self.seen = []

    def make_step(self, *args):
        if hasattr(self, "columns"):  # the reference: row i, column j holds 10 i + j
            return np.add.outer(10.0 * np.arange(args[2]), np.arange(len(self.columns)))
        if len(args) == 2 and np.ndim(args[1]) == 2:  # the controller: remember what it got
            self.seen.append(np.array(args[1]))
            return np.array([0.0, 0.981])
        return np.array([1.0, 0.0, 0.0])  # an estimator


@pytest.mark.parametrize("source, wanted, expected", [
    (("vx_ref", "omega_ref", "ey", "kappa"), ("vx_ref", "omega_ref", "kappa", "ey_max"),
     [[0, 1, 3, np.nan], [10, 11, 13, np.nan]]),
    (None, ("vx_ref", "omega_ref", "ey"), None),  # a plain two-column source: NaN beyond
    (("vx_ref", "omega_ref", "ey"), None, [[0, 1, 2], [10, 11, 12]]),  # a plain controller: passed on as given
])
def test_the_controller_gets_its_preview_columns_by_name(source, wanted, expected):
    from testbench.plant.barc import BarcPlant
    from testbench.simulator import Loop, simulate

    class TwoColumns(_Columns):
        def make_step(self, *args):
            return np.add.outer(10.0 * np.arange(args[2]), np.arange(2))

    ref = _Columns(columns=source) if source else TwoColumns()
    ctrl = _Columns(preview_columns=wanted)
    simulate(Loop(BarcPlant(), ref, _Columns(), ctrl, {}), 3, 1 / 30, np.random.default_rng(0))
    if expected is None:
        expected = [[0, 1, np.nan], [10, 11, np.nan]]
    np.testing.assert_array_equal(ctrl.seen[0], np.array(expected, dtype=float))
