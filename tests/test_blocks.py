"""The block protocol: built-ins pass the checker; third-party blocks plug in by entry point or dotted path."""
from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from testbench.blocks import BlockContext, available, check_block, preview_selector, resolve, settings_from
from testbench.errors import InputError
from testbench.run import run_scenario

USER_PACKAGE = '''
from dataclasses import dataclass, field
import numpy as np
from testbench.blocks import settings_from

@dataclass
class BangBangSettings:
    accel: float = 1.5

@dataclass
class BangBang:
    settings: BangBangSettings
    preview: int = 1
    info: dict = field(default_factory=dict)

    def reset(self, seed, x0, u0):
        self.calls = 0

    def make_step(self, x_hat, ref):
        self.calls += 1
        self.info = {"bang_calls": float(self.calls)}
        return np.array([0.0, self.settings.accel if x_hat[0] < ref[0, 0] else 0.0])

def make(settings, context):
    return BangBang(settings_from(BangBangSettings, settings, "controller"))
'''


@pytest.fixture
def user_package(tmp_path, monkeypatch):
    """A package of the user's own, installed the way pip would: module + dist-info with an entry point."""
    (tmp_path / "userblocks.py").write_text(USER_PACKAGE)
    info = tmp_path / "userblocks-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: userblocks\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""\
        [testbench.controllers]
        bang-bang = userblocks:make
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    yield
    sys.modules.pop("userblocks", None)


@pytest.mark.parametrize("kind, name, settings", [
    ("estimator", "measured", {}), ("controller", "open-loop", {}), ("controller", "pi", {}),
    ("controller", "ltv-mpc", {}), ("controller", "ts-mpc", {}), ("estimator", "ts-mhe", {}),
    ("estimator", "ekf", {}), ("estimator", "ukf", {}),
    ("reference", "signals", {"vx": 1.0, "omega": 0.2}), ("reference", "racing", {}),
    ("controller", "fmu", {"fmu": "PI_Controller"}),
    ("estimator", "fmu", {"fmu": "BARC", "inputs": {"delta_prev": "delta", "a_prev": "a"},
                          "outputs": {"vx_hat": "vx", "vy_hat": "vy", "omega_hat": "omega"}}),
])
def test_builtin_blocks_pass_the_checker(kind, name, settings):
    block = resolve(kind, name)({"type": name, **settings}, BlockContext(duration=10.0))
    check_block(block, kind)


class Broken:
    """A controller that returns a non-finite input."""

    info: dict = {}
    preview = 1

    def reset(self, seed, x0, u0):
        pass

    def make_step(self, x_hat, ref):
        return np.array([np.nan, 0.0])


def test_checker_rejects_a_broken_block():
    with pytest.raises(AssertionError, match="finite"):
        check_block(Broken(), "controller")


def test_entry_point_block_runs_in_a_scenario(user_package, barc_fmu):
    assert "bang-bang" in available("controller")
    result = run_scenario({"duration": 2.0, "plant": {"initial": {"vx": 1.0}},
                           "reference": {"type": "signals", "vx": 1.3, "omega": 0.0},
                           "controller": {"type": "bang-bang", "accel": 2.0}})
    assert result.status == "passed"
    assert result.trace["bang_calls"][-1] == 60 and set(np.unique(result.trace["a"])) <= {0.0, 2.0}
    assert 1.25 < result.trace["vx"][-1] < 1.4


def test_dotted_path_block_and_its_settings_errors(user_package, barc_fmu):
    scenario = {"duration": 1.0, "reference": {"type": "signals", "vx": 1.3, "omega": 0.0},
                "controller": {"type": "userblocks:make"}}
    assert run_scenario(scenario).status == "passed"
    with pytest.raises(InputError, match="unknown setting 'acel'"):
        run_scenario({**scenario, "controller": {"type": "userblocks:make", "acel": 1}})
    with pytest.raises(InputError, match="cannot load controller"):
        run_scenario({**scenario, "controller": {"type": "userblocks:nothing"}})


