"""The figures of one run (the paper's plots plus track, fallback and baseline views) and of a comparison group.

Inputs are trace columns by name (`read_trace`): the trace.csv columns of docs/results.md plus the optional
columns of blocks (`ey`, `s`, `mode` of the racing planner; the flags and diagnostics each block declares in
`info_columns`, recorded in metrics.json's `columns`: `RunViews.columns`), a track.csv (`X, Y`
centre line, `X_left, Y_left, X_right, Y_right` borders, optionally `X_line, Y_line`: the racing
line the planner follows), a path.csv (`X, Y`: the path a path reference
follows), a cones.csv (`X, Y, hit`: the cones of ISO 3888-2) and the accepted baseline trace (baseline.csv, same
columns as trace.csv).

Line styles: the truth solid, references dashed, estimates dotted (thicker), baselines dashed grey.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from testbench.columns import InfoColumn
from testbench.envelope import INPUT_NAMES, STATE_NAMES
from testbench.report.html import Html, Line, line_plot, xy_plot
from testbench.trace import step_of
from testbench.vehicle import Vehicle

Columns = Mapping[str, np.ndarray]

TRUE, REF, HAT = "#0969da", "#1f2328", "#cf222e"
BASE, BASE_HAT = "#6e7781", "#ff8182"
STATE_LABELS = {"vx": ("vx", "m/s"), "vy": ("vy", "m/s"), "omega": ("ω", "rad/s")}
INPUT_LABELS = {"delta": ("δ", "rad"), "a": ("a", "m/s²")}
TRACKED = ("vx", "omega")
"""The states with a reference whose tracking error gets its own plot (on the state's axis, which spans the
envelope, the error is too small to see)."""
UNDECLARED_COLUMNS = {
    "mpc_failed": InfoColumn("failure", "MPC fell back", metric="mpc_failures", label="MPC", color="#cf222e"),
    "mhe_failed": InfoColumn("failure", "MHE fell back", metric="mhe_failures", label="MHE", color="#8250df"),
    "kf_failed": InfoColumn("failure", "EKF/UKF fell back", metric="kf_failures", label="KF", color="#bc4c00"),
    "ctrl_low_speed": InfoColumn("handover", "PI law drove", metric="ctrl_low_speed_steps", label="PI law drives",
                                 color="#1a7f37"),
    "est_low_speed": InfoColumn("handover", "kinematic estimate", metric="est_low_speed_steps",
                                label="kinematic estimate", color="#bc4c00"),
}
"""The flags of a result written before blocks declared their info columns (a metrics.json without `columns`)."""
FLAG_LABELS = {"failure": "failed", "handover": "on"}
"""The y label of a plot of flags, by kind."""
CONE, CONE_HIT = "#d4a72c", "#cf222e"
BOUND = "#9a6700"
"""The lateral error plot's borders on a track whose widths vary."""
DEFAULT_HALF_WIDTH = 0.4
"""Track half width [m] used for the e_y bounds when metrics has no `track_half_width` (docs/model.md)."""


def read_trace(path: Path) -> dict[str, np.ndarray]:
    """The columns of a trace.csv by header name; {} when the file is missing or has no header.

    Empty or non-numeric cells read as NaN, so optional and diagnostic columns need no special care.
    """
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        header = next(csv.reader(f), [])
    if not header:
        return {}
    try:  # the bench's own files: fast path
        data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=float, ndmin=2)
    except ValueError:  # empty or non-numeric cells (a file from elsewhere): NaN there
        data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float, ndmin=2)
    if data.size == 0:
        data = np.empty((0, len(header)))
    return {name.strip(): data[:, i] for i, name in enumerate(header) if i < data.shape[1]}


def has(trace: Columns, name: str) -> bool:
    """True when the trace has the column with at least one finite value."""
    return name in trace and bool(np.isfinite(trace[name]).any())


