"""Recorded logs (docs/logs.md): one recording, possibly split over several files (one per topic, each with its
own time stamps and rate), joined on time and resampled to the bench's step.

- Files: CSV (a header row of column names, `#` comment lines, `,`, `;` or tab between columns, `.csv.gz` read
  as well; an empty cell is a missing sample) or ASAM MDF4 (`.mf4`/`.mdf`, through asammdf: each channel with its own time stamps).
- Time: `time: [t]` one column of seconds, or `time: [t_s, t_ns]` seconds + nanoseconds (as ROS writes stamps);
  the same column names in every CSV file (an MDF4 channel's time is its master channel). Stamps are made
  relative to the recording's first whole second before the nanoseconds are added, so epoch stamps keep their
  resolution.
- Signals: `signals: {bench signal: "stem.column" | "column" | null}` (stem: the file name without suffix; a bare
  column must be in exactly one file), times the unit factor `scale: {signal: factor}`.
- The step grid starts at the first command (delta) sample after every signal has started and ends at the
  last time every signal has samples. Inputs (delta, a): the command held until its next sample (zero-order
  hold, as a car's command bus holds it), averaged over each step [t_k, t_k + h), which is what the plant
  received over that step (a jittered stamp moves a change by a fraction of a step, not by a whole one).
  Measurements (vx, vy, omega): linear interpolation at t_k.
- Segments: a grid point is valid where every signal has samples no further apart than `max_gap` around it and
  the point is inside the vehicle envelope (speed range, |omega|, |delta|, the range of a: reversing and
  standstill fall outside); the valid runs of at least `min_steps` points are the recording's segments.
"""
from __future__ import annotations

import csv
import gzip
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbench.errors import InputError, suggestion
from testbench.vehicle import Vehicle

SIGNALS = ("delta", "a", "vx", "vy", "omega")
INPUTS = ("delta", "a")
"""Signals resampled as held commands; the others are measurements (interpolated)."""
REQUIRED = ("delta", "a", "vx", "omega")
"""Signals a recording must have; `vy` may be null (not measured)."""
MDF_SUFFIXES = (".mf4", ".mdf")


def _default_signals() -> dict[str, str | None]:
    return {s: s for s in SIGNALS}


@dataclass(frozen=True)
class LogFormat:
    """How to read a recording's files: time columns, signal mapping, unit factors, gap and segment limits."""

    time: tuple[str, ...] = ("time",)
    """One column of seconds, or [seconds, nanoseconds] (in every CSV file)."""
    signals: dict[str, str | None] = field(default_factory=_default_signals)
    """Bench signal -> "stem.column" or "column" (null: not measured; only vy may be)."""
    scale: dict[str, float] = field(default_factory=dict)
    """Unit factor per signal (e.g. omega: 0.0174533 for a gyro in deg/s)."""
    delay: dict[str, float] = field(default_factory=dict)
    """Seconds added to a signal's stamps (its latency relative to the others: a command acts this much later)."""
    max_gap: float | None = None
    """Longest time between two samples of a signal [s] that is still interpolated over; longer splits the
    recording. null: five times the signal's median sample period."""
    min_steps: int = 32
    """Shortest segment kept [steps]."""

    def __post_init__(self) -> None:
        if len(self.time) not in (1, 2):
            raise ValueError("time must name one column of seconds, or two: seconds and nanoseconds")
        unknown = sorted(set(self.signals) - set(SIGNALS)) + sorted(set(self.scale) - set(SIGNALS)) + sorted(
            set(self.delay) - set(SIGNALS))
        if unknown:
            raise ValueError(f"unknown signal {unknown[0]!r}; the bench's signals: {', '.join(SIGNALS)}")
        missing = [s for s in REQUIRED if s in self.signals and not self.signals[s]]
        if missing:
            raise ValueError(f"signals.{missing[0]} must name a column (only vy may be null)")
        if self.max_gap is not None and not self.max_gap > 0:
            raise ValueError(f"max_gap must be > 0 s, got {self.max_gap}")
        if self.min_steps < 2:
            raise ValueError(f"min_steps must be at least 2, got {self.min_steps}")

    def column(self, signal: str) -> str | None:
        """The column a signal is read from (its own name where the mapping does not mention it)."""
        return self.signals.get(signal, signal)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "") -> LogFormat:
        """From a settings mapping (`time`, `signals`, `scale`, `max_gap`, `min_steps`); a string `time` is one
        column. Errors name the key under `where`."""
        from testbench.blocks import settings_from

        return settings_from(cls, normalized(values), where)


