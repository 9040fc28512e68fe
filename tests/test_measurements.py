"""No measurement in the code's prose: docstrings and comments of testbench/ say what and why; timings and the
dates they were taken on go to docs/performance.md (`testbench bench --markdown` writes its figures)."""
from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "testbench"

MEASUREMENT = re.compile(r"[0-9] ?(?:us|µs|ms|s)\b|20[0-9]{2}-[0-9]{2}")
"""A time figure (microseconds to seconds) or a date."""

NOT_MEASUREMENTS = {
    r"1/30 s": "the loop step",
    r"\d+\.\.\d+ s\b": "a criterion's time window (`rmse_vx[5..20 s]`)",
    r"from t = \d+ s": "a `stop_when` condition",
    r"speed target, 0\.5 s": "a filter's time constant (a setting)",
    r"loop step: 15 s": "a run's duration from its settings",
    r"(?:at )?least 3 s|>= 1 s": "a metric's definition",
    r"sweep of 5 s|\(5 s each\)": "the bench's workload",
    r"step takes 0\.23 s": "a time computed from the steering rate bound (0.34 rad at 0.05 rad per step)",
    r"after about 85 s": "the paper's racing-mode switch time (a setting of the experiment)",
    r"\(120 s on": "a scenario's duration",
    r"uses 1 ms|plant's 1 ms integration": "the plant FMU's integration step (a model parameter)",
}
"""Figures in prose that are settings, parameters or notation, not measurements, with why."""


def prose(source: str) -> list[tuple[int, str]]:
    """(line, text) of every comment and every string statement (module, class, function and attribute
    docstrings) of a Python source."""
    found = [(tok.start[0], tok.string) for tok in tokenize.generate_tokens(io.StringIO(source).readline)
             if tok.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            found.append((node.lineno, node.value.value))
    return sorted(found)


def measurements(source: str) -> list[tuple[int, str, str]]:
    """(line, figure, its context) of every time figure or date in the source's prose that no `NOT_MEASUREMENTS` entry
    covers (a docstring's figure is reported at the docstring's first line)."""
    hits = []
    for line, text in prose(source):
        allowed = [m.span() for pattern in NOT_MEASUREMENTS for m in re.finditer(pattern, text)]
        for m in MEASUREMENT.finditer(text):
            if not any(a <= m.start() and m.end() <= b for a, b in allowed):
                hits.append((line, m.group(0), text[max(0, m.start() - 30):m.end() + 10].replace("\n", " ")))
    return hits


def test_no_docstring_or_comment_carries_a_measurement():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 40
    found = [f"{path.relative_to(PACKAGE.parent)}:{line}: ...{context}..."
             for path in files for line, _, context in measurements(path.read_text(encoding="utf-8"))]
    assert found == [], "measurements belong in docs/performance.md:\n" + "\n".join(found)


def test_the_check_finds_timings_and_dates_and_leaves_parameters():
    source = '''"""Blend kernel: 22 us a point (2026-12-24)."""
STEP = 1 / 30  # the loop step, 1/30 s; a load took 0.9 ms
def f():
    """Window `rmse_vx[5..20 s]`; the call costs 1.4us."""
'''
    assert [(line, figure) for line, figure, _ in measurements(source)] == [
        (1, "2 us"), (1, "2026-12"), (2, "9 ms"), (4, "4us")]
