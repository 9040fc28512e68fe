"""The trace of a run: labelled columns, one row per communication step (docs/results.md)."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from testbench.atomic import write_text

COLUMNS = (
    "time", "vx", "vy", "omega", "X", "Y", "psi",
    "vx_meas", "omega_meas", "vx_hat", "vy_hat", "omega_hat",
    "vx_ref", "omega_ref", "delta", "a", "ctrl_time_s", "est_time_s",
)
"""The columns every trace has (NaN where a quantity does not apply); blocks' `info` keys follow them."""

REPR_EXTRA = 8
"""A trace's repr names up to this many of the columns beyond `COLUMNS`."""


class Trace:
    """Columns of equal length by name; `trace["vx"]` is a numpy array, `trace.time` the step times."""

    def __init__(self, columns: Mapping[str, np.ndarray]):
        self._cols = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
        lengths = {len(v) for v in self._cols.values()}
        if len(lengths) > 1:
            raise ValueError(f"trace columns differ in length: {sorted(lengths)}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self._cols[name]

    def __contains__(self, name: object) -> bool:
        return name in self._cols

    def __len__(self) -> int:
        return len(next(iter(self._cols.values()))) if self._cols else 0

    def __repr__(self) -> str:
        """Rows, time span and columns (the info columns the blocks added after the standard ones)."""
        rows = len(self)
        span = f", t = {self.time[0]:g} .. {self.time[-1]:g} s" if rows and "time" in self._cols else ""
        extra = [c for c in self._cols if c not in COLUMNS]
        standard = len(self._cols) - len(extra)
        shown = ", ".join(extra[:REPR_EXTRA]) + (", ..." if len(extra) > REPR_EXTRA else "")
        added = f" + {len(extra)} more: {shown}" if extra else ""
        return f"<Trace {rows} rows x {len(self._cols)} columns{span}; {standard} standard columns{added}>"

    @property
    def columns(self) -> list[str]:
        return list(self._cols)

    @property
    def time(self) -> np.ndarray:
        return self._cols["time"]

    def head(self, rows: int) -> "Trace":
        """The first `rows` rows (a run that stopped early keeps what it computed)."""
        return Trace({k: v[:rows] for k, v in self._cols.items()})

    def select(self, rows: np.ndarray) -> "Trace":
        """The rows where the boolean mask `rows` is true (a time window of the run, one planner mode)."""
        return Trace({k: v[rows] for k, v in self._cols.items()})

    def to_csv(self, path: Path, durable: bool = True) -> None:
        """Write atomically: header row, then one row per step (repr-exact floats, 'nan' where not applicable;
        `durable`: see `atomic.write_text`)."""
        row = ",".join(["%.17g"] * len(self._cols)) + "\n"  # np.savetxt's format, without its per-row overhead
        rows = np.column_stack(list(self._cols.values())).tolist() if len(self) else []
        write_text(path, ",".join(self._cols) + "\n" + "".join(row % tuple(r) for r in rows), durable)

    @classmethod
    def from_csv(cls, path: Path) -> "Trace":
        with open(path) as fh:
            names = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if data.size == 0:
            data = np.empty((0, len(names)))
        return cls({name: data[:, i] for i, name in enumerate(names)})
