"""The prediction-model protocol shared by the TS model and the physics model.

A prediction model is a discrete-time map of the velocity state x = [vx, vy, omega] under input u = [delta, a]
at a fixed step. MPC and MHE use it through `matrices`: an affine model x+ = A x + B u + C valid near the
scheduling vector zeta = [vx, vy, omega, delta, a]. For the TS model this is the blended (quasi-LPV) model of
the paper; for the physics model it is the affine linearization of the plant's step map.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class PredictionModel(Protocol):
    step: float
    """The model's sampling step [s]."""

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One step ahead: x (3,) or (N, 3), u (2,) or (N, 2) -> x_next of x's shape."""

    def matrices(self, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Affine one-step model at zeta (5,) -> A (3,3), B (3,2), C (3,); zeta (N,5) -> (N,3,3), (N,3,2), (N,3)."""

    def jacobian(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact derivatives of `predict` at (x, u) (3,), (2,): d x_next / d x (3,3), d x_next / d u (3,2)."""
