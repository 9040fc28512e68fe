"""Property tests: malformed scenarios get an InputError that names the file (and key and line), nothing else.

Hypothesis mutates a valid scenario with one invalidating change at a time, and also feeds arbitrary text;
`validate` must answer every case with an InputError (or accept it, for arbitrary text that happens to be valid).
"""
from __future__ import annotations

import subprocess
import sys

import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from testbench.errors import InputError
from testbench.loop import validate

VALID = {
    "duration": 2.0,
    "plant": {"initial": {"vx": 1.0}, "parameters": {"mu": 0.1}},
    "reference": {"type": "signals", "vx": {"type": "step", "initial": 1.0, "final": 1.5, "time": 0.5},
                  "omega": 0.2},
    "controller": {"type": "pi", "kp_speed": 2.0},
    "estimator": {"type": "measured"},
    "criteria": {"rmse_vx": {"max": 0.1}},
}
names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)
not_a_number = st.one_of(st.text(max_size=5), st.lists(st.integers(), max_size=2), st.booleans(), st.none())


def _set(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


MUTATIONS = {
    "unknown top-level key": lambda d, draw: d.__setitem__(draw(names.filter(lambda n: n not in SCHEMA_KEYS)), 1),
    "duration not a number": lambda d, draw: d.__setitem__("duration", draw(not_a_number)),
    "duration not positive": lambda d, draw: d.__setitem__("duration", draw(st.floats(max_value=0.0, allow_nan=False))),
    "step does not divide": lambda d, draw: d.update(step=draw(st.sampled_from([0.03, 0.07, 0.3, 0.7]))),
    "missing duration": lambda d, draw: d.pop("duration"),
    "unknown controller": lambda d, draw: _set(d, ("controller", "type"), "x" + draw(names)),
    "unknown controller setting": lambda d, draw: _set(d, ("controller", "zz" + draw(names)), 1.0),
    "bad controller setting type": lambda d, draw: _set(d, ("controller", "kp_speed"), draw(st.text(max_size=3))),
    "unknown estimator": lambda d, draw: _set(d, ("estimator", "type"), "x" + draw(names)),
    "unknown signal type": lambda d, draw: _set(d, ("reference", "vx", "type"), "x" + draw(names)),
    "signal setting not a number": lambda d, draw: _set(d, ("reference", "vx", "final"), draw(st.text(max_size=3))),
    "bad noise": lambda d, draw: d.__setitem__("noise", draw(st.one_of(names.filter(lambda n: n not in ("paper", "none")),
                                                                       st.integers(), st.just({"vx": 1})))),
    "unknown metric": lambda d, draw: _set(d, ("criteria", "zz" + draw(names)), {"max": 1}),
    "bad criterion": lambda d, draw: _set(d, ("criteria", "rmse_vx"), {draw(names.filter(lambda n: n not in ("max", "min"))): 1}),
    "unknown plant key": lambda d, draw: _set(d, ("plant", "zz" + draw(names)), 1),
    "unknown FMU parameter": lambda d, draw: _set(d, ("plant", "parameters", "zz" + draw(names)), 1.0),
    "mapping to a missing variable": lambda d, draw: _set(d, ("plant", "mapping"), {"vx": "zz" + draw(names)}),
    "missing FMU file": lambda d, draw: _set(d, ("plant", "fmu"), draw(names) + ".fmu"),
    "initial vx out of range": lambda d, draw: _set(d, ("plant", "initial", "vx"),
                                                    draw(st.floats(-10, -1e-3, allow_nan=False))),
    "bad seed": lambda d, draw: d.__setitem__("seed", draw(st.one_of(st.integers(max_value=-1), st.text(max_size=3)))),
    "bad name": lambda d, draw: d.__setitem__("name", draw(st.text(alphabet="/\\ .<>", min_size=1, max_size=4))),
}
SCHEMA_KEYS = set(__import__("testbench.scenario", fromlist=["schema"]).schema()["properties"])
TRIED: dict[str, int] = {}


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), which=st.sampled_from(sorted(MUTATIONS)))
def test_every_malformed_scenario_is_an_input_error(tmp_path, barc_fmu, data, which):
    scenario = yaml.safe_load(yaml.safe_dump(VALID))
    MUTATIONS[which](scenario, data.draw)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario))
    TRIED[which] = TRIED.get(which, 0) + 1
    try:
        validate(path)
    except InputError as exc:
        assert exc.file == str(path) and str(path) in str(exc)
        assert exc.line is not None or exc.key is not None, f"{which}: {exc} has no key or line"
        return
    raise AssertionError(f"{which}: accepted {scenario!r}")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=200))
@example(text="?")  # a key that is not a string (found by an exploring run)
def test_arbitrary_text_is_valid_or_an_input_error(tmp_path, barc_fmu, text):
    path = tmp_path / "t.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        validate(path)
    except InputError as exc:
        assert str(path) in str(exc)


def test_the_valid_scenario_is_valid(tmp_path, barc_fmu):
    path = tmp_path / "ok.yaml"
    path.write_text(yaml.safe_dump(VALID))
    validate(path)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), which=st.sampled_from(["unknown controller", "missing FMU file", "step does not divide",
                                              "mapping to a missing variable", "bad controller setting type"]))
def test_cli_answers_with_one_line_and_exit_2(tmp_path, barc_fmu, data, which):
    scenario = yaml.safe_load(yaml.safe_dump(VALID))
    MUTATIONS[which](scenario, data.draw)
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(scenario))
    done = subprocess.run([sys.executable, "-m", "testbench", "validate", str(path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr, (which, done.stderr)
    assert len(done.stderr.strip().splitlines()) == 1 and str(path) in done.stderr
