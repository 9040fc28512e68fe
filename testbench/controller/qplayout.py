"""Where each block of the MPC's condensed QP sits (`testbench.controller.mpc`'s docstring gives the problem).

The QP is min 0.5 z'Hz + f'z s.t. lower <= [I; G] z <= upper. Its variables z = [du_0..du_{N-1}, s_env (3),
s_term (3, with a terminal box), s_lat (1, with the lateral bound)]; the rows of G: the 2N input rows
(u_i = u_{-1} + du_0 + ... + du_i, bounded on both sides), then each two-sided group as its upper block followed
by its lower block: the envelope (3N + 3N), the terminal box (3 + 3), the lateral bound (N + N). `QPLayout`
names these slices once; the MPC builds its matrices, bounds and each solver's sparsity and row selection from
them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sides:
    """A constraint group's rows of G: `upper` (the expression bounded above), then `lower` (bounded below)."""

    upper: slice
    lower: slice

    @property
    def span(self) -> slice:
        """Both blocks, upper then lower (they are adjacent)."""
        return slice(self.upper.start, self.lower.stop)


@dataclass(frozen=True)
class QPLayout:
    """The slices of the variables and of the rows of G for a horizon and the optional parts (module docstring)."""

    horizon: int
    du: slice
    """du_0..du_{N-1}, two per step (delta, a)."""
    env_slack: slice
    term_slack: slice | None
    lat_slack: slice | None
    slack: slice
    """Every slack variable (after du)."""
    n: int
    """Number of variables."""
    inputs: slice
    """The input rows of G (both sides)."""
    envelope: Sides
    terminal: Sides | None
    lateral: Sides | None
    rows: int
    """Number of rows of G."""

    @classmethod
    def of(cls, horizon: int, terminal: bool, lateral: bool) -> QPLayout:
        """The layout for horizon N, with or without the terminal box and the lateral bound."""
        nd, n_env = 2 * horizon, 3 * horizon
        env_slack = slice(nd, nd + 3)
        term_slack = slice(nd + 3, nd + 6) if terminal else None
        n = nd + 3 + (3 if terminal else 0) + int(lateral)
        lat_slack = slice(n - 1, n) if lateral else None
        envelope = Sides(slice(nd, nd + n_env), slice(nd + n_env, nd + 2 * n_env))
        end = nd + 2 * n_env
        term = None
        if terminal:
            term, end = Sides(slice(end, end + 3), slice(end + 3, end + 6)), end + 6
        lat = None
        if lateral:
            lat, end = Sides(slice(end, end + horizon), slice(end + horizon, end + 2 * horizon)), end + 2 * horizon
        return cls(horizon, slice(0, nd), env_slack, term_slack, lat_slack, slice(nd, n), n, slice(0, nd),
                   envelope, term, lat, end)

    def groups(self) -> list[tuple[Sides, slice]]:
        """The two-sided groups present, each with its slack variables."""
        pairs = [(self.envelope, self.env_slack), (self.terminal, self.term_slack), (self.lateral, self.lat_slack)]
        return [(rows, slack) for rows, slack in pairs if rows is not None and slack is not None]

    def at(self, rows: slice) -> slice:
        """Rows of G as rows of [I; G] (and of the bounds)."""
        return slice(self.n + rows.start, self.n + rows.stop)

    def bounded(self) -> tuple[np.ndarray, np.ndarray]:
        """(upper, lower): masks of the rows of G with a finite upper, resp. lower bound."""
        upper, lower = np.zeros(self.rows, dtype=bool), np.zeros(self.rows, dtype=bool)
        upper[self.inputs] = lower[self.inputs] = True
        for rows, _ in self.groups():
            upper[rows.upper] = lower[rows.lower] = True
        return upper, lower
