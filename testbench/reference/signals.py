"""Manoeuvres: time signals (constant, step, ramp, sine, chirp, sine-with-dwell, steps, table, random) and the
`signals` reference source that drives two channels with them.

Open-loop scenarios name the channels `delta` and `a` (the plant inputs); closed-loop scenarios name them `vx`
and `omega` (the references). Every signal is a vectorized function of time; `random` draws from the run's seed.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from testbench.blocks import DEFAULT_COLUMNS, PLANT_INPUTS, BlockContext
from testbench.errors import InputError, suggestion
from testbench.yamlio import read_text

Signal = Callable[[np.ndarray], np.ndarray]


def _num(spec: Mapping[str, Any], key: str, default: float | None = None, where: str = "") -> float:
    if key not in spec:
        if default is None:
            raise InputError(f"missing setting {key!r}", key=f"{where}.{key}" if where else key)
        return default
    value = spec[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{key!r} must be a number, got {value!r}", key=f"{where}.{key}" if where else key)
    return float(value)


def _sine_dwell(t: np.ndarray, amplitude: float, frequency: float, dwell: float, start: float) -> np.ndarray:
    """NHTSA sine with dwell: 3/4 of a sine period with a dwell at the second peak, then back to zero."""
    tau = t - start
    quarter = 0.25 / frequency
    w = 2 * np.pi * frequency
    out = np.zeros_like(tau)
    first = (tau >= 0) & (tau < 3 * quarter)
    out[first] = amplitude * np.sin(w * tau[first])
    held = (tau >= 3 * quarter) & (tau < 3 * quarter + dwell)
    out[held] = -amplitude
    last = (tau >= 3 * quarter + dwell) & (tau < 4 * quarter + dwell)
    out[last] = amplitude * np.sin(w * (tau[last] - dwell))
    return out


def _random(spec: Mapping[str, Any], rng: np.random.Generator, horizon: float, where: str) -> Signal:
    """Smooth random excitation: filtered Gaussian noise, scaled into [min, max], rate-limited."""
    lo, hi = _num(spec, "min", where=where), _num(spec, "max", where=where)
    if hi <= lo:
        raise InputError("'max' must be greater than 'min'", key=f"{where}.max")
    bandwidth = _num(spec, "bandwidth", 0.5, where)  # Hz
    rate = _num(spec, "rate", np.inf, where)  # per second
    from scipy.signal import lfilter  # imported on use: scipy.signal is slow to import

    dt = 0.01
    n = int(np.ceil(horizon / dt)) + 2
    alpha = 1.0 - np.exp(-2 * np.pi * bandwidth * dt)
    white = rng.standard_normal(n + 400)
    smooth = lfilter([alpha], [1.0, alpha - 1.0], white)[400:]  # first-order low-pass, settled
    smooth = (smooth - smooth.mean()) / (smooth.std() + 1e-12)
    values = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.tanh(smooth / 1.5)
    if np.isfinite(rate):
        limited = np.empty_like(values)
        limited[0] = values[0]
        step = rate * dt
        for i in range(1, n):
            limited[i] = limited[i - 1] + np.clip(values[i] - limited[i - 1], -step, step)
        values = limited
    grid = np.arange(n) * dt
    return lambda t: np.interp(t, grid, values)


def _table(spec: Mapping[str, Any], context: BlockContext, where: str) -> Signal:
    if "points" in spec:
        pts = np.asarray(spec["points"], dtype=float)
    elif "file" in spec:
        path = context.read_file(str(spec["file"]), f"{where}.file")
        try:
            rows = [r for r in csv.reader(read_text(path).splitlines()) if r and not r[0].lstrip().startswith("#")]
        except InputError as exc:
            raise InputError(f"cannot read table file: {exc.message}", file=str(path), key=f"{where}.file") from None
        column = spec.get("column", 1)
        try:
            header = rows[0]
            start = 0 if _is_number(header[0]) else 1
            col = header.index(column) if isinstance(column, str) else int(column)
            pts = np.array([[float(r[0]), float(r[col])] for r in rows[start:]])
        except (ValueError, IndexError) as exc:
            raise InputError(f"bad table (need a time column and a value column): {exc}", file=str(path),
                             key=f"{where}.file") from None
    else:
        raise InputError("a table needs 'points' or 'file'", key=where)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1 or np.any(np.diff(pts[:, 0]) < 0):
        raise InputError("table points must be [time, value] pairs with increasing time", key=where)
    interp = spec.get("interpolation", "linear")
    if interp == "previous":
        return lambda t: pts[np.clip(np.searchsorted(pts[:, 0], t, side="right") - 1, 0, len(pts) - 1), 1]
    if interp != "linear":
        raise InputError("interpolation must be 'linear' or 'previous'", key=f"{where}.interpolation")
    return lambda t: np.interp(t, pts[:, 0], pts[:, 1])


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


SIGNAL_SETTINGS = {
    "constant": ("value",),
    "step": ("initial", "final", "time", "rise_time"),
    "steps": ("times", "values"),
    "ramp": ("from", "to", "start", "end"),
    "sine": ("amplitude", "frequency", "offset", "phase", "start"),
    "chirp": ("amplitude", "f0", "f1", "start", "end", "offset"),
    "sine-dwell": ("amplitude", "frequency", "dwell", "start"),
    "table": ("points", "file", "column", "interpolation"),
    "random": ("min", "max", "bandwidth", "rate"),
    "sum": ("of",),
}
"""The settings of each signal type (docs/scenarios.md)."""
SIGNAL_TYPES = tuple(SIGNAL_SETTINGS)


def make_signal(spec: Any, context: BlockContext, rng: np.random.Generator, horizon: float, where: str) -> Signal:
    """Build a signal from a number (a constant) or a mapping with `type` and its settings."""
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        value = float(spec)

        def constant(t: np.ndarray) -> np.ndarray:
            return np.full_like(t, value, dtype=float)

        return constant
    if not isinstance(spec, Mapping) or "type" not in spec:
        raise InputError(f"a signal is a number or a mapping with 'type' (one of {', '.join(SIGNAL_TYPES)})", key=where)
    kind = spec["type"]
    unknown = [k for k in spec if k != "type" and k not in SIGNAL_SETTINGS.get(kind, spec)]
    if unknown:
        hint = suggestion(unknown[0], SIGNAL_SETTINGS[kind])
        raise InputError(f"unknown setting {unknown[0]!r} of a {kind} signal{hint}", key=f"{where}.{unknown[0]}")
    g = lambda key, default=None: _num(spec, key, default, where)  # noqa: E731
    if kind == "constant":
        v = g("value")
        return lambda t: np.full_like(t, v, dtype=float)
    if kind == "step":
        v0, v1, t0, rise = g("initial", 0.0), g("final"), g("time", 0.0), g("rise_time", 0.0)
        if rise > 0:
            return lambda t: v0 + (v1 - v0) * np.clip((t - t0) / rise, 0.0, 1.0)
        return lambda t: np.where(t >= t0, v1, v0)
    if kind == "steps":
        times, values = np.asarray(spec.get("times", []), float), np.asarray(spec.get("values", []), float)
        if len(values) != len(times) + 1 or np.any(np.diff(times) < 0):
            raise InputError("steps need increasing 'times' and one more 'values' than times", key=where)
        return lambda t: values[np.searchsorted(times, t, side="right")]
    if kind == "ramp":
        v0, v1, t0, t1 = g("from"), g("to"), g("start", 0.0), g("end")
        if t1 <= t0:
            raise InputError("ramp 'end' must be after 'start'", key=f"{where}.end")
        return lambda t: v0 + (v1 - v0) * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    if kind == "sine":
        amp, f, off, ph, t0 = g("amplitude"), g("frequency"), g("offset", 0.0), g("phase", 0.0), g("start", 0.0)
        return lambda t: off + np.where(t >= t0, amp * np.sin(2 * np.pi * f * (t - t0) + ph), 0.0)
    if kind == "chirp":
        from scipy.signal import chirp as _chirp  # imported on use (slow to import)

        amp, f0, f1, off = g("amplitude"), g("f0"), g("f1"), g("offset", 0.0)
        t0 = g("start", 0.0)
        t1 = g("end", t0 + horizon)
        return lambda t: off + np.where((t >= t0) & (t <= t1),
                                        amp * _chirp(t - t0, f0, t1 - t0, f1, phi=-90), 0.0)
    if kind == "sine-dwell":
        amp, f, dwell, t0 = g("amplitude"), g("frequency", 0.7), g("dwell", 0.5), g("start", 1.0)
        return lambda t: _sine_dwell(np.asarray(t, float), amp, f, dwell, t0)
    if kind == "table":
        return _table(spec, context, where)
    if kind == "random":
        return _random(spec, rng, horizon + 10.0, where)
    if kind == "sum":
        parts = [make_signal(s, context, rng, horizon, f"{where}.of[{i}]") for i, s in enumerate(spec.get("of", []))]
        if not parts:
            raise InputError("a sum needs a list 'of' signals", key=where)
        return lambda t: np.sum([p(t) for p in parts], axis=0)
    raise InputError(f"unknown signal type {kind!r}{suggestion(str(kind), SIGNAL_TYPES)}", key=f"{where}.type")


CHANNELS = (("delta", "a"), ("vx", "omega"))


CHUNK = 256
"""Steps whose preview rows `SignalReference` evaluates in one call of each signal."""


@dataclass
class SignalReference:
    """Reference source of two channels, each a time signal; the preview is the signals at t + i*h.

    On the master's time grid (t = k h) the rows of `CHUNK` steps are evaluated at once, at the same times
    (k h + i h) as one step's own call: the same numbers, for one vectorized call per signal and chunk instead of
    a dozen small numpy calls per step (docs/performance.md). Any other t is evaluated
    on its own."""

    names: tuple[str, str]
    channels: tuple[Signal, Signal]
    step: float
    info: dict[str, float] = field(default_factory=dict)
    _rows: np.ndarray = field(default_factory=lambda: np.empty((0, 0, 2)), repr=False)
    _first: int = field(default=0, repr=False)

    @property
    def columns(self) -> tuple[str, str]:
        """Its rows' columns: the plant inputs for `delta, a`, the references for `vx, omega`."""
        return PLANT_INPUTS if self.names == CHANNELS[0] else DEFAULT_COLUMNS

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        pass  # the rows are functions of time alone: those evaluated before a reset stay right

    def _evaluate(self, times: np.ndarray) -> np.ndarray:
        """Both channels at times (any shape) -> (*shape, 2)."""
        flat = times.ravel()
        return np.stack([self.channels[0](flat), self.channels[1](flat)], axis=1).reshape(*times.shape, 2)

    def make_step(self, t: float, plant: Mapping[str, float], n: int) -> np.ndarray:
        k = round(t / self.step) if math.isfinite(t) else None
        if k is None or k * self.step != t:  # off the grid
            return self._evaluate(t + self.step * np.arange(n))
        at = k - self._first
        if not (0 <= at < len(self._rows) and self._rows.shape[1] == n):
            self._first, at = k, 0
            self._rows = self._evaluate((np.arange(k, k + CHUNK) * self.step)[:, None] + self.step * np.arange(n))
        return self._rows[at].copy()


def signals_reference(settings: Mapping[str, Any], context: BlockContext) -> SignalReference:
    """`reference: {type: signals, delta: ..., a: ...}` (open loop) or `{vx: ..., omega: ...}` (closed loop)."""
    keys = set(settings) - {"type"}
    for names in CHANNELS:
        if keys <= set(names):
            break
    else:
        raise InputError(f"signal channels must be {{delta, a}} (open loop) or {{vx, omega}} (closed loop), got "
                         f"{sorted(keys)}", key="reference")
    rng = context.rng("reference")
    made = tuple(make_signal(settings.get(name, 0.0), context, rng, context.duration, f"reference.{name}")
                 for name in names)
    return SignalReference(names=names, channels=made, step=context.step)  # type: ignore[arg-type]
