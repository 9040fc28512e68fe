"""Manoeuvre signals against their closed-form definitions, and the `signals` reference source."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.blocks import BlockContext, check_block, resolve
from testbench.errors import InputError
from testbench.reference.signals import CHUNK, make_signal

T = np.linspace(0.0, 10.0, 1001)


def sig(spec, seed=0, horizon=10.0):
    ctx = BlockContext(seed=seed, duration=horizon)
    return make_signal(spec, ctx, ctx.rng("reference"), horizon, "x")


def test_closed_forms():
    assert np.all(sig(0.7)(T) == 0.7)
    step = sig({"type": "step", "initial": 1.0, "final": 2.0, "time": 3.0})(T)
    assert np.all(step[T < 3] == 1.0) and np.all(step[T >= 3] == 2.0)
    rise = sig({"type": "step", "final": 1.0, "time": 1.0, "rise_time": 2.0})(np.array([1.0, 2.0, 3.0, 5.0]))
    assert rise == pytest.approx([0.0, 0.5, 1.0, 1.0])
    ramp = sig({"type": "ramp", "from": 0.5, "to": 2.5, "start": 2.0, "end": 6.0})(np.array([0, 2, 4, 6, 9.0]))
    assert ramp == pytest.approx([0.5, 0.5, 1.5, 2.5, 2.5])
    sine = sig({"type": "sine", "amplitude": 0.2, "frequency": 0.5, "offset": 0.1, "start": 1.0})(T)
    assert sine == pytest.approx(0.1 + np.where(T >= 1, 0.2 * np.sin(np.pi * (T - 1)), 0.0))
    steps = sig({"type": "steps", "times": [2.0, 5.0], "values": [1, 2, 3]})(np.array([0, 2, 4.9, 5, 8.0]))
    assert steps == pytest.approx([1, 2, 2, 3, 3])
    total = sig({"type": "sum", "of": [1.0, {"type": "step", "final": 1.0, "time": 5.0}]})(np.array([0.0, 6.0]))
    assert total == pytest.approx([1.0, 2.0])


def test_chirp_sweeps_frequency():
    y = sig({"type": "chirp", "amplitude": 1.0, "f0": 0.1, "f1": 2.0, "start": 0.0, "end": 10.0})(np.linspace(0, 10, 20001))
    crossings = np.flatnonzero(np.diff(np.sign(y)) != 0)
    early, late = np.sum(crossings < 5000), np.sum(crossings >= 15000)
    assert late > 5 * early and abs(y).max() == pytest.approx(1.0, abs=1e-3)


def test_sine_with_dwell_shape():
    spec = {"type": "sine-dwell", "amplitude": 0.2, "frequency": 0.7, "dwell": 0.5, "start": 1.0}
    t = np.linspace(0, 5, 50001)
    y = sig(spec)(t)
    q = 0.25 / 0.7
    assert y[t < 1.0].max() == 0 and y.max() == pytest.approx(0.2, abs=1e-6)
    dwell = (t > 1 + 3 * q + 1e-3) & (t < 1 + 3 * q + 0.5 - 1e-3)
    assert np.all(y[dwell] == -0.2) and np.all(y[t > 1 + 4 * q + 0.5] == 0)


def test_table_file_and_points(tmp_path):
    (tmp_path / "u.csv").write_text("time,delta\n0,0\n1,0.1\n2,0.1\n")
    ctx = BlockContext(base_dir=tmp_path, duration=2.0)
    f = make_signal({"type": "table", "file": "u.csv", "column": "delta"}, ctx, ctx.rng("r"), 2.0, "x")
    assert f(np.array([0.5, 1.5, 9.0])) == pytest.approx([0.05, 0.1, 0.1])
    prev = sig({"type": "table", "points": [[0, 1], [1, 2]], "interpolation": "previous"})(np.array([0.5, 1.5]))
    assert prev == pytest.approx([1, 2])
    with pytest.raises(InputError, match="cannot read"):
        make_signal({"type": "table", "file": "missing.csv"}, ctx, ctx.rng("r"), 2.0, "x")


def test_random_is_seeded_bounded_and_rate_limited():
    spec = {"type": "random", "min": -0.2, "max": 0.2, "bandwidth": 1.0, "rate": 1.5}
    a, b, c = sig(spec, seed=1)(T), sig(spec, seed=1)(T), sig(spec, seed=2)(T)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    assert a.min() >= -0.2 and a.max() <= 0.2 and np.ptp(a) > 0.1
    assert np.max(np.abs(np.diff(a))) / (T[1] - T[0]) <= 1.5 + 1e-9


@pytest.mark.parametrize("spec, message", [
    ({"type": "wobble"}, "unknown signal type"),
    ({"type": "sine", "amplitude": 1}, "missing setting 'frequency'"),
    ({"type": "sine", "amplitude": "big", "frequency": 1}, "must be a number"),
    ({"type": "ramp", "from": 0, "to": 1, "start": 2, "end": 1}, "after 'start'"),
    ("fast", "a number or a mapping"),
])
def test_bad_signals(spec, message):
    with pytest.raises(InputError, match=message):
        sig(spec)


def test_signals_reference_preview_and_checker():
    ctx = BlockContext(duration=5.0)
    ref = resolve("reference", "signals")({"type": "signals", "vx": {"type": "ramp", "from": 1, "to": 2, "end": 1},
                                           "omega": 0.3}, ctx)
    check_block(ref, "reference")
    rows = ref.make_step(0.0, {}, 4)
    assert rows[:, 0] == pytest.approx(1 + np.arange(4) / 30) and np.all(rows[:, 1] == 0.3)
    with pytest.raises(InputError, match="channels"):
        resolve("reference", "signals")({"type": "signals", "vx": 1.0, "a": 1.0}, ctx)


def test_signals_reference_rows_are_each_steps_own_evaluation():
    """The rows served from a chunk are those of one step's own call at t + i h, bit for bit: on the grid, across
    chunk boundaries, after a change of preview length, and off the grid."""
    ctx = BlockContext(seed=4, duration=40.0)
    spec = {"type": "signals",
            "vx": {"type": "sum", "of": [{"type": "steps", "times": [1.0, 3.3], "values": [0.5, 1.5, 1.0]},
                                         {"type": "sine", "amplitude": 0.1, "frequency": 0.7, "start": 2.0}]},
            "omega": {"type": "random", "min": -1.0, "max": 1.0}}
    ref = resolve("reference", "signals")(spec, ctx)
    h = ref.step

    def own(t, n):
        times = t + h * np.arange(n)
        return np.column_stack([ref.channels[0](times), ref.channels[1](times)])

    steps = [*range(0, 2 * CHUNK + 5), 7, 3 * CHUNK, 3 * CHUNK - 1]  # forward, then back, then a jump
    for k in steps:
        np.testing.assert_array_equal(ref.make_step(k * h, {}, 7), own(k * h, 7))
    np.testing.assert_array_equal(ref.make_step(10 * h, {}, 3), own(10 * h, 3))  # another preview length
    np.testing.assert_array_equal(ref.make_step(0.0123, {}, 7), own(0.0123, 7))  # off the grid
    with np.errstate(invalid="ignore"):  # sin(inf)
        for t in (np.nan, np.inf, -5.0 * h):  # not a step time of a run: evaluated as given
            np.testing.assert_array_equal(ref.make_step(t, {}, 7), own(t, 7))
    for k in (5, 6):  # the first row of a new chunk, then one served from it
        rows = ref.make_step(k * h, {}, 7)
        rows[:] = -9.0  # the caller's copy: the rows served again are untouched
        np.testing.assert_array_equal(ref.make_step(k * h, {}, 7), own(k * h, 7))


def test_inherited_table_file_is_read_relative_to_the_file_that_names_it(tmp_path, barc_fmu):
    from testbench.run import run_scenario

    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "steer.csv").write_text("time,delta\n0,0\n1,0.05\n")
    (tmp_path / "base" / "common.yaml").write_text(
        "abstract: true\nduration: 1.0\nreference:\n  type: signals\n  delta: {type: table, file: steer.csv}\n"
        "  a: 0.981\n")
    (tmp_path / "child.yaml").write_text("extends: base/common.yaml\nname: child\n")
    result = run_scenario(tmp_path / "child.yaml")
    assert result.status == "passed" and result.trace["delta"][-1] == pytest.approx(29 / 30 * 0.05)
