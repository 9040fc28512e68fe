"""Track metrics of a run: lap times, lateral error to the centre line from the TRUE pose, tracking per mode.

Written against the trace columns (time, X, Y, psi, vx, vx_ref, omega, omega_ref and the racing planner's
`mode` column: 0 cruise, 1 racing), so it applies to any run on a track, whatever drove the car.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from testbench.metrics import rms
from testbench.reference.track import Track


def track_metrics(trace: Mapping[str, np.ndarray] | Any, track: Track, half_width: float | None = None,
                  start_s: float = 0.0, evaluate_from: float = 0.0,
                  sectors: Sequence[float] = ()) -> dict[str, Any]:
    """`lap_times_s`, `best_lap_s`, `max_abs_ey`, `track_violations` (steps on or beyond a border: e_y >= the
    width left or -e_y >= the width right at the car's progress; with `half_width`, |e_y| >= it) and
    `rmse_{vx,omega}_{racing,cruise}` (tracking errors from `evaluate_from` on, split on the `mode` column);
    `min_border_distance` (the least of width left - e_y and width right + e_y), `laps_completed` and
    `sector_times_s` (lap by lap, the sectors between the start line and the progress
    values `sectors`; empty without boundaries).

    e_y is recomputed from the true pose (X, Y, psi), following the progress from `start_s`. Without a pose
    (an FMU without X, Y, psi) the track metrics are NaN and there are no laps."""
    t = np.asarray(trace["time"], float)
    pose = [np.asarray(trace[k], float) for k in ("X", "Y", "psi")]
    hw = float("nan") if half_width is None else float(half_width)
    m: dict[str, Any] = {"lap_times_s": [], "sector_times_s": [], "laps_completed": 0,
                         "best_lap_s": float("nan"), "max_abs_ey": float("nan"), "track_violations": float("nan"),
                         "min_border_distance": float("nan")}
    if len(t) and all(np.all(np.isfinite(p)) for p in pose):
        progress, ey, _ = track.project_trace(pose[0], pose[1], pose[2], start_s=start_s)
        laps, sector_times = track.sectors(t, progress, sectors)
        left, right = (hw, hw) if half_width is not None else track.widths_at(progress)
        inside = np.minimum(left - ey, right + ey)
        off = inside <= 0
        m.update(lap_times_s=laps, sector_times_s=sector_times, laps_completed=len(laps),
                 best_lap_s=min(laps) if laps else float("nan"),
                 max_abs_ey=float(np.max(np.abs(ey))), track_violations=int(np.sum(off)),
                 min_border_distance=float(np.min(inside)))
    mode = np.asarray(trace["mode"], float) if "mode" in trace else np.zeros_like(t)
    win = t >= evaluate_from - 1e-9
    for name, value in (("racing", 1.0), ("cruise", 0.0)):
        rows = win & (mode == value)
        for sig in ("vx", "omega"):
            m[f"rmse_{sig}_{name}"] = rms((np.asarray(trace[sig], float) - np.asarray(trace[f"{sig}_ref"], float))[rows])
    return m