def on_grid(t: np.ndarray, other: Columns, name: str) -> np.ndarray:
    """Column `name` of another trace on the time grid t: rows matched one to one when the grids agree (a
    shorter run is padded with NaN), else linear interpolation, NaN outside the other trace's time span."""
    out = np.full(len(t), np.nan)
    if not (has(other, "time") and has(other, name)):
        return out
    src_t, src = other["time"], other[name]
    n = min(len(t), len(src_t))
    if n and np.allclose(src_t[:n], t[:n], rtol=0.0, atol=1e-6):
        out[:n] = src[:n]
        return out
    ok = np.isfinite(src_t) & np.isfinite(src)
    return np.interp(t, src_t[ok], src[ok], left=np.nan, right=np.nan)


def mode_spans(t: np.ndarray, mode: np.ndarray) -> list[tuple[float, float]]:
    """The time intervals of racing mode (mode >= 0.5), each row held until the next row's time."""
    on = np.nan_to_num(mode) >= 0.5
    if len(t) < 2 or not on.any():
        return []
    ends_t = np.append(t[1:], t[-1] + (t[-1] - t[-2]))
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(ends_t[b])) for a, b in zip(starts, stops)]


@dataclass(frozen=True)
class RunViews:
    """What a run's figures show besides its trace."""

    track: Columns = field(default_factory=dict)
    """track.csv columns (centre line and borders under the XY path)."""
    baseline: Columns = field(default_factory=dict)
    """The accepted trace (dashed "baseline" series in the state and input plots)."""
    regressions: Mapping[str, float] = field(default_factory=dict)
    """Signal -> time of its worst deviation from the baseline, for the signals that regressed (markers)."""
    half_width: float | None = DEFAULT_HALF_WIDTH
    """Track half width [m]: the bounds of the lateral error plot (None: no bounds, e.g. a path)."""
    path: Columns = field(default_factory=dict)
    """path.csv columns (the path a path reference follows, under the XY path)."""
    vehicle: Vehicle = field(default_factory=Vehicle)
    """The run's vehicle: the envelope and input bounds drawn over the states, inputs and their changes."""
    step: float | None = None
    """The run's step [s], for the per-step change bounds (None: the trace's)."""
    cones: Columns = field(default_factory=dict)
    """cones.csv columns (X, Y, hit: the ISO 3888-2 cones, drawn on the XY path)."""
    columns: Mapping[str, InfoColumn] | None = None
    """The info columns the run's blocks declared (metrics.json's `columns`), which choose the flag and
    diagnostic plots; None (a result from before declarations): `UNDECLARED_COLUMNS`."""


