"""`testbench export`: a real run's trace read back by asammdf and pyarrow with every channel, unit and value."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbench import run_scenario
from testbench.trace import UNITS, UNITS_FILE, Trace

asammdf = pytest.importorskip("asammdf")
pq = pytest.importorskip("pyarrow.parquet")

SCENARIO = {"name": "step", "duration": 1.0, "seed": 3, "plant": {"initial": {"vx": 1.0}},
            "noise": {"vx": {"std": 0.01}, "omega": {"std": 0.01}},
            "reference": {"type": "signals", "delta": {"type": "step", "initial": 0.0, "final": 0.1, "time": 0.3},
                          "a": 0.981},
            "estimator": {"type": "ekf"}, "controller": {"type": "open-loop"}}


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "testbench", *args], capture_output=True, text=True,
                          check=False, timeout=300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, barc_fmu) -> Path:
    out = tmp_path_factory.mktemp("runs")
    run_scenario(SCENARIO, out)
    return out / "step"


def test_the_units_companion_keeps_the_csv_header(run_dir):
    header = (run_dir / "trace.csv").read_text().splitlines()[0].split(",")
    units = json.loads((run_dir / UNITS_FILE).read_text())
    assert list(units) == header and header[0] == "time"
    assert {k: units[k] for k in UNITS} == UNITS and units["vx"] == "m/s" and units["delta"] == "rad"


def test_mf4_round_trip_every_channel_unit_and_value(run_dir, tmp_path):
    done = cli("export", str(run_dir), "--format", "mf4", "--out", str(tmp_path / "run.mf4"))
    assert done.returncode == 0, done.stderr
    trace = Trace.from_csv(run_dir / "trace.csv")
    units = json.loads((run_dir / UNITS_FILE).read_text())
    mdf = asammdf.MDF(tmp_path / "run.mf4")
    try:
        names = [c.name for c in mdf.groups[0].channels]
        assert names == trace.columns  # the master channel `time` first, then every column in order
        for name in trace.columns[1:]:
            sig = mdf.get(name)
            assert sig.unit == units[name]
            np.testing.assert_array_equal(sig.samples, trace[name])  # exact, NaN where the trace has NaN
            np.testing.assert_array_equal(sig.timestamps, trace.time)
        assert mdf.groups[0].channels[0].unit == "s"
        comment = mdf.header.comment
        assert "provenance" in comment and "step" in comment and "seed" in comment
    finally:
        mdf.close()
    assert [p.name for p in tmp_path.iterdir()] == ["run.mf4"]  # no temporary file left
    assert (tmp_path / "run.mf4").stat().st_mode & 0o044 == (run_dir / "trace.csv").stat().st_mode & 0o044


def test_parquet_round_trip_with_units(run_dir, tmp_path):
    assert cli("export", str(run_dir), "--format", "parquet").returncode == 0
    table = pq.read_table(run_dir / "trace.parquet")
    trace = Trace.from_csv(run_dir / "trace.csv")
    assert table.column_names == trace.columns
    units = json.loads(table.schema.metadata[b"units"])
    assert units == json.loads((run_dir / UNITS_FILE).read_text())
    for name in trace.columns:
        np.testing.assert_array_equal(table.column(name).to_numpy(), trace[name])
        assert table.schema.field(name).metadata[b"unit"].decode() == units[name]
    assert json.loads(table.schema.metadata[b"provenance"])["provenance"]["seed"] == 3


def test_csv_export_and_to_pandas(run_dir, tmp_path):
    assert cli("export", str(run_dir), "--format", "csv", "--out", str(tmp_path / "t.csv")).returncode == 0
    assert (tmp_path / "t.csv").read_text() == (run_dir / "trace.csv").read_text()
    assert json.loads((tmp_path / "t.units.json").read_text()) == json.loads((run_dir / UNITS_FILE).read_text())
    trace = Trace.from_csv(run_dir / "trace.csv")
    frame = Trace({"vx": trace["vx"], "time": trace.time}).to_pandas()
    assert list(frame.columns) == ["time", "vx"] and frame.attrs["units"]["vx"] == "m/s"
    np.testing.assert_array_equal(frame["vx"].to_numpy(), trace["vx"])


def test_bad_run_folders_exit_2(run_dir, tmp_path):
    import shutil

    (tmp_path / "two" / "a").mkdir(parents=True)
    shutil.copy(run_dir / "trace.csv", tmp_path / "two" / "a")
    shutil.copytree(tmp_path / "two" / "a", tmp_path / "two" / "b")
    done = cli("export", str(tmp_path / "two"))
    assert done.returncode == 2 and "export one of them" in done.stderr and "a, b" in done.stderr
    done = cli("export", str(run_dir.parent), "--format", "csv")  # a results folder of one run: that run
    assert done.returncode == 0 and (run_dir / "trace.export.csv").is_file()
    assert "Traceback" not in done.stderr
    assert cli("export", str(tmp_path / "nothing")).returncode == 2


@pytest.mark.parametrize("fmt, module", [("mf4", "asammdf"), ("parquet", "pyarrow")])
def test_a_missing_library_names_the_install_command(run_dir, fmt, module):
    code = (f"import sys; sys.modules[{module!r}] = None; from testbench.cli import main; "
            f"sys.exit(main(['export', {str(run_dir)!r}, '--format', {fmt!r}]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False, timeout=120)
    assert done.returncode == 2 and "pip install 'testbench[export]'" in done.stderr and module in done.stderr
    assert "Traceback" not in done.stderr
