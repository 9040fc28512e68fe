"""Closed loop on the pure-Python BARC plant: step references of vx and omega are tracked within the bounds."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.blocks import BlockContext
from testbench.controller.mpc import MPC, MPCSettings, ltv_mpc, ts_mpc
from testbench.controller.terminal import design_terminal
from testbench.model.lmi import sampled_models
from testbench.envelope import BOUND_TOL, DU_MAX, PAPER_NOISE_VARIANCE, STEP, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.plant.barc import BarcPlant

SEGMENT_S = 2.0
STEPS = [(1.0, 0.0), (1.8, 0.0), (1.8, 1.2), (1.2, -0.8), (2.4, 0.6)]
"""(vx_ref, omega_ref) held for SEGMENT_S each: speed-ups, cornering both ways (within the paper's range)."""


STRAIGHT_STEPS = [(0.5, 0.0), (2.5, 0.0), (0.3, 0.0), (2.0, 0.0)]
"""Speed steps on a straight as large as the envelope allows: each saturates the acceleration or the brake."""


def _reference(t: np.ndarray, steps: list[tuple[float, float]]) -> np.ndarray:
    idx = np.minimum((t / SEGMENT_S + 1e-9).astype(int), len(steps) - 1)
    return np.asarray(steps)[idx]


def _run(mpc: MPC, seed: int = 0, steps: list[tuple[float, float]] = STEPS) -> dict[str, np.ndarray]:
    """The paper's loop without estimator: noisy vx, omega (the paper's variances), true vy."""
    rng = np.random.default_rng(seed)
    std = np.sqrt([PAPER_NOISE_VARIANCE["vx"], 0.0, PAPER_NOISE_VARIANCE["omega"]])
    plant = BarcPlant(initial={"vx": steps[0][0]})
    u = np.array([0.0, 0.981])
    mpc.reset(seed, np.array([steps[0][0], 0.0, 0.0]), u)
    n = round(len(steps) * SEGMENT_S / STEP)
    out = {k: [] for k in ("x", "ref", "u", "failed")}
    for k in range(n):
        t = k * STEP
        o = plant.outputs()
        x = np.array([o["vx"], o["vy"], o["omega"]])
        ref = _reference(t + STEP * np.arange(mpc.preview), steps)
        u = mpc.make_step(x + std * rng.standard_normal(3), ref)
        plant.do_step(t, STEP, u)
        for key, val in (("x", x), ("ref", ref[0]), ("u", u), ("failed", mpc.info["mpc_failed"])):
            out[key].append(val)
    return {k: np.asarray(v) for k, v in out.items()}


def _check(run: dict[str, np.ndarray], tol_vx: float, tol_omega: float) -> None:
    x, ref, u = run["x"], run["ref"], run["u"]
    assert run["failed"].sum() == 0
    assert np.all(u >= U_MIN - BOUND_TOL) and np.all(u <= U_MAX + BOUND_TOL)
    du = np.diff(np.vstack([[0.0, 0.981], u]), axis=0)
    assert np.all(np.abs(du) <= DU_MAX + BOUND_TOL)
    assert np.all(x >= X_MIN - 1e-3) and np.all(x <= X_MAX + 1e-3)  # soft envelope, never violated here
    per_segment = round(SEGMENT_S / STEP)
    settle = round(0.5 / STEP)
    for j in range(len(STEPS)):
        end = (j + 1) * per_segment - round(0.25 / STEP)  # before the next step shows in the preview
        window = slice(end - settle, end)
        err = np.abs(x[window][:, [0, 2]] - ref[window])
        assert err[:, 0].max() < tol_vx and err[:, 1].max() < tol_omega, (STEPS[j], err.max(axis=0))


@pytest.mark.parametrize("terminal", ["dare", "sampled"])
def test_ltv_mpc_tracks_step_references_on_the_plant(terminal):
    mpc = ltv_mpc({"terminal": "dare"}, BlockContext())
    if terminal == "sampled":  # design the LMI ingredients for the physics model and store them on it
        design = design_terminal(sampled_models(mpc.model, 4, 4), mpc.Q, mpc.R).to_dict()
        mpc.model.terminal = {"blend": {"sampled": design}}
        mpc = MPC(mpc.model, mpc.settings.__class__(terminal="sampled"))
        assert mpc.terminal_method == "sampled"
    _check(_run(mpc), tol_vx=0.01, tol_omega=0.01)


@pytest.mark.parametrize("settings", [{}, {"terminal": "vertices"}, {"linearization": "taylor"}])
def test_ts_mpc_tracks_step_references_with_the_shipped_model(settings):
    """The paper's form (blend) with either stored terminal design, and the Taylor form, on the shipped model: its
    blended matrices are its own slopes (identification checks it), so every form tracks."""
    mpc = ts_mpc(settings, BlockContext())
    assert mpc.terminal_method == settings.get("terminal", MPCSettings().terminal)
    _check(_run(mpc), tol_vx=0.02, tol_omega=0.02)


@pytest.mark.parametrize("block, settings", [("ts", {}), ("ts", {"terminal": "vertices"}), ("ts", {"terminal": "dare"}),
                                             ("ts", {"linearization": "taylor"}), ("ltv", {})])
def test_large_speed_steps_on_a_straight_drive_straight(block, settings):
    """A speed step the horizon cannot complete puts the terminal set out of reach: the MPC then solves the plain
    problem (docs/model.md, Terminal set out of reach). With the terminal set's exact penalty the MPC steered to
    buy speed through the model's lateral-longitudinal coupling and yawed near the envelope's bound on the
    2.5 -> 0.3 m/s step (with the physics model too, whose steering drag is real)."""
    mpc = (ts_mpc if block == "ts" else ltv_mpc)(settings, BlockContext())
    run = _run(mpc, steps=STRAIGHT_STEPS)
    x, u = run["x"], run["u"]
    assert run["failed"].sum() == 0
    assert np.abs(x[:, 2]).max() < 0.03 and np.abs(u[:, 0]).max() < 0.02, (np.abs(x[:, 2]).max(), np.abs(u[:, 0]).max())
    assert np.abs(x[:, 1]).max() < 0.005
    per_segment = round(SEGMENT_S / STEP)
    for j, (vx_ref, _) in enumerate(STRAIGHT_STEPS):  # and the speeds are still reached
        end = (j + 1) * per_segment - round(0.25 / STEP)
        assert abs(x[end - 1, 0] - vx_ref) < 0.02, (vx_ref, x[end - 1, 0])