def run_figures(trace: Columns, views: RunViews = RunViews(), group: str = "") -> list[Html]:
    """The figures of one run, in order: (a) states and the tracking errors of vx and ω (the state minus its
    reference, the baseline's too), (b) inputs and their per-step changes, (c) controller and
    estimator time per step (the paper's figures), then lateral error and progress on a track, the plots of the
    blocks' declared info columns (`column_plots`: solver fallbacks and hand-overs when any occurred), and the XY
    path. Racing mode is shaded in every time plot."""
    if not has(trace, "time"):
        return []
    t = trace["time"]
    spans = mode_spans(t, trace["mode"]) if has(trace, "mode") else []
    plot = partial(line_plot, x=t, xlabel="time [s]", group=group or None, spans=spans)
    racing = " (shaded: racing mode)" if spans else ""
    base = views.baseline if has(views.baseline, "time") else {}
    vehicle = views.vehicle
    x_min, x_max, u_min, u_max = vehicle.x_min, vehicle.x_max, vehicle.u_min, vehicle.u_max
    du_max = vehicle.du_max(views.step if views.step is not None else step_of(t))

    def shaded(*what: str) -> str:
        """' (shaded: estimation error, racing mode)': one note for every shading of a plot."""
        parts = [w for w in what if w] + (["racing mode"] if spans else [])
        return f" (shaded: {', '.join(parts)})" if parts else ""

    def markers(*signals: str) -> dict[str, float]:
        return {f"✗ {s}": views.regressions[s] for s in signals if s in views.regressions}

    figs: list[Html] = []
    for j, state in enumerate(STATE_NAMES):
        label, unit = STATE_LABELS[state]
        styles = ((state, TRUE, False), (f"{state}_ref", REF, True), (f"{state}_hat", HAT, "dot"))
        series = {name: Line(trace[name], color=color, dash=dash) for name, color, dash in styles if has(trace, name)}
        if not series:
            continue
        for name, shown, color in (("baseline", state, BASE), (f"baseline {state}_hat", f"{state}_hat", BASE_HAT)):
            if shown in series and has(base, shown):
                series[name] = Line(on_grid(t, base, shown), color=color, dash=True)
        estimated = state == "vy" and {state, f"{state}_hat"} <= set(series)
        bands = [(state, f"{state}_hat")] if estimated else []
        title = f"{label} [{unit}]" + (" — estimate (dotted) vs true" if estimated else "") + shaded(
            "estimation error" if estimated else "")
        figs.append(plot(title, series=series, ylabel=unit, bands=bands, bounds={"max": x_max[j], "min": x_min[j]},
                         markers=markers(state, f"{state}_hat")))
    for state in TRACKED:
        if not (has(trace, state) and has(trace, f"{state}_ref")):
            continue
        label, unit = STATE_LABELS[state]
        error = trace[state] - trace[f"{state}_ref"]
        series = {f"{state} − {state}_ref": Line(error, color=TRUE, idle=_worst(error))}
        if has(base, state) and has(base, f"{state}_ref"):
            base_error = on_grid(t, base, state) - on_grid(t, base, f"{state}_ref")
            series["baseline"] = Line(base_error, color=BASE, dash=True, idle=_worst(base_error))
        figs.append(plot(f"tracking error {label} − {label}_ref [{unit}]{racing}", series=series, ylabel=unit,
                         markers=markers(state), idle_label="largest |error|"))
    inputs = [(j, name, *INPUT_LABELS[name]) for j, name in enumerate(INPUT_NAMES) if has(trace, name)]
    for j, name, label, unit in inputs:
        series = {name: Line(trace[name], color=TRUE, style="steps")}
        if has(base, name):
            series["baseline"] = Line(on_grid(t, base, name), color=BASE, dash=True, style="steps")
        figs.append(plot(f"{label} [{unit}]{racing}", series=series, ylabel=unit,
                         bounds={"max": u_max[j], "min": u_min[j]}, markers=markers(name)))
    for j, name, label, unit in inputs:
        change = Line(np.diff(trace[name], prepend=np.nan), color=TRUE, style="steps")
        figs.append(plot(f"Δ{label} per step [{unit}]{racing}", series={f"Δ{name}": change}, ylabel=unit,
                         bounds={"+Δmax": du_max[j], "−Δmax": -du_max[j]}))
    times = {label: Line(trace[col] * 1e3, color=color, style="steps")
             for col, label, color in (("ctrl_time_s", "controller", TRUE), ("est_time_s", "estimator", HAT))
             if has(trace, col)}
    if times:
        figs.append(plot(f"time per step [ms]{racing}", series=times, ylabel="ms"))
    if has(trace, "ey"):
        hw = views.half_width
        series = {"ey": Line(trace["ey"], color=TRUE)}
        bounds = {"+half width": hw, "−half width": -hw} if hw is not None else {}
        if has(trace, "s") and all(has(views.track, c) for c in ("s", "width_left", "width_right")):
            # a track whose widths vary: its borders at the car's progress
            series["width left"] = Line(np.interp(trace["s"], views.track["s"], views.track["width_left"]),
                                        color=BOUND, dash=True)
            series["−width right"] = Line(-np.interp(trace["s"], views.track["s"], views.track["width_right"]),
                                          color=BOUND, dash=True)
            bounds = {}
        figs.append(plot(f"lateral error e_y [m]{racing}", series=series, ylabel="m", bounds=bounds))
    if has(trace, "s"):
        figs.append(plot(f"progress s [m]{racing}", series={"s": Line(trace["s"], color=TRUE)}, ylabel="m"))
    for title, (ylabel, series) in column_plots(trace, views.columns).items():
        figs.append(plot(f"{title}{racing}", series=series, ylabel=ylabel))
    if has(trace, "X") and has(trace, "Y"):
        figs.append(_xy(trace, views))
        if has(views.cones, "X"):
            figs.append(_xy(trace, views, course=True))
    return figs