def test_blocks_given_as_objects_run_as_the_named_ones(user_package, barc_fmu):
    """A scenario mapping may give a block object, a factory, or a mapping whose `type` is a factory: each run
    equals the run of the same block by its `module:factory` name, and the run records the object's name."""
    import userblocks

    scenario = {"duration": 1.0, "plant": {"initial": {"vx": 1.0}},
                "reference": {"type": "signals", "vx": 1.3, "omega": 0.0}}
    named = run_scenario({**scenario, "controller": {"type": "userblocks:make", "accel": 2.0}})
    block = userblocks.BangBang(userblocks.BangBangSettings(accel=2.0))
    measured = resolve("estimator", "measured")({"type": "measured"}, BlockContext())
    runs = {"object": run_scenario({**scenario, "controller": block, "estimator": measured}),
            "factory": run_scenario({**scenario, "controller": {"type": userblocks.make, "accel": 2.0}}),
            "bare factory": run_scenario({**scenario, "controller": lambda settings, context: userblocks.BangBang(
                userblocks.BangBangSettings(accel=2.0))})}
    assert named.status == "passed" and named.trace["bang_calls"][-1] == 30
    for name, result in runs.items():
        assert result.status == "passed", name
        for column in named.trace.columns:
            if not column.endswith("_time_s"):
                assert np.array_equal(result.trace[column], named.trace[column], equal_nan=True), (name, column)
    assert runs["object"].meta["controller"] == "python:userblocks.BangBang"
    assert runs["object"].meta["estimator"] == "python:testbench.estimator.measured.Measured"
    assert runs["factory"].meta["controller"] == "python:userblocks.make"


def test_blocks_given_as_objects_are_checked(user_package, barc_fmu):
    scenario = {"duration": 1.0, "reference": {"type": "signals", "vx": 1.3, "omega": 0.0}}
    with pytest.raises(InputError, match="controller given is not a usable block: .*finite") as err:
        run_scenario({**scenario, "controller": Broken()})
    assert err.value.key == "controller"
    with pytest.raises(InputError, match="not a usable block: .*does not implement the controller protocol"):
        run_scenario({**scenario, "controller": lambda settings, context: object()})
    with pytest.raises(InputError, match="expected a block name, a factory or an object implementing the estimator protocol, got int"):
        run_scenario({**scenario, "estimator": 3})
    with pytest.raises(InputError, match="takes no settings"):
        import userblocks
        run_scenario({**scenario, "controller": {"type": userblocks.BangBang(userblocks.BangBangSettings()),
                                                 "accel": 1.0}})


def test_settings_are_type_checked():
    from testbench.controller.pi import PISettings

    assert settings_from(PISettings, {"kp_speed": 3}).kp_speed == 3.0
    with pytest.raises(InputError) as err:
        settings_from(PISettings, {"kp_speed": "3"}, "controller")
    assert err.value.key == "controller.kp_speed" and "valid number" in err.value.message


def test_a_missing_dependency_only_breaks_its_own_block():
    """Built-ins load lazily: without filterpy the `ekf` says what is missing and `pi` still resolves."""
    code = """
import subprocess
import sys
sys.modules["filterpy"] = None  # as if filterpy were not installed
from testbench.blocks import resolve
from testbench.errors import InputError
assert callable(resolve("controller", "pi")) and callable(resolve("estimator", "ts-mhe"))
try:
    resolve("estimator", "ekf", where="estimator.type")
except InputError as exc:
    print(exc)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "cannot load estimator 'ekf'" in done.stdout and "filterpy" in done.stdout


@pytest.mark.parametrize("given", [("vx_ref", "omega_ref"), ("omega_ref", "kappa", "vx_ref", "ey"),
                                   ("a", "vx_ref", "omega_ref", "ey", "epsi", "b", "ey_max")])
def test_preview_selector_picks_the_wanted_columns_by_name(given):
    """Each wanted column is the given column of its name, NaN where the source lacks it, whatever the order."""

    class Source:
        columns = given

    class Wants:
        preview_columns = ("vx_ref", "omega_ref", "ey", "epsi", "kappa", "ey_min", "ey_max")

    select = preview_selector(Source(), Wants())
    for n in (7, 3, 7):
        rows = np.random.default_rng(n).standard_normal((n, len(given)))
        out = select(rows)
        for i, name in enumerate(Wants.preview_columns):
            expected = rows[:, given.index(name)] if name in given else np.full(n, np.nan)
            np.testing.assert_array_equal(out[:, i], expected)
        out[:] = 0.0  # the caller's own array: the next rows start from NaN again
    assert preview_selector(Source(), type("Same", (), {"preview_columns": given})()) is None


def test_preview_selector_refuses_rows_narrower_than_the_sources_columns():
    """A source whose rows do not match its `columns` is an error, not a silently broadcast column."""

    class Source:
        columns = ("vx_ref", "omega_ref", "kappa")

    class Wants:
        preview_columns = ("omega_ref", "kappa", "ey")

    select = preview_selector(Source(), Wants())
    with pytest.raises(ValueError, match=r"rows of shape \(2, 2\).*'kappa'"):
        select(np.ones((2, 2)))