@dataclass(frozen=True)
class LogReading:
    """The keys of a scenario's or settings' log section that say how to read a recording (those of `LogFormat`
    a user sets; the replay reference's settings and identification's `data:` extend them)."""

    time: tuple[str, ...] = ("time",)
    signals: dict[str, str | None] = field(default_factory=_default_signals)
    scale: dict[str, float] = field(default_factory=dict)
    delay: dict[str, float] = field(default_factory=dict)
    max_gap: float | None = None

    def log_format(self, where: str, **extra: Any) -> LogFormat:
        """The `LogFormat` these keys give (with `extra` fields); its checks' errors are input errors at `where`."""
        try:
            return LogFormat(time=self.time, signals=dict(self.signals), scale=dict(self.scale),
                             delay=dict(self.delay), max_gap=self.max_gap, **extra)
        except ValueError as exc:
            raise InputError(str(exc), key=where) from None


def normalized(values: Mapping[str, Any]) -> dict[str, Any]:
    """A log-reading mapping in its full form: a string `time` (or `log`) is a list of one, and `signals` names
    every signal (those left out: the column of their own name)."""
    out = dict(values)
    for key in ("time", "log"):
        if isinstance(out.get(key), str):
            out[key] = [out[key]]
    if isinstance(out.get("signals"), Mapping):
        out["signals"] = {**_default_signals(), **out["signals"]}
    return out


@dataclass
class Stream:
    """One signal as recorded: its file, column, time stamps (s, from the recording's origin) and values."""

    file: Path
    column: str
    stamps: np.ndarray
    values: np.ndarray

    def describe(self) -> dict[str, Any]:
        """Start, end, median rate and jitter (std of the sample period) of the stream."""
        period = np.diff(self.stamps)
        med = float(np.median(period)) if len(period) else math.nan
        return {"file": self.file.name, "column": self.column, "samples": len(self.stamps),
                "start_s": float(self.stamps[0]), "end_s": float(self.stamps[-1]),
                "rate_hz": 1.0 / med if med > 0 else math.nan,
                "jitter_s": float(np.std(period)) if len(period) else math.nan,
                "longest_gap_s": float(period.max()) if len(period) else math.nan}


@dataclass
class Recording:
    """A recording on the step grid: the signals at t_k (inputs: averaged over [t_k, t_k + h)) and its segments."""

    name: str
    files: list[Path]
    step: float
    time: np.ndarray
    """(N,) grid times, from the recording's origin [s]."""
    values: dict[str, np.ndarray]
    """Signal -> (N,); vy is NaN where not measured."""
    covered: np.ndarray
    """(N,) every signal has samples around t_k (no gap)."""
    inside: np.ndarray
    """(N,) inside the vehicle envelope."""
    segments: list[tuple[int, int]]
    """[start, stop) grid index ranges of the valid runs of at least min_steps points."""
    streams: dict[str, Stream]
    origin: float
    """Whole second subtracted from every stamp."""

    @property
    def measures_vy(self) -> bool:
        return bool(np.isfinite(self.values["vy"]).any())

    def states(self) -> np.ndarray:
        """(N, 3) [vx, vy, omega]."""
        return np.column_stack([self.values[s] for s in ("vx", "vy", "omega")])

    def inputs(self) -> np.ndarray:
        """(N, 2) [delta, a] held over each step."""
        return np.column_stack([self.values[s] for s in INPUTS])

    def describe(self) -> dict[str, Any]:
        """Files, streams (rates, jitter, gaps), the grid, the time alignment of the files and the segments."""
        starts = {s: st.stamps[0] for s, st in self.streams.items()}
        first = min(starts.values())
        n = len(self.time)
        return {"name": self.name, "files": [str(f) for f in self.files], "step": self.step,
                "streams": {s: st.describe() for s, st in self.streams.items()},
                "alignment": {"grid_start_s": float(self.time[0]) if n else math.nan,
                              "start_offset_s": {s: float(t - first) for s, t in starts.items()},
                              "anchor": "the first delta sample after every signal has started"},
                "grid_steps": n, "covered_steps": int(self.covered.sum()), "inside_steps": int(self.inside.sum()),
                "segments": [[int(a), int(b)] for a, b in self.segments],
                "segment_steps": int(sum(b - a for a, b in self.segments)),
                "vy": "measured" if self.measures_vy else "reconstructed"}


@dataclass
class LogFile:
    """A file's columns: their values and stamps (CSV: one time base for all; MDF4: per channel)."""

    path: Path
    stem: str
    columns: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """column -> its stamps as (seconds, fraction of a second) arrays."""
    values: dict[str, np.ndarray] = field(default_factory=dict)
    names: tuple[str, ...] = ()


def _stem(path: Path) -> str:
    name = path.name.removesuffix(".gz")
    return name.rsplit(".", 1)[0] if "." in name else name


