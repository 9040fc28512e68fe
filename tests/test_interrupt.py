"""Ctrl-C and SIGTERM on a real `testbench run` subprocess: nothing that finished is lost, the suite files and the
report are written for it, the message gives the exact --resume command, exit 130, and it is quick."""
from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from testbench.interrupt import GRACE_S

SUITE = """\
name: long
duration: {duration}
seed: 5
plant:
  initial: {{vx: 1.0}}
reference:
  type: signals
  vx: 1.3
  omega: {{type: sine, amplitude: 0.5, frequency: 0.3}}
controller: {{type: pi}}
sweep:
  grid:
    plant.parameters.mu: [0.05, 0.06, 0.07, 0.08, 0.09, 0.10, 0.11, 0.12]
"""
FINISHED = re.compile(r"^\[\d+/\d+\] (\S+)")
EXIT_WITHIN_S = GRACE_S + 5.0
"""Interrupt to exit: the grace, stopping the workers, writing summary, junit, report and history (generous:
the machine is shared; the measured worst case is in the README)."""


class Run:
    """`testbench run` in its own process group (as a shell starts it), its stderr read line by line."""

    def __init__(self, *args: str, cwd: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "testbench", "run", *args], cwd=cwd, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))

    def finished(self) -> list[str]:
        """The runs the console reported finished."""
        return [m.group(1) for line in self.lines if (m := FINISHED.match(line))]

    def wait_for(self, n_finished: int, timeout: float = 240.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.finished()) < n_finished:
            assert self.proc.poll() is None, "\n".join(self.lines)
            assert time.monotonic() < deadline, "\n".join(self.lines)
            time.sleep(0.05)

    def signal(self, sig: int, group: bool = True) -> float:
        """Send a signal to the whole process group (what Ctrl-C in a terminal does) or to the process."""
        (os.killpg if group else os.kill)(self.proc.pid, sig)
        return time.monotonic()

    def end(self, timeout: float = 120.0) -> tuple[int, float]:
        code = self.proc.wait(timeout)
        ended = time.monotonic()
        self._reader.join(10)
        return code, ended


def result_folders(out: Path) -> set[str]:
    return {p.parent.name for p in out.glob("*/metrics.json")}


@pytest.mark.parametrize("executor, sig, group", [
    ("process", signal.SIGINT, True),
    ("inline", signal.SIGINT, True),
    ("dask", signal.SIGINT, True),
    ("process", signal.SIGTERM, False),
])
def test_interrupt_keeps_every_finished_run_and_resumes(barc_fmu, tmp_path, executor, sig, group):
    if executor == "dask":
        pytest.importorskip("distributed")
    (tmp_path / "suite.yaml").write_text(SUITE.format(duration=600.0))  # ~1 s per run
    out = tmp_path / "out"
    run = Run("suite.yaml", "--out", str(out), "--jobs", "2", "--executor", executor, cwd=tmp_path)
    run.wait_for(2)
    sent = run.signal(sig, group)
    code, ended = run.end()
    text = "\n".join(run.lines)
    assert code == 130, text
    assert ended - sent < EXIT_WITHIN_S, text
    finished = run.finished()
    assert 2 <= len(finished) < 8, text  # some finished, some were stopped or never started
    # every run the console reported finished is kept, and nothing else
    assert result_folders(out) == set(finished), text
    assert sorted(s["scenario"] for s in json.loads((out / "summary.json").read_text())) == sorted(finished)
    junit = ET.parse(out / "junit.xml").getroot()
    assert int(junit.get("tests")) == len(finished)
    assert all(f"long--{r.split('--')[1]}" in (out / "index.html").read_text() for r in finished)
    name = signal.Signals(sig).name
    assert f"{name}: interrupting: no new runs start" in text
    assert re.search(rf"interrupted \({name}\): kept {len(finished)} finished runs .* in {re.escape(str(out))}", text)
    command = next(line for line in run.lines if line.startswith("resume with: ")).removeprefix("resume with: ")
    words = shlex.split(command)
    assert words[:2] == ["testbench", "run"] and f"--out {out} --resume" in command
    # the command finishes the run: the kept results stay, the others run
    before = {n: (out / n / "metrics.json").stat().st_mtime_ns for n in finished}
    done = subprocess.run([sys.executable, "-m", "testbench", *words[1:]], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert len(result_folders(out)) == 8 and all(f"[{n}] kept (passed, same inputs)" in done.stderr for n in finished)
    assert {n: (out / n / "metrics.json").stat().st_mtime_ns for n in finished} == before


def test_second_interrupt_stops_the_runs_now(barc_fmu, tmp_path):
    (tmp_path / "suite.yaml").write_text(SUITE.format(duration=6000.0))  # ~10 s per run: none finishes
    out = tmp_path / "out"
    run = Run("suite.yaml", "--out", str(out), "--jobs", "2", cwd=tmp_path)
    deadline = time.monotonic() + 120
    while not any(line.startswith("running 8 of 8") for line in run.lines):
        assert time.monotonic() < deadline and run.proc.poll() is None, "\n".join(run.lines)
        time.sleep(0.05)
    time.sleep(1.0)  # the workers are simulating
    run.signal(signal.SIGINT)
    time.sleep(0.3)
    second = run.signal(signal.SIGINT)
    code, ended = run.end()
    text = "\n".join(run.lines)
    assert code == 130 and "SIGINT again: stopping the runs in progress now" in text, text
    assert ended - second < GRACE_S, text  # without the second signal the runs would get the whole grace
    assert run.finished() == [] and result_folders(out) == set()
    assert json.loads((out / "summary.json").read_text()) == [] and "kept 0 finished runs" in text