def column_plots(trace: Columns, columns: Mapping[str, InfoColumn] | None) -> dict[str, tuple[str, dict[str, Line]]]:
    """Plot title -> (y label, series) of the declared info columns (None: `UNDECLARED_COLUMNS`), in their
    order: a flag when some step raised it, a diagnostic with a plot group when it has a value."""
    plots: dict[str, tuple[str, dict[str, Line]]] = {}
    for name, column in (UNDECLARED_COLUMNS if columns is None else columns).items():
        title = column.plot
        flag = column.kind in FLAG_LABELS
        if title is None or not has(trace, name) or (flag and not np.nansum(np.abs(trace[name])) > 0):
            continue
        ylabel, series = plots.setdefault(title, (FLAG_LABELS.get(column.kind, column.unit), {}))
        series[column.label or name] = Line(trace[name], color=column.color, style="steps" if flag else "line")
    return plots


def _worst(error: np.ndarray) -> float | None:
    """The error of the largest magnitude, with its sign (None when there is none)."""
    fin = error[np.isfinite(error)]
    return float(fin[np.argmax(np.abs(fin))]) if fin.size else None


def _xy(trace: Columns, views: RunViews, course: bool = False) -> Html:
    """The car's path coloured by speed over the track's centre line and borders (track.csv), the path of a path
    reference (path.csv) and the ISO 3888-2 cones, those the car hit in red (cones.csv); `course`: the same with
    the lateral scale stretched (a long narrow course)."""
    track, cones = views.track, views.cones
    speed = None
    if has(trace, "vx"):
        speed = np.hypot(trace["vx"], np.nan_to_num(trace["vy"])) if "vy" in trace else trace["vx"]
    extra = {
        label: (track[cx], track[cy])
        for label, cx, cy in (("track centre", "X", "Y"), ("left border", "X_left", "Y_left"),
                              ("right border", "X_right", "Y_right"), ("racing line", "X_line", "Y_line"))
        if has(track, cx) and has(track, cy)
    }
    if has(views.path, "X") and has(views.path, "Y"):
        extra["reference path"] = (views.path["X"], views.path["Y"])
    points = {}
    if has(cones, "X") and has(cones, "Y"):
        hit = np.nan_to_num(cones.get("hit", np.zeros(len(cones["X"])))) > 0.5
        points = {label: (cones["X"][rows], cones["Y"][rows], colour)
                  for label, rows, colour in (("cones", ~hit, CONE), ("cones hit", hit, CONE_HIT)) if rows.any()}
    title = "XY path (colour: speed" + (f"; {len(cones['X'])} cones, hit in red" if points else "") + ")"
    if course:
        title = "ISO 3888-2 course, lateral scale stretched (colour: speed; cones hit in red)"
    return xy_plot(title, trace["X"], trace["Y"], speed, color_label="m/s", extra_paths=extra, points=points,
                   name="car", equal_aspect=not course, height=240 if course else 360)


OVERLAY_SIGNALS = (("vx", "vx [m/s]", "m/s"), ("omega", "ω [rad/s]", "rad/s"), ("vy_hat", "v̂y [m/s]", "m/s"))
OVERLAY_COLUMNS = ("time", *(signal for signal, _, _ in OVERLAY_SIGNALS))
"""The trace columns `overlay_figures` reads."""


def overlay_figures(traces: Sequence[tuple[str, Columns]], group: str) -> list[Html]:
    """One plot per signal of OVERLAY_SIGNALS with a series per run (named by the run), on the time grid of
    the longest run; signals no run has are left out."""
    runs = [(name, tr) for name, tr in traces if has(tr, "time")]
    if not runs:
        return []
    t = max((tr["time"] for _, tr in runs), key=len)
    figs = []
    for signal, title, unit in OVERLAY_SIGNALS:
        series = {name: on_grid(t, tr, signal) for name, tr in runs if has(tr, signal)}
        if series:
            figs.append(line_plot(title, t, series, xlabel="time [s]", ylabel=unit, group=group))
    return figs
