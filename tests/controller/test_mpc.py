"""The MPC block: its QP against an independent uncondensed formulation, scheduling, solvers, bounds, failures."""
from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from testbench.blocks import BlockContext, check_block
from testbench.controller.mpc import MPC, MPCSettings, ltv_mpc, ts_mpc
from testbench.controller.terminal import TerminalIngredients
from testbench.envelope import BOUND_TOL, DU_MAX, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.errors import InputError
from testbench.model.physics import PhysicsModel
from testbench.plant.barc import BarcParameters

def BlendSettings(**kw):  # noqa: N802 - the QP-structure tests instantiate through model.matrices (the paper's form)
    return MPCSettings(linearization="blend", **kw)


# the reference equations with 4 RK4 sub-steps per 1/30 s step: the same physics, 8x cheaper to linearize
FAST = PhysicsModel(BarcParameters().with_values({"max_internal_step": 1.0 / 120.0}))
ZETA_LO, ZETA_HI = np.r_[X_MIN, U_MIN], np.r_[X_MAX, U_MAX]


class Recording:
    """A prediction model that records every scheduling batch given to `matrices`."""

    def __init__(self, model, terminal=None):
        self.model, self.step, self.terminal = model, model.step, terminal
        self.calls: list[np.ndarray] = []

    def predict(self, x, u):
        return self.model.predict(x, u)

    def matrices(self, zeta):
        self.calls.append(np.array(zeta, dtype=float))
        return self.model.matrices(zeta)

    def jacobian(self, x, u):
        return self.model.jacobian(x, u)


