"""The notebook API: the lazy top-level names, the package's type marker, the trace's repr."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import testbench
from testbench.trace import COLUMNS, Trace


def test_lazy_names_are_listed_and_imported_on_first_use():
    assert {"TSModel", "run_scenario", "__version__"} <= set(dir(testbench))
    assert set(testbench.__all__) <= set(dir(testbench))
    code = ("import sys, testbench; before = 'testbench.run' in sys.modules; f = testbench.run_scenario; "
            "from testbench.run import run_scenario; print(before, f is run_scenario, "
            "testbench.TSModel.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "testbench.model.tsmodel"]


def test_the_package_says_it_is_typed():
    assert (Path(testbench.__file__).parent / "py.typed").is_file()


def test_trace_repr_gives_rows_span_and_the_added_columns():
    n = 90
    cols = {name: np.zeros(n) for name in COLUMNS}
    cols["time"] = np.arange(n) / 30
    assert repr(Trace(cols)) == f"<Trace 90 rows x {len(COLUMNS)} columns, t = 0 .. 2.96667 s; " \
                                f"{len(COLUMNS)} standard columns>"
    extra = [f"info_{i}" for i in range(10)]
    text = repr(Trace({**cols, **{name: np.ones(n) for name in extra}}))
    assert text.endswith("+ 10 more: info_0, info_1, info_2, info_3, info_4, info_5, info_6, info_7, ...>")
    assert repr(Trace({})) == "<Trace 0 rows x 0 columns; 0 standard columns>"
