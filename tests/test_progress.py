"""Progress: one live line on a terminal (rich), the plain per-run lines with swept values when piped."""
from __future__ import annotations

import json
import os
import pty
import re
import subprocess
import sys

from scenarios_data import SWEEP

SMALL = {**SWEEP, "duration": 1.0}  # 8 runs


def test_piped_output_has_a_line_per_run_with_its_swept_values(barc_fmu, tmp_path):
    (tmp_path / "s.yaml").write_text(json.dumps(SMALL))
    done = subprocess.run([sys.executable, "-m", "testbench", "run", str(tmp_path / "s.yaml"), "--out",
                           str(tmp_path / "out"), "--executor", "inline"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("[")]
    assert len(lines) == 8 and "\x1b" not in done.stderr
    assert re.fullmatch(r"\[4/8\] sweep--001-001 \(mu=0\.08 noise\.scale=100 seed=1\): passed \(\d+\.\d\d s\)", lines[3])


def test_terminal_gets_one_live_progress_line(barc_fmu, tmp_path):
    (tmp_path / "s.yaml").write_text(json.dumps({**SMALL, "criteria": {"rmse_vx": {"max": 0.22}},
                                                 "sweep": {**SMALL["sweep"], "grid": {
                                                     **SMALL["sweep"]["grid"], "plant.parameters.mu": [0.08, 0.002]}}}))
    leader, follower = pty.openpty()
    env = {k: v for k, v in os.environ.items() if k != "CI"} | {"TERM": "xterm", "COLUMNS": "150"}
    proc = subprocess.Popen([sys.executable, "-m", "testbench", "run", str(tmp_path / "s.yaml"), "--out",
                             str(tmp_path / "out"), "--executor", "inline"], stdout=subprocess.PIPE, stderr=follower,
                            env=env)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(300)
    os.close(leader)
    screen = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode(errors="replace"))  # colours
    assert re.search(r"runs .* 8/8 · 4 failed · 0 error · \d+:\d\d:\d\d elapsed · ETA", screen), screen
    passed_lines = re.findall(r"\[\d/8\] \S+ \([^)]*\): passed", screen)
    failed_lines = re.findall(r"\[\d/8\] \S+ \(mu=0\.002[^)]*\): failed", screen)
    assert passed_lines == [] and len(failed_lines) == 4  # failures above the live line, no line per passed run
