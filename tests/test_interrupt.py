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


def assert_marked_interrupted(out: Path, finished: list[str], unfinished: list[str], signal_name: str) -> None:
    """The suite files of an interrupted suite say so, a CI dashboard shows it incomplete: summary.json lists
    every run, the unfinished as `skipped` with the reason; junit.xml has them as skipped testcases; the report
    opens with a banner naming them."""
    reason = f"not run: the suite was interrupted ({signal_name}) before this run finished; --resume runs it"
    summary = {s["scenario"]: s for s in json.loads((out / "summary.json").read_text())}
    assert sorted(summary) == sorted(finished + unfinished)
    assert all(summary[n]["status"] == "passed" for n in finished)
    assert all(summary[n]["status"] == "skipped" and summary[n]["error"] == reason for n in unfinished)
    assert all(summary[n]["sweep"]["base"] == "long" for n in unfinished)  # what the run would have been
    junit = ET.parse(out / "junit.xml").getroot()
    assert (junit.get("tests"), junit.get("skipped"), junit.get("failures")) == (str(len(summary)),
                                                                                 str(len(unfinished)), "0")
    skipped = {c.get("name").split(" ")[0]: c.find("skipped") for c in junit.iter("testcase")}
    assert sorted(skipped) == sorted(summary)
    assert all((skipped[n] is None) == (n in finished) for n in summary)
    assert all(skipped[n].get("message") == reason for n in unfinished)
    page = (out / "index.html").read_text()
    assert all(n in page for n in finished)
    start = page.index('id="unfinished"')
    banner = page[start:page.index("</section>", start)]
    assert f"{len(unfinished)} of {len(summary)} runs did not finish" in banner and reason in banner
    assert all(n in banner for n in unfinished) and f"{len(unfinished)} not run" in page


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
    name = signal.Signals(sig).name
    unfinished = sorted({f"long--{i:03d}" for i in range(8)} - set(finished))
    assert_marked_interrupted(out, finished, unfinished, name)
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
    assert "kept 0 finished runs" in text
    assert_marked_interrupted(out, [], [f"long--{i:03d}" for i in range(8)], "SIGINT")


def grandchildren(pid: int) -> list[int]:
    """The processes whose parent's parent is `pid` (from /proc): a suite's worker processes, forked by its fork
    server."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
    return [p for p, parent in parents.items() if parents.get(parent) == pid]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_while_validating_says_nothing_ran_and_writes_nothing(barc_fmu, tmp_path, sig):
    """A signal while the suite is still being validated (its workers build every sweep variant): the command
    says nothing ran and nothing was written, and that is so: no results folder, no reports/, no history."""
    mu = ", ".join(f"{0.01 + 1e-5 * i:.5f}" for i in range(400))  # 400 plant variants to build: many seconds
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "big.yaml").write_text(f"name: big\nduration: 0.5\nsweep:\n  grid:\n"
                                                     f"    plant.parameters.mu: [{mu}]\n")
    run = Run("--jobs", "2", cwd=tmp_path)
    deadline = time.monotonic() + 120
    while not grandchildren(run.proc.pid):  # a worker process: validation has started
        assert time.monotonic() < deadline and run.proc.poll() is None, "\n".join(run.lines)
        time.sleep(0.05)
    time.sleep(0.5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenarios"], "the test sent its signal too late"
    sent = run.signal(sig, group=sig == signal.SIGINT)
    code, ended = run.end()
    text = "\n".join(run.lines)
    assert code == 130 and ended - sent < EXIT_WITHIN_S, text
    name = signal.Signals(sig).name
    assert run.lines == [(f"interrupted ({name}) while validating the scenarios: nothing ran and nothing was "
                          "written (no results folder, no history)")], text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenarios"]


def test_a_killed_suite_leaves_files_that_show_it_unfinished(barc_fmu, tmp_path):
    """The suite files written while a suite runs list the runs not finished yet as skipped: a suite killed
    outright (SIGKILL: no handler runs) leaves a summary.json and junit.xml that do not look complete."""
    (tmp_path / "suite.yaml").write_text(SUITE.format(duration=600.0))
    out = tmp_path / "out"
    run = Run("suite.yaml", "--out", str(out), "--jobs", "1", cwd=tmp_path)
    deadline = time.monotonic() + 240
    while not (out / "summary.json").is_file():  # written SUITE_FILES_EVERY_S after the first run finished
        assert time.monotonic() < deadline and run.proc.poll() is None, "\n".join(run.lines)
        time.sleep(0.05)
    os.killpg(run.proc.pid, signal.SIGKILL)
    run.end()
    summary = json.loads((out / "summary.json").read_text())
    done = [s["scenario"] for s in summary if s["status"] == "passed"]
    pending = [s for s in summary if s["status"] == "skipped"]
    assert len(summary) == 8 and done and pending and len(done) + len(pending) == 8
    assert all(s["error"].startswith("not finished: the suite was still running when this file was written")
               for s in pending)
    junit = ET.parse(out / "junit.xml").getroot()
    assert junit.get("tests") == "8" and junit.get("skipped") == str(len(pending))