def _cases(n: int, seed: int = 0):
    """Random (x_hat, u_prev, ref) within the envelope and the paper's reference range."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = rng.uniform([0.6, -0.05, -1.2], [2.4, 0.05, 1.2])
        u0 = rng.uniform(0.8 * U_MIN, 0.8 * U_MAX)
        ref = np.column_stack([np.clip(x[0] + rng.uniform(-0.5, 0.5) + 0.02 * np.arange(7), 0.3, 2.7),
                               np.full(7, rng.uniform(-1.5, 1.5))])
        yield x, u0, ref


def _uncondensed(mpc: MPC, zeta: np.ndarray, x_hat: np.ndarray, u_prev: np.ndarray, ref: np.ndarray,
                 plain: bool = False) -> np.ndarray:
    """The module docstring's QP written out with states as variables (cvxpy + Clarabel): optimal u (N, 2). When
    the terminal set is out of reach (a terminal slack above 1e-6) the plain problem (P = Q, no terminal rows)."""
    import cvxpy as cp

    s, n_h = mpc.settings, mpc.settings.horizon
    a_m, b_m, c_v = mpc.model.model.matrices(zeta)
    # terminal target: r_N with the steady-state vy of the last stage's affine model (vy, delta, a unknown)
    i_a = np.eye(3) - a_m[-1]
    w = np.linalg.solve(np.column_stack([i_a[:, 1], -b_m[-1]]),
                        c_v[-1] - i_a[:, 0] * ref[n_h, 0] - i_a[:, 2] * ref[n_h, 1])
    x_s = np.array([ref[n_h, 0], np.clip(w[0], X_MIN[1], X_MAX[1]), ref[n_h, 1]])
    du = cp.Variable((n_h, 2))
    s_env, s_term = cp.Variable(3, nonneg=True), cp.Variable(3, nonneg=True)
    boxed = not plain and mpc.terminal is not None and not math.isinf(mpc.terminal.level)
    p_mat = mpc.terminal.P if mpc.terminal is not None and not plain else np.diag(mpc.Q)
    x, u, cost, cons = x_hat, u_prev, 0, []
    for i in range(n_h):
        u = u + du[i]
        cons += [cp.abs(du[i]) <= DU_MAX, u >= U_MIN, u <= U_MAX]
        cost += cp.quad_form(du[i], np.diag(mpc.R))
        x = a_m[i] @ x + b_m[i] @ u + c_v[i]
        cons += [x <= X_MAX + s_env, x >= X_MIN - s_env]
        if i < n_h - 1:
            cost += cp.quad_form(x - np.array([ref[i + 1, 0], 0.0, ref[i + 1, 1]]), np.diag(mpc.Q))
    cost += cp.quad_form(x - x_s, p_mat)
    slacks = [s_env]
    if boxed:
        cons += [cp.abs(x - x_s) <= mpc.terminal.box() + s_term]
        slacks.append(s_term)
    for sl in slacks:
        cost += s.soft_penalty * cp.sum(sl) + 1e-3 * s.soft_penalty * cp.sum_squares(sl)
    cp.Problem(cp.Minimize(cost), cons).solve(solver="CLARABEL")
    if boxed and s_term.value.max() > BOUND_TOL:
        return _uncondensed(mpc, zeta, x_hat, u_prev, ref, plain=True)
    return u_prev + np.cumsum(du.value, axis=0)


def _small_set() -> dict:
    """A stored terminal whose box (about +-0.05 m/s, +-0.07 rad/s) is active for most references."""
    design = TerminalIngredients(P=np.diag([8.4, 2.5, 0.47]), K=np.zeros((2, 3)), level=0.02, method="lmi")
    return {"blend": {"sampled": design.to_dict()}}


@pytest.mark.parametrize("terminal", ["dare", "none", "small-set"])
def test_qp_matches_an_independent_uncondensed_formulation(terminal):
    if terminal == "small-set":
        mpc = MPC(Recording(FAST, terminal=_small_set()), BlendSettings(terminal="sampled"))
    else:
        mpc = MPC(Recording(FAST), BlendSettings(terminal=terminal))
    slack = []
    for x, u0, ref in _cases(6, seed=1):
        mpc.reset(0, x, u0)
        mpc.model.calls.clear()
        u = mpc.make_step(x, ref)
        assert mpc.info["mpc_failed"] == 0.0
        slack.append(mpc.info["mpc_slack"])
        u_ref = _uncondensed(mpc, mpc.model.calls[0], x, np.clip(u0, U_MIN, U_MAX), ref)
        assert np.allclose(mpc.plan[1], u_ref, atol=1e-5), (mpc.plan[1], u_ref)
        assert np.allclose(u, u_ref[0], atol=1e-5)
    if terminal == "small-set":
        assert max(slack) > 1e-3  # the soft terminal rows (and their L1 + L2 penalty) were exercised


def test_terminal_set_constraint_is_enforced_when_reachable():
    mpc = MPC(FAST, BlendSettings(terminal="dare"))
    assert mpc.terminal_method == "dare" and np.all(np.isfinite(mpc.terminal.box()))
    x, ref = np.array([1.2, 0.0, 0.0]), np.tile([1.3, 0.2], (7, 1))
    mpc.reset(0, x, np.array([0.0, 1.0]))
    mpc.make_step(x, ref)
    x_n = mpc.plan[0][-1]
    assert mpc.info["mpc_slack"] < 1e-9
    assert np.all(np.abs(x_n[[0, 2]] - ref[-1]) <= mpc.terminal.box()[[0, 2]] + 1e-9)


def test_a_terminal_set_out_of_reach_gives_the_plain_problem_until_its_plan_reaches_the_set(shipped_model):
    """The launch's hand-over: from 0.17 m/s to a 2 m/s reference the horizon cannot bring vx within the terminal
    box (a is at its bound). The set's exact penalty priced the missing speed at rho per m/s and the plan steered
    three rate steps for the little speed the model's lateral coupling gives; the plain problem (P = Q, no
    terminal rows) drives straight. Plain until the plain plan ends inside the box, then the terminal set again."""
    mpc, plain = MPC(shipped_model, MPCSettings()), MPC(shipped_model, MPCSettings(terminal="none"))
    x, u0, ref = np.array([0.1686, 0.0, -0.0002]), np.array([0.0, 3.0]), np.tile([2.0, 0.0], (7, 1))
    for block in (mpc, plain):
        block.reset(0, x, u0)
    gaps, inside = [], []
    for _ in range(40):
        u = mpc.make_step(x, ref)
        u_plain = plain.make_step(x, ref)
        gaps.append(mpc.info["mpc_slack"])
        x_n = mpc.plan[0][-1]
        inside.append(bool(np.all(np.abs(x_n - [2.0, x_n[1], 0.0]) <= mpc._box + 1e-9)))
        assert np.abs(mpc.plan[1][:, 0]).max() < 0.02  # no steering planned (three rate steps before)
        if gaps[-1] > 0.0:  # out of reach: the plain problem, the same as terminal "none" from the same state
            np.testing.assert_allclose(mpc.plan[1], plain.plan[1], atol=1e-7)
            np.testing.assert_allclose(u, u_plain, atol=1e-7)
        x = mpc.plan[0][1]  # the model's own next state
    assert gaps[0] > 1.0  # 2 - 0.76 m/s reachable, minus the box's 0.155
    first_reached = gaps.index(0.0)
    assert 5 < first_reached < 20 and all(g == 0.0 for g in gaps[first_reached:])
    assert all(inside[first_reached:])  # with the set reached, the terminal box holds again
    assert not np.allclose(mpc.plan[1], plain.plan[1], atol=1e-4)  # and the problem is the one with P again


def test_plan_is_the_affine_rollout_and_scheduling_follows_the_docstring():
    mpc = MPC(Recording(FAST), BlendSettings())
    n_h = mpc.settings.horizon
    x, u0 = np.array([1.0, 0.02, 0.3]), np.array([0.05, 1.0])
    ref = np.column_stack([np.linspace(1.1, 1.4, 7), np.linspace(0.4, 0.8, 7)])
    mpc.reset(0, x, u0)
    mpc.model.calls.clear()
    mpc.make_step(x, ref)
    (zeta,) = mpc.model.calls
    # first call: x_hat at i = 0, then the references with vy_hat; the last input held
    expect = np.column_stack([ref[:n_h, 0], np.full(n_h, x[1]), ref[:n_h, 1], np.tile(u0, (n_h, 1))])
    expect[0, :3] = x
    assert np.allclose(zeta, expect)
    plan_x, plan_u = mpc.plan
    a_m, b_m, c_v = FAST.matrices(zeta)
    rollout = np.einsum("nij,nj->ni", a_m, plan_x[:-1]) + np.einsum("nij,nj->ni", b_m, plan_u) + c_v
    assert np.allclose(plan_x[1:], rollout, atol=1e-12)
    assert np.allclose(plan_x[0], x)
    # next call: the previous plan shifted by one step (last state and input held), x_hat at i = 0
    x2 = FAST.predict(x, plan_u[0])
    mpc.model.calls.clear()
    mpc.make_step(x2, ref)
    (zeta2,) = mpc.model.calls
    shifted = np.column_stack([plan_x[1:], np.vstack([plan_u[1:], plan_u[-1:]])])
    shifted[0, :3] = x2
    assert np.allclose(zeta2, np.clip(shifted, ZETA_LO, ZETA_HI))


@pytest.mark.parametrize("side", ["low", "high"])
def test_scheduling_is_clipped_into_the_envelope(side):
    mpc = MPC(Recording(FAST), BlendSettings())
    x = np.array([0.12, 0.2, 2.5]) if side == "high" else np.array([0.07, -0.2, -2.5])  # outside the envelope
    ref = np.tile([3.5, 0.0] if side == "high" else [0.05, 0.0], (7, 1))
    mpc.reset(0, x, np.zeros(2))
    mpc.model.calls.clear()
    mpc.make_step(x, ref)
    zeta = mpc.model.calls[0]
    assert np.all(zeta >= ZETA_LO) and np.all(zeta <= ZETA_HI)
    bound = X_MAX if side == "high" else X_MIN
    assert np.array_equal(zeta[0, 1:3], bound[1:]) and np.all(zeta[1:, 0] == bound[0])


def test_reschedule_resolves_on_the_new_plan():
    mpc = MPC(Recording(FAST), BlendSettings(reschedule=1))
    x, ref = np.array([1.0, 0.0, 0.0]), np.tile([1.5, 0.8], (7, 1))
    mpc.reset(0, x, np.array([0.0, 1.0]))
    mpc.model.calls.clear()
    u = mpc.make_step(x, ref)
    first, second = mpc.model.calls
    assert not np.allclose(first, second)
    plan_x, plan_u = mpc.plan
    a_m, b_m, c_v = FAST.matrices(second)
    rollout = np.einsum("nij,nj->ni", a_m, plan_x[:-1]) + np.einsum("nij,nj->ni", b_m, plan_u) + c_v
    assert np.allclose(plan_x[1:], rollout, atol=1e-12)
    # the second scheduling is the first solution's own plan [x_i, u_i]
    single = MPC(FAST, BlendSettings())
    single.reset(0, x, np.array([0.0, 1.0]))
    single.make_step(x, ref)
    first_plan = np.column_stack([single.plan[0][:-1], single.plan[1]])
    assert np.allclose(second, np.clip(first_plan, ZETA_LO, ZETA_HI), atol=1e-9)
    assert np.all(np.abs(u - np.array([0.0, 1.0])) <= DU_MAX + BOUND_TOL)


def _ts_model_with_input_mfs():
    """A TS model whose rules differ in C along the delta MFs: the MFs carry part of the steering effect."""
    from testbench.model.tsmodel import TSModel

    a_m, b_m, c_v = FAST.matrices(np.array([1.4, 0.0, 0.0, 0.0, 0.981]))
    lo, hi = np.r_[X_MIN, U_MIN], np.r_[X_MAX, U_MAX]
    rules = np.arange(32)
    delta_mf = (rules // 2) % 2  # rule order: last variable fastest, delta is the 4th of 5
    c_rules = c_v[:, None] + np.outer([0.0, 0.02, 0.2], 2.0 * delta_mf - 1.0)
    return TSModel(counts=(2,) * 5, mf_a=np.tile(np.repeat((hi - lo) / 2, 2), (3, 1)), mf_b=np.full((3, 10), 2.0),
                   mf_c=np.tile(np.ravel(np.column_stack([lo, hi])), (3, 1)),
                   A_vertices=np.repeat(a_m[:, None, :], 32, axis=1), B_vertices=np.repeat(b_m[:, None, :], 32, axis=1),
                   C_vertices=c_rules, bounds=np.column_stack([lo, hi]))


def test_taylor_linearization_uses_the_models_own_sensitivity():
    ts = _ts_model_with_input_mfs()
    mpc = MPC(Recording(ts), MPCSettings(linearization="taylor", terminal="none"))
    x, u0, ref = np.array([1.2, 0.0, 0.1]), np.array([0.02, 1.0]), np.tile([1.3, 0.4], (7, 1))
    mpc.reset(0, x, u0)
    mpc.model.calls.clear()
    mpc.make_step(x, ref)
    assert mpc.model.calls == []  # matrices() is not used
    zeta = np.column_stack([np.column_stack([ref[:6, 0], np.zeros(6), ref[:6, 1]]), np.tile(u0, (6, 1))])
    zeta[0, :3] = x
    a_m, b_m = ts.jacobian(zeta[:, :3], zeta[:, 3:])
    c_v = ts.predict(zeta[:, :3], zeta[:, 3:]) - np.einsum("nij,nj->ni", a_m, zeta[:, :3]) \
        - np.einsum("nij,nj->ni", b_m, zeta[:, 3:])
    plan_x, plan_u = mpc.plan
    rollout = np.einsum("nij,nj->ni", a_m, plan_x[:-1]) + np.einsum("nij,nj->ni", b_m, plan_u) + c_v
    assert np.allclose(plan_x[1:], rollout, atol=1e-12)
    _, b_blend, _ = ts.matrices(zeta)
    assert np.abs(b_blend[:, 2, 0] - b_m[:, 2, 0]).min() > 0.1  # the two readings really differ here


def test_terminal_vy_is_the_steady_state_of_the_affine_model():
    rng = np.random.default_rng(4)
    mpc = MPC(FAST, BlendSettings())
    for _ in range(20):
        a_m, b_m, c_v = rng.normal(size=(3, 3)) * 0.3, rng.normal(size=(3, 2)), rng.normal(size=3) * 0.01
        vx, om = rng.uniform(0.5, 2.5), rng.uniform(-1, 1)
        i_a = np.eye(3) - a_m
        w = np.linalg.solve(np.column_stack([i_a[:, 1], -b_m]), c_v - i_a[:, 0] * vx - i_a[:, 2] * om)
        x_s, u_s = np.array([vx, w[0], om]), w[1:]
        assert np.allclose(a_m @ x_s + b_m @ u_s + c_v, x_s)
        assert mpc._terminal_vy(a_m, b_m, c_v, vx, om) == pytest.approx(np.clip(w[0], X_MIN[1], X_MAX[1]))


def test_daqp_shortcut_returns_daqps_solution_and_defers_when_a_constraint_is_active():
    """The `daqp` back-end's unconstrained step (no constraint active, slacks at 0) must give daqp's own
    optimum on every QP it accepts, and hand the others (active rate, input or envelope rows) to daqp."""
    import daqp

    mpc = MPC(FAST, BlendSettings())
    nd = 2 * mpc.settings.horizon
    backend, qps = mpc._backend, []

    def recording(H, f, G, lower, upper, z0):
        z = backend(H, f, G, lower, upper, z0)
        qps.append(tuple(np.array(a) for a in (H, f, G, lower, upper)) + (z,))
        return z

    mpc._backend = recording
    for x, u0, ref in _cases(10, seed=6):
        calm = np.column_stack([np.full(7, x[0]), np.full(7, x[2])])  # hold the state: nothing binds
        for r in (ref, calm):
            mpc.reset(0, x, u0)
            for _ in range(3):
                mpc.make_step(x, r)
    free = 0
    for H, f, G, lower, upper, z in qps:
        expected, _, flag, _ = daqp.solve(H, f, G, upper, lower)
        assert flag == 1 and np.allclose(z, expected, atol=1e-9, rtol=0)
        x = np.linalg.solve(H[:nd, :nd], -f[:nd])
        rows = np.vstack([np.eye(len(f)), G])[:, :nd] @ x
        free += bool(np.all(rows >= lower) and np.all(rows <= upper))
    assert 0 < free < len(qps)  # both paths were taken


SOLVERS = {
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200000},
    "osqp-native": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200000},
    "clarabel": {},
    "proxqp": {"eps_abs": 1e-9},
}


@pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")
@pytest.mark.parametrize("solver", list(SOLVERS))
def test_solvers_agree_with_daqp(solver):
    import qpsolvers

    if solver not in ("osqp-native", *qpsolvers.available_solvers):
        pytest.skip(f"{solver} is not installed")
    reference = MPC(FAST, BlendSettings(solver="daqp"))
    other = MPC(FAST, BlendSettings(solver=solver, solver_options=SOLVERS[solver]))
    for x, u0, ref in _cases(8, seed=2):
        for mpc in (reference, other):
            mpc.reset(0, x, u0)
        for _ in range(3):  # the first step and two warm-started, plan-scheduled ones
            u_ref, u = reference.make_step(x, ref), other.make_step(x, ref)
            assert other.info["mpc_failed"] == 0.0
            assert np.allclose(u, u_ref, atol=1e-5), (solver, u, u_ref)
            assert np.allclose(other.plan[1], reference.plan[1], atol=1e-5)


def test_default_osqp_native_tolerances_respect_the_rate_bounds():
    mpc = MPC(FAST, BlendSettings(solver="osqp-native"))
    for x, u0, ref in _cases(6, seed=3):
        mpc.reset(0, x, u0)
        u_prev = np.clip(u0, U_MIN, U_MAX)
        for _ in range(3):
            u = mpc.make_step(x, ref)
            assert np.all(np.abs(u - u_prev) <= DU_MAX + BOUND_TOL)
            u_prev = u


def test_outputs_stay_within_input_and_rate_bounds_for_random_states_and_aggressive_references():
    rng = np.random.default_rng(5)
    mpc = MPC(FAST, BlendSettings())
    u_prev = np.array([0.3, 5.0])  # outside the bounds: reset clips it
    mpc.reset(0, np.array([1.0, 0.0, 0.0]), u_prev)
    u_prev = np.clip(u_prev, U_MIN, U_MAX)
    for k in range(150):
        x = rng.uniform([0.1, -0.15, -2.2], [2.8, 0.15, 2.2])  # states jump anywhere, even outside the envelope
        ref = np.column_stack([rng.choice([0.1, 2.7], size=7), rng.choice([-1.96, 1.96], size=7)])
        u = mpc.make_step(x, ref)
        assert np.all(u >= U_MIN - BOUND_TOL) and np.all(u <= U_MAX + BOUND_TOL)
        assert np.all(np.abs(u - u_prev) <= DU_MAX + BOUND_TOL), (k, u, u_prev)
        u_prev = u
    assert mpc.info["mpc_failed"] == 0.0


def test_non_finite_state_falls_back_to_the_shifted_plan_then_holds():
    mpc = MPC(FAST, BlendSettings())
    n_h = mpc.settings.horizon
    x, ref = np.array([1.0, 0.0, 0.0]), np.tile([1.8, 0.9], (7, 1))
    mpc.reset(0, x, np.array([0.0, 1.0]))
    u = mpc.make_step(x, ref)
    plan_u = mpc.plan[1]
    bad = np.array([np.nan, 0.0, 0.0])
    for k in range(1, n_h):  # the plan's inputs u_1 .. u_{N-1}
        u_prev, u = u, mpc.make_step(bad, ref)
        assert mpc.info["mpc_failed"] == 1.0 and mpc.info["mpc_fallback"] == 1.0
        assert np.allclose(u, plan_u[k]) and np.all(np.abs(u - u_prev) <= DU_MAX + BOUND_TOL)
    for _ in range(3):  # plan used up: hold the last input
        u_prev, u = u, mpc.make_step(bad, ref)
        assert mpc.info["mpc_failed"] == 1.0 and mpc.info["mpc_fallback"] == 2.0 and np.array_equal(u, u_prev)
    assert math.isnan(mpc.info["mpc_slack"])
    u = mpc.make_step(x, ref)  # recovers as soon as the estimate is finite again
    assert mpc.info["mpc_failed"] == 0.0 and mpc.info["mpc_fallback"] == 0.0 and np.all(np.isfinite(u))


def test_unknown_vy_is_taken_from_the_plan():
    mpc = MPC(Recording(FAST), BlendSettings())
    x, ref = np.array([1.2, 0.03, 0.5]), np.tile([1.2, 0.6], (7, 1))
    mpc.reset(0, x, np.array([0.05, 1.0]))
    mpc.model.calls.clear()
    mpc.make_step(np.array([x[0], np.nan, x[2]]), ref)  # no plan yet: vy = 0
    assert mpc.info["mpc_failed"] == 0.0 and mpc.plan[0][0, 1] == 0.0 and mpc.model.calls[0][0, 1] == 0.0
    predicted = mpc.plan[0][1, 1]
    mpc.make_step(np.array([x[0], np.nan, x[2]]), ref)
    assert mpc.info["mpc_failed"] == 0.0 and mpc.plan[0][0, 1] == predicted != 0.0


def test_non_finite_reference_fails_without_raising():
    mpc = MPC(FAST, BlendSettings())
    mpc.reset(0, np.array([1.0, 0.0, 0.0]), np.array([0.1, 2.0]))
    ref = np.tile([1.0, np.inf], (7, 1))
    u = mpc.make_step(np.array([1.0, 0.0, 0.0]), ref)
    assert mpc.info["mpc_failed"] == 1.0 and mpc.info["mpc_fallback"] == 2.0  # no plan yet: hold u0
    assert np.array_equal(u, [0.1, 2.0])


def test_time_limit_counts_a_slow_solve_as_failed():
    mpc = MPC(FAST, BlendSettings(time_limit_s=1e-9))
    x = np.array([1.0, 0.0, 0.0])
    mpc.reset(0, x, np.array([0.0, 1.0]))
    for _ in range(3):
        u = mpc.make_step(x, np.tile([2.0, 1.0], (7, 1)))
        assert mpc.info["mpc_failed"] == 1.0 and mpc.info["mpc_fallback"] == 2.0 and mpc.info["mpc_qp_us"] > 0
        assert np.array_equal(u, [0.0, 1.0])


class Broken(Recording):
    def matrices(self, zeta):
        raise FloatingPointError("model blew up")


def test_a_raising_model_is_a_flagged_fallback_with_one_warning(caplog):
    mpc = MPC(FAST, BlendSettings())
    x, ref = np.array([1.0, 0.0, 0.0]), np.tile([1.5, 0.5], (7, 1))
    mpc.reset(0, x, np.zeros(2))
    mpc.make_step(x, ref)
    mpc.model = Broken(FAST)
    with caplog.at_level(logging.WARNING, logger="testbench.controller.mpc"):
        for _ in range(3):
            u = mpc.make_step(x, ref)
            assert mpc.info["mpc_failed"] == 1.0 and mpc.info["mpc_fallback"] == 1.0 and np.all(np.isfinite(u))
    assert len([r for r in caplog.records if "model blew up" in r.getMessage()]) == 1


def test_terminal_choice(caplog):
    with caplog.at_level(logging.INFO, logger="testbench.controller.mpc"):
        mpc = MPC(FAST, BlendSettings())
    assert mpc.terminal_method == "dare" and "no stored 'sampled' LMI design" in caplog.text
    none = MPC(FAST, BlendSettings(terminal="none"))
    assert none.terminal is None and none.terminal_method == "none"
    stored = TerminalIngredients(P=np.diag([3.0, 1.0, 0.5]), K=np.zeros((2, 3)), level=0.1, method="lmi")
    other = TerminalIngredients(P=np.diag([4.0, 2.0, 0.6]), K=np.zeros((2, 3)), level=0.1, method="lmi")
    designs = {"blend": {"sampled": stored.to_dict(), "vertices": other.to_dict()},
               "taylor": {"sampled": other.to_dict()}}
    for settings, expected in ((BlendSettings(), stored), (BlendSettings(terminal="vertices"), other),
                               (MPCSettings(linearization="taylor"), other)):
        mpc = MPC(Recording(FAST, terminal=designs), settings)
        assert mpc.terminal_method == settings.terminal and np.array_equal(mpc.terminal.P, expected.P)
    # a file from before both forms were stored: its one design is the sampled one of its linearization
    legacy = {**stored.to_dict(), "info": {"linearization": "blend"}}
    assert np.array_equal(MPC(Recording(FAST, terminal=legacy), BlendSettings(terminal="sampled")).terminal.P,
                          stored.P)
    dare = MPC(Recording(FAST, terminal=designs), BlendSettings(terminal="dare"))
    assert dare.terminal_method == "dare" and not np.allclose(dare.terminal.P, stored.P)
    with pytest.raises(ValueError, match="needs linearization 'blend'"):
        MPCSettings(linearization="taylor", terminal="vertices")


def test_block_protocol_and_factories():
    mpc = ltv_mpc({"horizon": 4, "model_params": {"mu": 0.2}}, BlockContext())
    assert isinstance(mpc.model, PhysicsModel) and mpc.model.params.mu == 0.2 and mpc.preview == 5
    check_block(mpc, "controller")
    assert {"mpc_failed", "mpc_fallback", "mpc_qp_us"} <= set(mpc.info)
    ts = ts_mpc({"solver": "osqp-native"}, BlockContext(_model=FAST))
    assert ts.model is FAST and ts.settings.solver == "osqp-native"


@pytest.mark.parametrize("settings", [{"solver": "gurobi-magic"}, {"horizon": 0}, {"Q": [1.0, 2.0]},
                                      {"R": [0.1, -1.0]}, {"terminal": "box"}, {"reschedule": 2},
                                      {"time_limit_s": 0}, {"soft_penalty": 0}, {"bogus": 1},
                                      {"disturbance_gain": [0.1]}, {"disturbance_gain": [0.0, 0.1]},
                                      {"linearization": "taylor", "terminal": "vertices"}])
def test_bad_settings_are_input_errors(settings):
    with pytest.raises(InputError):
        ltv_mpc(settings, BlockContext())


def test_factory_specific_input_errors():
    with pytest.raises(InputError, match="unknown BARC parameter"):
        ltv_mpc({"model_params": {"wheelbase": 1.0}}, BlockContext())
    with pytest.raises(InputError, match="ltv-mpc only"):
        ts_mpc({"model_params": {"mu": 0.2}}, BlockContext(_model=FAST))
    with pytest.raises(InputError, match="discrete at") as err:  # the estimators refuse it too
        ts_mpc({}, BlockContext(step=0.05, _model=FAST))
    assert err.value.key == "step"


# ---- the lateral bound ----------------------------------------------------------------------------------------
LATERAL = ("ey", "epsi", "kappa", "ey_min", "ey_max")


def _lateral_rows(vx: float, omega: float, ey: float, epsi: float, kappa: float = 0.0, bound: float = 0.35):
    """Reference rows with the lateral columns: constant speed and yaw rate, the errors now, the curvature and
    the bounds along the preview."""
    return np.tile([vx, omega, ey, epsi, kappa, -bound, bound], (7, 1))


def _rollout(plan_x: np.ndarray, ey: float, epsi: float, kappa: float, h: float) -> np.ndarray:
    """The Frenet errors e_y along a plan (states x_0..x_N), by the exact kinematics (the module docstring)."""
    out = []
    for vx, vy, om in plan_x[:-1]:
        ey, epsi = (ey + h * (vx * math.sin(epsi) + vy * math.cos(epsi)),
                    epsi + h * (om - kappa * (vx * math.cos(epsi) - vy * math.sin(epsi)) / (1 - kappa * ey)))
        out.append(ey)
    return np.array(out)


def test_without_lateral_columns_the_qp_is_the_plain_one():
    with_bound, plain = MPC(FAST, BlendSettings()), MPC(FAST, BlendSettings(lateral=False))
    assert with_bound.preview_columns == ("vx_ref", "omega_ref", *LATERAL)
    assert not hasattr(plain, "preview_columns")
    for x, u0, ref in _cases(5, seed=4):
        nan_cols = np.column_stack([ref, np.full((len(ref), 5), np.nan)])
        for rows in (ref, nan_cols):  # a source without them (2 columns), or the master's NaN for missing ones
            with_bound.reset(0, x, u0)
            plain.reset(0, x, u0)
            assert np.allclose(with_bound.make_step(x, rows), plain.make_step(x, ref), rtol=0, atol=1e-12)
            assert with_bound.info["mpc_lateral"] == 0.0


@pytest.mark.parametrize("kappa", [0.0, 0.698])
def test_lateral_bound_keeps_the_predicted_lateral_error_inside(kappa):
    """Heading out of the bound near its edge: without the bound the plan leaves it, with it the plan (rolled out
    with the exact kinematics) stays within it up to the linearization error, steering away."""
    x = np.array([2.0, 0.0, 2.0 * kappa])
    u0 = np.array([0.25 * kappa, 1.2])
    rows = _lateral_rows(2.0, 2.0 * kappa, ey=0.31, epsi=0.2, kappa=kappa)
    h = FAST.step
    free = MPC(FAST, BlendSettings(lateral=False))
    free.reset(0, x, u0)
    free.make_step(x, rows[:, :2])
    assert _rollout(free.plan[0], 0.31, 0.2, kappa, h).max() > 0.38
    bounded = MPC(FAST, BlendSettings())
    bounded.reset(0, x, u0)
    u = bounded.make_step(x, rows)
    assert bounded.info["mpc_lateral"] == 1.0 and bounded.info["mpc_failed"] == 0.0
    e_y = _rollout(bounded.plan[0], 0.31, 0.2, kappa, h)
    assert e_y.max() <= 0.35 + bounded.info["mpc_slack"] + 2e-3
    assert 0.0 < bounded.info["mpc_slack"] < 0.03  # the steering cannot turn the car away in time: soft
    assert u[0] < free.plan[1][0, 0]  # steers right, away from the left edge
    # far from the edge the bound is not active and the plain solution stands
    inside = _lateral_rows(2.0, 2.0 * kappa, ey=0.0, epsi=0.0, kappa=kappa)
    bounded.reset(0, x, u0)
    free.reset(0, x, u0)
    assert np.array_equal(bounded.make_step(x, inside), free.make_step(x, inside[:, :2]))
    assert bounded.info["mpc_lateral"] == 0.0


@pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")
@pytest.mark.parametrize("solver", ["osqp-native", "clarabel"])
def test_solvers_agree_on_the_lateral_rows(solver):
    import qpsolvers

    if solver not in ("osqp-native", *qpsolvers.available_solvers):
        pytest.skip(f"{solver} is not installed")
    x, u0 = np.array([2.0, 0.0, 1.4]), np.array([0.17, 1.2])
    rows = _lateral_rows(2.0, 1.4, ey=0.31, epsi=0.2, kappa=0.698)
    solutions = []
    for name in ("daqp", solver):
        mpc = MPC(FAST, BlendSettings(solver=name, solver_options=SOLVERS.get(name, {})))
        mpc.reset(0, x, u0)
        solutions.append(mpc.make_step(x, rows))
        assert mpc.info["mpc_lateral"] == 1.0 and mpc.info["mpc_failed"] == 0.0
    assert np.allclose(*solutions, atol=1e-5)


# ---- offset-free tracking ----------------------------------------------------------------------------------------
def _steady_speed_error(mpc: MPC, plant_mu: float, seconds: float = 4.0) -> tuple[float, MPC]:
    """Closed loop on the BARC reference plant with another rolling resistance, the true state as the estimate:
    the speed error at the end of a constant reference (1.5 m/s, straight)."""
    from testbench.plant.barc import BarcPlant

    plant = BarcPlant(BarcParameters(mu=plant_mu), {"vx": 1.5})
    mpc.reset(0, np.array([1.5, 0.0, 0.0]), np.array([0.0, 0.981]))
    ref = np.tile([1.5, 0.0], (7, 1))
    for k in range(round(seconds / FAST.step)):
        x = plant.state[:3].copy()
        plant.do_step(k * FAST.step, FAST.step, mpc.make_step(x, ref))
    return float(plant.state[0] - 1.5), mpc


def test_offset_free_tracking_removes_the_offset_of_a_mismatched_model():
    offset, _ = _steady_speed_error(MPC(FAST, BlendSettings()), plant_mu=0.2)
    assert offset < -0.1  # the model expects half the plant's rolling resistance
    offset, mpc = _steady_speed_error(MPC(FAST, BlendSettings(offset_free=True)), plant_mu=0.2)
    assert abs(offset) < 1e-3
    # the disturbance is the missing deceleration per step, (0.1 - 0.2) g h
    assert mpc.info["mpc_d_vx"] == pytest.approx(-0.1 * 9.81 * FAST.step, rel=0.05)
    assert abs(mpc.info["mpc_d_omega"]) < 1e-3
