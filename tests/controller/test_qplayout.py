"""The MPC's QP layout: the named blocks tile the variables and the rows, and the MPC's matrices, bounds and
solver row selections follow them."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.controller.mpc import MPC, MPCSettings
from testbench.controller.qplayout import QPLayout
from testbench.model.physics import PhysicsModel
from testbench.plant.barc import BarcParameters

FAST = PhysicsModel(BarcParameters().with_values({"max_internal_step": 1.0 / 120.0}))


def _tiles(slices, total):
    """The slices, in order, cover 0..total without gap or overlap."""
    at = 0
    for part in slices:
        assert part.start == at, (part, at)
        at = part.stop
    return at == total


@pytest.mark.parametrize("terminal, lateral", [(True, True), (True, False), (False, True), (False, False)])
def test_the_blocks_tile_the_variables_and_rows(terminal, lateral):
    n_h = 6
    lay = QPLayout.of(n_h, terminal, lateral)
    variables = [lay.du, lay.env_slack, lay.term_slack, lay.lat_slack]
    assert _tiles([v for v in variables if v is not None], lay.n)
    assert lay.slack == slice(lay.du.stop, lay.n)
    groups = [lay.envelope, lay.terminal, lay.lateral]
    assert _tiles([lay.inputs] + [side for g in groups if g is not None for side in (g.upper, g.lower)], lay.rows)
    assert (lay.terminal is not None) == terminal and (lay.lateral is not None) == lateral
    # the sizes the MPC's docstring gives: n = 2N + 7 variables and 10N + 6 rows with every part
    assert lay.n == 2 * n_h + 3 + 3 * terminal + lateral
    assert lay.rows == 2 * n_h + 6 * n_h + 6 * terminal + 2 * n_h * lateral
    upper, lower = lay.bounded()
    assert upper.sum() == lower.sum() == 2 * n_h + (lay.rows - 2 * n_h) // 2


@pytest.mark.parametrize("lateral", [True, False])
def test_the_mpc_builds_its_qp_on_the_layout(lateral):
    """The constraint matrix [I; G] of a built MPC, read through the layout: inputs as running sums of du, each
    group's upper rows minus and lower rows plus its slacks, no slack elsewhere; after a step the envelope and
    terminal bounds are finite exactly on the sides the layout says."""
    mpc = MPC(FAST, MPCSettings(horizon=6, lateral=lateral))
    lay = mpc.layout
    assert lay.terminal is not None and (lay.lateral is not None) == lateral
    a_full = mpc._a_full
    np.testing.assert_array_equal(a_full[:lay.n], np.eye(lay.n))
    g = a_full[lay.n:]
    np.testing.assert_array_equal(g[lay.inputs, lay.du], np.kron(np.tril(np.ones((6, 6))), np.eye(2)))
    assert not g[lay.inputs, lay.slack].any()
    for rows, slack in lay.groups():
        width = slack.stop - slack.start
        per_row = np.tile(np.eye(width), ((rows.upper.stop - rows.upper.start) // width, 1))
        np.testing.assert_array_equal(g[rows.upper, slack], -per_row)
        np.testing.assert_array_equal(g[rows.lower, slack], per_row)
        others = np.ones(lay.n, dtype=bool)
        others[lay.du] = others[slack] = False
        assert not g[rows.span][:, others].any()
    ref = np.tile([1.2, 0.3], (mpc.preview, 1))
    if lateral:  # no lateral columns: the lateral bound stays free
        ref = np.hstack([ref, np.full((mpc.preview, 5), np.nan)])
    mpc.reset(0, np.array([1.0, 0.0, 0.0]), np.zeros(2))
    mpc.make_step(np.array([1.0, 0.0, 0.2]), ref)
    upper, lower = lay.bounded()
    finite_upper = np.abs(mpc._upper[lay.n:]) < 1e29
    finite_lower = np.abs(mpc._lower[lay.n:]) < 1e29
    fixed = np.ones(lay.rows, dtype=bool)
    if lay.lateral is not None:
        fixed[lay.lateral.span] = False  # set only while the lateral bound is active
        assert not finite_upper[lay.lateral.span].any() and not finite_lower[lay.lateral.span].any()
    np.testing.assert_array_equal(finite_upper[fixed], upper[fixed])
    np.testing.assert_array_equal(finite_lower[fixed], lower[fixed])
