"""A track as the result file `track.csv`, for the report's XY plot: its centre line and borders, and the racing
line a planner follows (docs/results.md)."""
from __future__ import annotations

import numpy as np

from testbench.reference.line import RacingLine
from testbench.reference.track import Track


def track_csv(track: Track, line: RacingLine | None = None) -> str:
    """`X, Y` (centre line), `X_left, Y_left, X_right, Y_right` (borders), with varying widths also `s,
    width_left, width_right` (the progress and the widths there), and, with `line`, `X_line, Y_line`, at as
    many points along each as `Track.borders` gives."""
    left, right = track.borders()
    s = np.linspace(0.0, track.length, len(left))
    x, y, _ = track.centerline(s)
    columns, header = [x, y, left, right], "X,Y,X_left,Y_left,X_right,Y_right"
    if track.widths is not None:  # widths that vary: the lateral error plot's bounds along the progress
        columns += [s[:, None], *(w[:, None] for w in track.widths_at(s))]
        header += ",s,width_left,width_right"
    if line is not None:
        at = np.linspace(0.0, line.length, len(left))
        columns += [np.interp(at, line.sigma, p)[:, None] for p in line.points()]
        header += ",X_line,Y_line"
    rows = np.column_stack(columns)
    return header + "\n" + "\n".join(",".join(f"{v:.5f}" for v in r) for r in rows) + "\n"
