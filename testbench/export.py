"""`testbench export`: a run's trace for other tools (docs/results.md).

- `mf4`: ASAM MDF 4 through asammdf: one channel group, `time` as its master channel, every other column a
  float64 channel with its unit; the run's provenance (metrics.json) in the file's header comment.
- `parquet`: through pyarrow: float64 columns in trace.csv's order, each field's unit in its metadata and
  `units` / `provenance` (JSON) in the schema's metadata.
- `csv`: trace.csv as it is, with its units companion `trace.units.json` (`<stem>.units.json` beside `--out`).

asammdf and pyarrow are the optional `export` extra; without them the command says how to install them (exit 2).
Every file is written atomically (a temporary file in the same folder, then renamed).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from testbench.atomic import write_file, write_json
from testbench.errors import InputError
from testbench.trace import EXTRA_HINT, UNITS_FILE, Trace

FORMATS = ("csv", "mf4", "parquet")
SUFFIX = {"csv": ".csv", "mf4": ".mf4", "parquet": ".parquet"}


def run_folder(path: Path) -> Path:
    """The run folder: `path` itself when it holds a trace.csv, else its only run (a results folder of one run);
    a results folder of several runs is refused, naming them."""
    if (path / "trace.csv").is_file():
        return path
    if not path.is_dir():
        raise InputError("no such run folder", file=str(path))
    runs = sorted(p.parent.name for p in path.glob("*/trace.csv"))
    if len(runs) == 1:
        return path / runs[0]
    hint = f"; it holds the runs {', '.join(runs[:5])}{', ...' if len(runs) > 5 else ''}: export one of them" \
        if runs else ""
    raise InputError(f"no trace.csv in this folder{hint}", file=str(path))


def run_trace(run_dir: Path) -> tuple[Trace, dict[str, Any]]:
    """The trace of a run folder and its metrics.json (empty when missing)."""
    csv = run_dir / "trace.csv"
    try:
        trace = Trace.from_csv(csv)
    except ValueError as exc:
        raise InputError(f"cannot read the trace: {exc}", file=str(csv)) from None
    if "time" not in trace:
        raise InputError("the trace has no 'time' column", file=str(csv), line=1)
    metrics = run_dir / "metrics.json"
    try:
        record = json.loads(metrics.read_text()) if metrics.is_file() else {}
    except json.JSONDecodeError as exc:
        raise InputError(f"not JSON: {exc.msg}", file=str(metrics), line=exc.lineno) from None
    return trace, record


def _units(trace: Trace, run_dir: Path) -> dict[str, str]:
    """The columns' units: the run's `trace.units.json` where it has them, else the bench's own."""
    units = trace.units()
    companion = run_dir / UNITS_FILE
    if companion.is_file():
        try:
            written = json.loads(companion.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"not JSON: {exc.msg}", file=str(companion), line=exc.lineno) from None
        units.update({k: str(v) for k, v in written.items() if k in units})
    return units


def _need(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise InputError(f"this format needs {module.split('.')[0]}: {EXTRA_HINT}") from None


def provenance_text(record: dict[str, Any]) -> str:
    """What a file's comment says of the run: scenario, status and provenance from metrics.json, as JSON."""
    keep = {k: record[k] for k in ("scenario", "status", "provenance") if k in record}
    return json.dumps({"source": "testbench", **keep}, sort_keys=True)


def write_mf4(trace: Trace, units: dict[str, str], record: dict[str, Any], out: Path) -> None:
    """ASAM MDF 4.10: `time` is the master channel, every other column one float64 channel with its unit."""
    asammdf = _need("asammdf")
    import numpy as np

    time = np.asarray(trace.time, dtype=np.float64)
    signals = [asammdf.Signal(samples=np.asarray(trace[name], dtype=np.float64), timestamps=time, name=name,
                              unit=units[name]) for name in trace.columns if name != "time"]
    mdf = asammdf.MDF(version="4.10")
    mdf.header.comment = provenance_text(record)
    mdf.append(signals, comment=record.get("scenario", "testbench trace"), units={"time": units["time"]})
    try:
        write_file(out, lambda tmp: mdf.save(tmp, overwrite=True, compression=0))
    finally:
        mdf.close()


def write_parquet(trace: Trace, units: dict[str, str], record: dict[str, Any], out: Path) -> None:
    """Parquet: float64 columns in order, the unit in each field's metadata and all units in the schema's."""
    pa = _need("pyarrow")
    pq = _need("pyarrow.parquet")
    fields = [pa.field(name, pa.float64(), metadata={"unit": units[name]}) for name in trace.columns]
    schema = pa.schema(fields, metadata={"units": json.dumps(units), "provenance": provenance_text(record)})
    table = pa.Table.from_arrays([pa.array(trace[name], type=pa.float64()) for name in trace.columns], schema=schema)
    write_file(out, lambda tmp: pq.write_table(table, tmp))


def write_csv(trace: Trace, units: dict[str, str], record: dict[str, Any], out: Path) -> None:
    """trace.csv's format, and its units beside it (`<stem>.units.json`)."""
    trace.to_csv(out)
    write_json(out.with_name(out.stem + ".units.json"), units)


WRITERS = {"mf4": write_mf4, "parquet": write_parquet, "csv": write_csv}


def export_run(run_dir: Path, fmt: str, out: Path | None = None) -> Path:
    """Write the run's trace in `fmt` (default file: `trace.mf4`, `trace.parquet` or `trace.export.csv` in the
    run folder; `run_dir` may also be a results folder of one run); returns the file."""
    if fmt not in WRITERS:
        raise InputError(f"unknown format {fmt!r}; allowed: {', '.join(FORMATS)}")
    run_dir = run_folder(run_dir)
    trace, record = run_trace(run_dir)
    if out is None:  # trace.csv itself is never overwritten
        out = run_dir / ("trace.export.csv" if fmt == "csv" else f"trace{SUFFIX[fmt]}")
    if out.is_dir():
        raise InputError("--out must be a file name, this is a folder", file=str(out))
    WRITERS[fmt](trace, _units(trace, run_dir), record, out)
    return out
