"""Scenario loading: schema, defaults, extends, noise, and errors that name file, key and line."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from testbench.envelope import PAPER_NOISE_VARIANCE, STEP
from testbench.errors import InputError
from testbench.loop import validate
from testbench.scenario import load_scenario


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_defaults_and_values(tmp_path):
    sc = load_scenario(write(tmp_path, "s.yaml", """\
        duration: 2.0
        plant:
          initial: {vx: 1.5}
          parameters: {mu: 0.12}
        """))
    assert sc.name == "s" and sc.step == STEP and sc.seed == 0 and sc.steps == 60
    assert sc.initial == {"vx": 1.5} and sc.parameters == {"mu": 0.12}
    assert sc.noise_std == pytest.approx({k: v**0.5 for k, v in PAPER_NOISE_VARIANCE.items()})
    assert sc.controller["type"] == "open-loop" and sc.estimator["type"] == "measured"


@pytest.mark.parametrize("noise, expected", [
    ("none", {"vx": 0.0, "omega": 0.0}),
    ({"preset": "paper", "scale": 100}, {"vx": 1e-2, "omega": 2e-3}),
    ({"vx": {"std": 0.01}}, {"vx": 0.01, "omega": 2e-4}),
    ({"preset": "none", "omega": {"variance": 1e-4}}, {"vx": 0.0, "omega": 1e-2}),
])
def test_noise_forms(noise, expected):
    sc = load_scenario({"duration": 1.0, "noise": noise})
    assert sc.noise_std == pytest.approx(expected)


def test_extends_merges_and_keeps_lines(tmp_path):
    write(tmp_path, "base.yaml", """\
        abstract: true
        duration: 4.0
        plant:
          initial: {vx: 1.0}
          parameters: {mu: 0.1, m: 2.0}
        controller: {type: pi, kp_speed: 3.0}
        """)
    child = write(tmp_path, "child.yaml", """\
        extends: base.yaml
        plant:
          parameters: {m: 2.5}
        controller: {kp_yaw: 0.1}
        criteria:
          bogus_metric: {max: 1}
        """)
    with pytest.raises(InputError) as err:
        validate(child)  # metric names are checked with the blocks (a block may report its own)
    assert err.value.file == str(child) and err.value.line == 6 and err.value.key == "criteria.bogus_metric"
    child.write_text(child.read_text().replace("bogus_metric", "rmse_vx"))
    sc = load_scenario(child)
    assert sc.parameters == {"mu": 0.1, "m": 2.5} and sc.initial == {"vx": 1.0}
    assert sc.controller == {"type": "pi", "kp_speed": 3.0, "kp_yaw": 0.1}
    assert not sc.abstract  # abstract is not inherited
    # an error in a key inherited from the base file points into the base file
    assert sc.error("x", "plant.parameters.mu").file.endswith("base.yaml")
    assert sc.error("x", "plant.parameters.mu").line == 5


def test_extends_cycle_and_missing(tmp_path):
    write(tmp_path, "a.yaml", "extends: b.yaml\nduration: 1\n")
    write(tmp_path, "b.yaml", "extends: a.yaml\nduration: 1\n")
    with pytest.raises(InputError, match="cycle"):
        load_scenario(tmp_path / "a.yaml")
    with pytest.raises(InputError, match="not found") as err:
        load_scenario(write(tmp_path, "c.yaml", "duration: 1\nextends: nope.yaml\n"))
    assert err.value.line == 2


@pytest.mark.parametrize("text, key, line, message", [
    ("duration: 1\nstep: 0.03\n", "duration", 1, "duration 1.0 s is not a whole number of steps of 0.03 s"),
    ("duration: -1\n", "duration", 1, "-1 is not greater than 0"),
    ("duration: 1\nplant:\n  fmu: x.fmu\n  paramters: {m: 1}\n", "plant.paramters", 4,
     "unknown key 'paramters'; did you mean 'parameters'?"),
    ("name: x\nduraton: 1\n", "duraton", 2, "unknown key 'duraton'; did you mean 'duration'?"),
    ("name: x\n", None, 1, "missing key 'duration'"),
    ("duration: 1\nseed: one\n", "seed", 2, "'one' is not an integer"),
    ("duration: 1\nnoise: loud\n", "noise", 2,
     "'loud' is not 'paper', 'none' or a mapping of preset, scale, vx, omega"),
    ("duration: 1\nnoise:\n  vx: {std: -1}\n", "noise.vx.std", 3, "-1 is less than 0"),
    ("duration: 1\nnoise: {scale: lots}\n", "noise.scale", 2, "'lots' is not a number"),
    ("duration: 1\nnoise: {vx: {std: 1, variance: 2}}\n", "noise.vx", 2,
     '{"std": 1, "variance": 2} gives 2 keys; give at most 1 of std, variance'),
    ("duration: 1\nnoise: {vx: {}}\n", "noise.vx", 2, "{} is empty; give one of std, variance"),
    ("duration: 1\nplant:\n  initial: {vx: fast}\n", "plant.initial.vx", 3, "'fast' is not a number"),
    ("duration: 1\nduration: 2\n", "duration", 2, "duplicate key"),
    ("duration: [1\n", None, 2, "YAML syntax error: expected ',' or ']', but got '<stream end>'"),
    ("- 1\n- 2\n", None, 1, "a scenario must be a mapping of keys to values"),
    ("duration: 1\ncriteria:\n  rmse_vx: {below: 1}\n", "criteria.rmse_vx.below", 3,
     "unknown key 'below'; allowed: from, max, min, mode, to"),
    ("duration: 1\ncriteria:\n  rmse_vx: {from: 2}\n", "criteria.rmse_vx", 3,
     "a criterion needs a bound: max and/or min"),
    ("duration: 4\ncriteria:\n  rmse_vx: {max: 1, from: 3, to: 2}\n", "criteria.rmse_vx", 3,
     "the window is empty: from (3) must be earlier than to (2)"),
    ("duration: 1\ncriteria:\n  rmse_vx: []\n", "criteria.rmse_vx", 3, "[] is empty; give at least 1 item"),
    ("duration: 1\nstop_when: {vx: {belo: 1}}\n", "stop_when.vx.belo", 2, "unknown key 'belo'; did you mean 'below'?"),
    ("duration: 1\nstop_when: {time_after: 0.5}\n", "stop_when", 2,
     "stop_when needs at least one signal condition, e.g. vx: {below: 0.05}"),
    ("duration: 1\nstop_when: {vx: {below: 1, above: 2}}\n", "stop_when.vx", 2,
     "above (2) must be less than below (1): the condition could never hold"),
    ("duration: 1\nname: 'bad name/../x'\n", "name", 2,
     "'bad name/../x' does not match the pattern ^[A-Za-z0-9][A-Za-z0-9_.-]*$"),
])
def test_errors_name_key_and_line(tmp_path, text, key, line, message):
    path = write(tmp_path, "bad.yaml", text)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.file == str(path)
    assert err.value.key == key and err.value.line == line
    assert err.value.message == message
    assert str(err.value) == f"{path}:{line}{f' [{key}]' if key else ''}: {message}"


@pytest.mark.parametrize("text, key, line, message", [
    ("duration: 1\nplant:\n  parameters: {mu: -0.1}\n", "plant.parameters.mu", 3,
     "rolling resistance coefficient (a deceleration mu*g, not tyre-road friction), must be >= 0 (got -0.1)"),
    ("duration: 1\nplant:\n  parameters:\n    m: -2\n", "plant.parameters.m", 4,
     "vehicle mass, must be >= 0 kg (got -2)"),
    ("duration: 1\nplant:\n  initial: {vx: -1}\n", "plant.initial.vx", 3,
     "initial longitudinal velocity (>= 0: the car drives forward only), must be >= 0 m/s (got -1)"),
    ("duration: 1\nplant: {fmu: BARC_HiFi, parameters: {drive_split: 1.5}}\n", "plant.parameters.drive_split", 2,
     "front share of the drive force (0 = rear drive, 0.5 = 4WD even split, 1 = front drive), must be <= 1 (got 1.5)"),
    ("duration: 1\ncontroller: {type: pi, kp_sped: 2}\n", "controller.kp_sped", 2,
     "unknown setting 'kp_sped'; did you mean 'kp_speed'?"),
    ("duration: 1\ncontroller: {type: pii}\n", "controller.type", 2,
     "unknown controller 'pii'; did you mean 'pi'?"),
    ("duration: 1\nreference: {type: signals, vx: {type: step, finl: 1}, omega: 0}\ncontroller: {type: pi}\n",
     "reference.vx.finl", 2, "unknown setting 'finl' of a step signal; did you mean 'final'?"),
    ("duration: 1\ncriteria:\n  rmse_vxx: {max: 1}\n", "criteria.rmse_vxx", 3,
     "unknown metric 'rmse_vxx'; did you mean 'rmse_vx' (RMS of vx - vx_ref (steps from evaluate_from on))?"),
    ("duration: 1\ncriteria:\n  rmse_vx: {max: 1, mode: racing}\n", "criteria.rmse_vx.mode", 3,
     "unknown mode 'racing' of the reference 'signals' (it has none)"),
    ("duration: 1\nreference: {type: racing}\ncontroller: {type: pi}\ncriteria:\n  rmse_vx: [{max: 1, mode: race}]\n",
     "criteria.rmse_vx[0].mode", 5, "unknown mode 'race' of the reference 'racing'; its modes: cruise, racing"),
])
def test_values_checked_with_the_plant_and_blocks_name_key_and_line(tmp_path, barc_fmu, text, key, line, message):
    path = write(tmp_path, "bad.yaml", text)
    with pytest.raises(InputError) as err:
        validate(path)
    assert str(err.value) == f"{path}:{line} [{key}]: {message}"


def test_missing_file():
    with pytest.raises(InputError, match="file not found"):
        load_scenario("does/not/exist.yaml")


def test_yaml_is_loaded_safely(tmp_path):
    path = write(tmp_path, "evil.yaml", "duration: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(InputError, match="YAML"):
        load_scenario(path)


def test_shipped_schema_is_valid_json_schema():
    import jsonschema

    from testbench.scenario import schema

    jsonschema.Draft202012Validator.check_schema(schema())


def test_exponent_numbers_without_a_dot_are_numbers(tmp_path):
    sc = load_scenario(write(tmp_path, "e.yaml", "duration: 1\ncriteria:\n  rmse_vx: {max: 1e-3}\n"))
    assert sc.criteria["rmse_vx"]["max"] == 1e-3


def test_null_removes_an_inherited_key(tmp_path):
    write(tmp_path, "base.yaml", "duration: 1\ncriteria:\n  rmse_vx: {max: 1}\n  mhe_failures: {max: 0}\n")
    sc = load_scenario(write(tmp_path, "c.yaml", "extends: base.yaml\ncriteria:\n  mhe_failures: null\n"))
    assert sc.criteria == {"rmse_vx": {"max": 1}}


def test_same_type_block_override_merges_settings(tmp_path):
    write(tmp_path, "base.yaml", "duration: 1\ncontroller: {type: pi, kp_speed: 3.0, ki_yaw: 0.2}\n")
    same = load_scenario(write(tmp_path, "a.yaml", "extends: base.yaml\ncontroller: {type: pi, kp_yaw: 0.1}\n"))
    assert same.controller == {"type": "pi", "kp_speed": 3.0, "ki_yaw": 0.2, "kp_yaw": 0.1}
    other = load_scenario(write(tmp_path, "b.yaml", "extends: base.yaml\ncontroller: {type: open-loop}\n"))
    assert other.controller == {"type": "open-loop"}
