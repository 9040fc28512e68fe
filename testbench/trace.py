"""The trace of a run: labelled columns, one row per communication step (docs/results.md)."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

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

UNITS = {"time": "s", "vx": "m/s", "vy": "m/s", "omega": "rad/s", "X": "m", "Y": "m", "psi": "rad",
         "vx_meas": "m/s", "omega_meas": "rad/s", "vx_hat": "m/s", "vy_hat": "m/s", "omega_hat": "rad/s",
         "vx_ref": "m/s", "omega_ref": "rad/s", "delta": "rad", "a": "m/s^2", "ctrl_time_s": "s", "est_time_s": "s"}
"""The unit of each fixed column (SI; `trace.units.json` beside trace.csv); a block's column ending in `_s` is in
seconds, one ending in `_m` in metres, any other has no declared unit ("")."""

UNITS_FILE = "trace.units.json"
"""The companion of trace.csv: column -> unit, so trace.csv's header stays the plain column names."""

EXTRA_HINT = "pip install 'testbench[export]'"
"""What installs the optional libraries for pandas, Parquet and MDF4 (pandas, pyarrow, asammdf)."""


def step_of(time: np.ndarray) -> float:
    """The sampling step of a time column [s] (its median spacing; 0 for fewer than two rows)."""
    return float(np.median(np.diff(time))) if len(time) > 1 else 0.0


def unit_of(column: str) -> str:
    """The unit of a trace column (`UNITS`, else by the suffix of a block's info column)."""
    if column in UNITS:
        return UNITS[column]
    return {"_s": "s", "_m": "m"}.get(column[-2:], "")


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

    def head(self, rows: int) -> Trace:
        """The first `rows` rows (a run that stopped early keeps what it computed)."""
        return Trace({k: v[:rows] for k, v in self._cols.items()})

    def select(self, rows: np.ndarray) -> Trace:
        """The rows where the boolean mask `rows` is true (a time window of the run, one planner mode)."""
        return Trace({k: v[rows] for k, v in self._cols.items()})

    def units(self) -> dict[str, str]:
        """Column -> unit, in column order."""
        return {name: unit_of(name) for name in self._cols}

    def to_pandas(self) -> Any:
        """The trace as a pandas DataFrame (columns as in trace.csv, `time` first); needs pandas (the `export`
        extra)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(f"Trace.to_pandas needs pandas: {EXTRA_HINT}") from None
        ordered = {"time": self._cols["time"], **self._cols} if "time" in self._cols else self._cols
        frame = pd.DataFrame(ordered)
        frame.attrs["units"] = self.units()
        return frame

    def to_csv(self, path: Path, durable: bool = True) -> None:
        """Write atomically: header row, then one row per step (repr-exact floats, 'nan' where not applicable;
        `durable`: see `atomic.write_text`)."""
        row = ",".join(["%.17g"] * len(self._cols)) + "\n"  # np.savetxt's format, without its per-row overhead
        rows = np.column_stack(list(self._cols.values())).tolist() if len(self) else []
        write_text(path, ",".join(self._cols) + "\n" + "".join(row % tuple(r) for r in rows), durable)

    @classmethod
    def from_csv(cls, path: Path) -> Trace:
        with open(path) as fh:
            names = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if data.size == 0:
            data = np.empty((0, len(names)))
        return cls({name: data[:, i] for i, name in enumerate(names)})