def _delimiter(text: str) -> str:
    """The column separator of a CSV text: of `,`, `;` and tab, the one its header line has most of (data loggers
    with a decimal comma write `;`)."""
    header = next((ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
    return max((",", ";", "\t"), key=header.count)


def _read_csv(path: Path, time: Sequence[str]) -> LogFile:
    opener = gzip.open if path.name.endswith(".gz") else open
    try:
        with opener(path, "rt", newline="", encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise InputError(f"cannot read the log: {exc.strerror or exc}", file=str(path)) from None
    except UnicodeDecodeError:
        raise InputError("not a text (CSV) file", file=str(path)) from None
    header: list[str] | None = None
    rows: list[list[float]] = []
    lines: list[int] = []
    for line, cells in enumerate(csv.reader(io.StringIO(text), delimiter=_delimiter(text)), start=1):
        if not cells or cells[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in cells]
            missing = [t for t in time if t not in header]
            if missing:
                raise InputError(f"no time column {missing[0]!r} (columns: {', '.join(header)}); set `time:`",
                                 file=str(path), line=line)
            continue
        if len(cells) != len(header):
            raise InputError(f"{len(cells)} values, the header has {len(header)} columns", file=str(path), line=line)
        row = []
        for name, cell in zip(header, cells):
            try:
                row.append(float(cell) if cell.strip() else math.nan)
            except ValueError:
                raise InputError(f"column {name!r}: {cell.strip()!r} is not a number", file=str(path),
                                 line=line) from None
        rows.append(row)
        lines.append(line)
    if header is None:
        raise InputError("empty log (no header row)", file=str(path))
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    index = {name: i for i, name in enumerate(header)}
    secs = data[:, index[time[0]]]
    frac = data[:, index[time[1]]] * 1e-9 if len(time) == 2 else np.zeros(len(data))
    bad = np.flatnonzero(~np.isfinite(secs + frac))
    if bad.size:
        raise InputError(f"time column {time[0]!r}: missing or not finite", file=str(path), line=lines[bad[0]])
    table = LogFile(path, _stem(path), names=tuple(header))
    for name, i in index.items():
        if name not in time:
            table.columns[name] = (secs, frac)
            table.values[name] = data[:, i]
    return table


def _read_mdf(path: Path, wanted: set[str]) -> LogFile:
    try:
        import asammdf
    except ImportError:
        from testbench.trace import EXTRA_HINT

        raise InputError(f"reading MDF4 logs needs asammdf: {EXTRA_HINT}", file=str(path)) from None
    try:
        mdf = asammdf.MDF(path)
    except Exception as exc:  # noqa: BLE001 - asammdf raises many kinds for a file that is no MDF
        raise InputError(f"not an MDF file: {exc}", file=str(path)) from None
    table = LogFile(path, _stem(path))
    try:
        table.names = tuple(n for n in mdf.channels_db if n not in ("time", "t"))
        for name in wanted & set(table.names):
            group, index = mdf.channels_db[name][0]
            sig = mdf.get(name, group=group, index=index)
            table.columns[name] = (np.asarray(sig.timestamps, dtype=float), np.zeros(len(sig.timestamps)))
            table.values[name] = np.asarray(sig.samples, dtype=float)
    finally:
        mdf.close()
    return table


def _read(path: Path, fmt: LogFormat, wanted: set[str]) -> LogFile:
    if not path.is_file():
        raise InputError("no such log file", file=str(path))
    if path.suffix.lower() in MDF_SUFFIXES:
        return _read_mdf(path, wanted)
    return _read_csv(path, fmt.time)


def _resolve(spec: str, tables: Sequence[LogFile], signal: str) -> tuple[LogFile, str]:
    """The file and column of "stem.column" or a bare "column" (unique over the files)."""
    for table in tables:
        if spec.startswith(table.stem + ".") and spec[len(table.stem) + 1:] in table.values:
            return table, spec[len(table.stem) + 1:]
    holders = [t for t in tables if spec in t.values]
    if len(holders) == 1:
        return holders[0], spec
    if len(holders) > 1:
        raise InputError(f"column {spec!r} is in {len(holders)} files ({', '.join(t.path.name for t in holders)}): "
                         f"write it as 'stem.column'", key=f"signals.{signal}")
    names = sorted(f"{t.stem}.{c}" for t in tables for c in t.names)
    raise InputError(f"no column {spec!r} in {', '.join(t.path.name for t in tables)}{suggestion(spec, names)}",
                     key=f"signals.{signal}")


def _wanted(fmt: LogFormat) -> set[str]:
    """Every column name a signal may mean (with and without a stem), for the MDF reader's lazy channel load."""
    out = set()
    for s in SIGNALS:
        spec = fmt.column(s)
        if spec:
            out.add(spec)
            out.update(spec.split(".", i)[-1] for i in range(1, spec.count(".") + 1))
    return out


def _held_average(stamps: np.ndarray, values: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """The mean over [start, stop) of the signal held from each stamp to the next, and after the last one
    (exact integral)."""
    cum = np.concatenate([[0.0], np.cumsum(values[:-1] * np.diff(stamps))])

    def integral(t: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(stamps, t, side="right") - 1, 0, len(stamps) - 1)
        return cum[i] + values[i] * (t - stamps[i])

    return (integral(stop) - integral(start)) / (stop - start)


def _gaps(stream: Stream, max_gap: float | None, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Per step [start, stop): True where it overlaps a gap of the stream longer than max_gap."""
    period = np.diff(stream.stamps)
    limit = max_gap if max_gap is not None else 5.0 * float(np.median(period))
    bad = np.flatnonzero(period > limit)
    out = np.zeros(len(start), dtype=bool)
    for i in bad:  # the open gap (stamp_i, stamp_i+1)
        out |= (stop > stream.stamps[i]) & (start < stream.stamps[i + 1])
    return out


def read_files(files: Sequence[str | Path], fmt: LogFormat) -> list[LogFile]:
    """The files of a recording, read (the columns `fmt` may need)."""
    paths = [Path(f) for f in files]
    if not paths:
        raise InputError("a recording needs at least one file")
    wanted = _wanted(fmt)
    return [_read(p, fmt, wanted) for p in paths]


def read_recording(files: Sequence[str | Path], fmt: LogFormat, step: float, envelope: Vehicle | None = None,
                   name: str | None = None) -> Recording:
    """Read a recording's files, join them on time and resample them to `step` (module docstring)."""
    return join(read_files(files, fmt), fmt, step, envelope, name)


def join(tables: Sequence[LogFile], fmt: LogFormat, step: float, envelope: Vehicle | None = None,
         name: str | None = None) -> Recording:
    """Join a recording's files on time and resample them to `step`."""
    paths = [t.path for t in tables]
    origin = math.floor(min(float(np.min(t.columns[c][0])) for t in tables for c in t.columns) if any(
        t.columns for t in tables) else 0.0)
    streams: dict[str, Stream] = {}
    for signal in SIGNALS:
        spec = fmt.column(signal)
        if spec is None or (signal == "vy" and spec == "vy" and not any("vy" in t.values for t in tables)):
            continue  # not measured (the default name `vy` in no file: not recorded either)
        table, column = _resolve(spec, tables, signal)
        secs, frac = table.columns[column]
        stamps = (secs - origin) + frac + fmt.delay.get(signal, 0.0)
        samples = table.values[column] * fmt.scale.get(signal, 1.0)
        keep = np.isfinite(samples)
        order = np.argsort(stamps[keep], kind="stable")
        stamps, samples = stamps[keep][order], samples[keep][order]
        stamps, first = np.unique(stamps, return_index=True)
        if len(stamps) < 2:
            raise InputError(f"column {column!r} has fewer than 2 samples", file=str(table.path),
                             key=f"signals.{signal}")
        streams[signal] = Stream(table.path, column, stamps, samples[first])
    begin = max(s.stamps[0] for s in streams.values())
    end = min(s.stamps[-1] for s in streams.values())
    cmd = streams["delta"].stamps
    anchor = cmd[np.searchsorted(cmd, begin)] if cmd[-1] >= begin else begin
    n = math.floor((end - anchor) / step + 1e-9) + 1 if end > anchor else 0
    if n < 2:
        raise InputError(f"the files' signals overlap for {max(0.0, end - begin):.3g} s only: less than two steps "
                         f"of {step:g} s", file=str(paths[0]))
    time = anchor + step * np.arange(n)
    stop = time + step
    values: dict[str, np.ndarray] = {}
    covered = np.ones(n, dtype=bool)
    for signal in SIGNALS:
        stream = streams.get(signal)
        if stream is None:
            values[signal] = np.full(n, np.nan)
            continue
        if signal in INPUTS:
            values[signal] = _held_average(stream.stamps, stream.values, time, stop)
            covered &= ~_gaps(stream, fmt.max_gap, time, stop)
        else:
            values[signal] = np.interp(time, stream.stamps, stream.values)
            covered &= ~_gaps(stream, fmt.max_gap, time, time)
    inside = (envelope or Vehicle()).inside(values)
    segments = _runs(covered & inside, fmt.min_steps)
    name = name or (paths[0].parent.name if len(paths) > 1 else _stem(paths[0]))
    return Recording(name, paths, step, time, values, covered, inside, segments, streams, float(origin))


def _runs(mask: np.ndarray, min_len: int) -> list[tuple[int, int]]:
    """[start, stop) of the runs of True of at least min_len elements."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops) if b - a >= min_len]
