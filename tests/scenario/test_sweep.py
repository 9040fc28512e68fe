"""Sweeps: names, seeds and values of the expanded runs; bad sweeps are input errors before anything runs."""
from __future__ import annotations

import pytest
from scenarios_data import SWEEP

from testbench.scenario import expand, load_scenario


def runs():
    return expand(load_scenario(SWEEP))


def test_sweep_expansion_names_seeds_and_values():
    scs = runs()
    assert [s.name for s in scs] == [f"sweep--{p:03d}" + (f"-{r:03d}" if r else "") for p in range(4) for r in range(2)]
    assert len({s.seed for s in scs}) == 8
    assert [s.parameters["mu"] for s in scs] == [0.08] * 4 + [0.12] * 4
    assert scs[2].noise_std["vx"] == pytest.approx(1e-2) and scs[0].noise_std["vx"] == pytest.approx(1e-3)
    assert scs[3].sweep_point == {"base": "sweep", "index": 3, "repetition": 1, "label": "mu=0.08 noise.scale=100 seed=1",
                                  "point": {"plant.parameters.mu": 0.08, "noise.scale": 100.0}}


@pytest.mark.parametrize("before, after", [(1, 2), (2, 3)])
def test_adding_seeds_never_renames_a_run(before, after):
    """The docs' claim: going from `seeds: 1` to more (or from 2 to 3) keeps every name, point and seed."""
    def expanded(seeds):
        return {s.name: s for s in expand(load_scenario({**SWEEP, "sweep": {**SWEEP["sweep"], "seeds": seeds}}))}

    old, new = expanded(before), expanded(after)
    assert len(new) == len(old) * after // before and set(old) <= set(new)
    for name, s in old.items():
        assert new[name].seed == s.seed and new[name].sweep_point["point"] == s.sweep_point["point"]


def test_bad_sweep_key_is_an_input_error():
    from testbench.errors import InputError

    with pytest.raises(InputError, match="unknown key"):
        expand(load_scenario({**SWEEP, "sweep": {"grid": {"plant.paramters.mu": [1.0]}}}))


BASE = """\
name: sw
duration: 1.0
plant:
  initial: {vx: 1.0}
reference: {type: signals, vx: 1.0, omega: 0.2}
controller: {type: pi}
sweep:
  grid:
    noise.scale: [1, 10]
"""


@pytest.mark.parametrize("grid, line, key, message", [
    ("    plant.parameters.mu: [0.05, abc]\n", 10, "sweep.grid.plant.parameters.mu[1]",
     "sweep value plant.parameters.mu = 'abc': 'abc' is not a number"),
    ("    plant.parameters.mu:\n      - 0.05\n      - abc\n", 12, "sweep.grid.plant.parameters.mu[1]",
     "sweep value plant.parameters.mu = 'abc'"),
    ("    plant.parameter.mu: [0.05, 0.1]\n", 10, "sweep.grid.plant.parameter.mu",
     "sweep key plant.parameter.mu: unknown key 'parameter'; did you mean 'parameters'? (at plant.parameter)"),
    ("    controller.kp_speed: [1.0, abc]\n", 10, "sweep.grid.controller.kp_speed[1]",
     "sweep value controller.kp_speed = 'abc': input should be a valid number"),
    ("    controller.horizon: [6]\n", 10, "sweep.grid.controller.horizon[0]", "unknown setting 'horizon'"),
])
def test_bad_sweep_values_name_the_sweep_key_and_line(barc_fmu, tmp_path, grid, line, key, message):
    """validate and run find the same error, at the line of the sweep value (not of the key it sets)."""
    import subprocess
    import sys

    path = tmp_path / "s.yaml"
    path.write_text(BASE + grid)
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "out")]):
        done = subprocess.run([sys.executable, "-m", "testbench", *command], capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        errors = [e for e in done.stderr.splitlines() if e.startswith("error:")]
        assert errors == [f"error: {path}:{line} [{key}]: " + errors[0].split("]: ", 1)[1]], done.stderr
        assert message in errors[0]


def test_validate_prints_the_runs_each_file_makes(barc_fmu, tmp_path):
    import subprocess
    import sys

    (tmp_path / "sw.yaml").write_text(BASE + "  seeds: 3\n")
    (tmp_path / "one.yaml").write_text(BASE.split("sweep:")[0].replace("name: sw", "name: one"))
    done = subprocess.run([sys.executable, "-m", "testbench", "validate", str(tmp_path)], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert f"{tmp_path / 'sw.yaml'}: ok (6 runs)" in done.stdout and f"{tmp_path / 'one.yaml'}: ok (1 run)" in done.stdout
    assert done.stdout.strip().endswith("2 files, 0 invalid, 7 runs")
