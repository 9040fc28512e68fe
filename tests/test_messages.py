"""Messages that lead to the fix: a misspelled or misworded name gets the closest valid one (by spelling and by
meaning) and the list of valid ones, the full key path and line, and no per-user cache paths; a file that is
not UTF-8 is located by line and column; `testbench validate` as a user runs it (a real subprocess)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from testbench.metrics import KNOWN_METRICS
from testbench.resources import cache_dir

MASS_DAMPER = Path(__import__("gemseo_fmu").__file__).parent / "problems" / "fmu_files" / "linux" / "Mass_Damper.fmu"


def validate(tmp_path: Path, text: str | bytes, name: str = "s.yaml") -> str:
    """`testbench validate FILE`: exit 2 with one error line, no traceback; returns that line."""
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    done = subprocess.run([sys.executable, "-m", "testbench", "validate", name], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    errors = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert done.returncode == 2 and len(errors) == 1 and "Traceback" not in done.stderr, done.stderr
    assert str(cache_dir()) not in done.stderr + done.stdout  # where the bench builds its FMUs is no user's business
    return errors[0]


def test_a_misspelled_builtin_fmu_gets_the_closest_and_the_list(tmp_path, barc_fmu):
    line = validate(tmp_path, "name: s\nduration: 1\nplant: {fmu: BARK}\n")
    assert line.startswith("error: s.yaml:3 [plant.fmu]: ")
    assert "did you mean 'BARC'?" in line
    assert "built-in FMUs: BARC, BARC_FMI3, BARC_HiFi, Car, PI_Controller" in line
    # an FMU file that is not there: the FMU files beside it
    (tmp_path / "plants").mkdir()
    (tmp_path / "plants" / "car_v2.fmu").write_bytes(b"")
    line = validate(tmp_path, "name: s\nduration: 1\nplant: {fmu: plants/car_v1.fmu}\n")
    assert "plants/car_v1.fmu: no such file; did you mean 'car_v2.fmu'? built-in FMUs and FMUs there: BARC, " \
           "BARC_FMI3, BARC_HiFi, Car, PI_Controller, car_v2.fmu" in line
    line = validate(tmp_path, "name: s\nduration: 1\nplant: {fmu: barc.fmu}\n")  # a builtin is named without a file
    assert "barc.fmu: no such file; did you mean 'BARC'? built-in FMUs: BARC, BARC_FMI3, BARC_HiFi, Car, PI_Controller" \
        in line
    # the same for `testbench fmu check`
    done = subprocess.run([sys.executable, "-m", "testbench", "fmu", "check", "BARC_HIFI"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "did you mean 'BARC_HiFi'?" in done.stderr, done.stderr


def test_an_unknown_plant_parameter_is_named_at_its_key_with_the_closest_by_meaning(tmp_path, barc_fmu):
    line = validate(tmp_path, "name: s\nduration: 1\nplant:\n  parameters:\n    mu: 0.1\n    massx: 2\n")
    assert line.startswith("error: s.yaml:6 [plant.parameters.massx]: the FMU BARC has no parameter 'massx'; ")
    assert "did you mean 'm' (vehicle mass)?" in line  # by its description: 'm' and 'massx' share no spelling
    assert "its parameters: m, I, lf, lr, b, c, d, mu," in line
    # a sweep over a parameter the FMU does not have
    line = validate(tmp_path, "name: s\nduration: 1\nsweep:\n  grid:\n    plant.parameters.mass: [1.5, 2.5]\n")
    assert "s.yaml:5 [sweep.grid.plant.parameters.mass[0]]" in line
    assert "the FMU BARC has no parameter 'mass'; did you mean 'm' (vehicle mass)?" in line


def test_parameters_of_a_third_party_fmu_are_suggested_by_their_descriptions(tmp_path):
    fmu = str(MASS_DAMPER)
    for wrong, right in (("damping", "damper.d"), ("spring_constant", "spring.c"), ("mass", "mass.m")):
        line = validate(tmp_path, f"name: s\nduration: 1\nplant:\n  fmu: {fmu}\n  parameters: {{{wrong}: 1}}\n")
        assert f"[plant.parameters.{wrong}]: the FMU {fmu} has no parameter {wrong!r}; did you mean {right!r}" in line
        assert "its parameters: damper.d, damper.s_nominal, fixed.s0, mass.L, mass.m, spring.c, spring.s_rel0" in line


@pytest.mark.parametrize("wrong, right", [
    ("rmse_speed", "rmse_vx"), ("speed_rmse", "rmse_vx"), ("yaw_rate_rmse", "rmse_omega"),
    ("max_yaw_rate", "max_abs_omega"), ("rmse_vxx", "rmse_vx"), ("lap_time", "lap_times_s"),
])
def test_metric_names_are_suggested_by_meaning(wrong, right):
    from testbench.errors import closest

    assert closest(wrong, KNOWN_METRICS, KNOWN_METRICS) == right


def test_a_misworded_criterion_gets_the_metric_it_means(tmp_path, barc_fmu):
    line = validate(tmp_path, "name: s\nduration: 1\ncriteria: {rmse_speed: {max: 1}}\n")
    assert "s.yaml:3 [criteria.rmse_speed]: unknown metric 'rmse_speed'; did you mean 'rmse_vx' (RMS of vx" in line


def test_a_file_that_is_not_utf8_is_located_by_line_and_column(tmp_path):
    text = "name: s\nduration: 1\ndescription: \"d\u00e9j\u00e0 vu \u20ac\"\nnotes: caf".encode() + b"\xe9\n"
    line = validate(tmp_path, text)
    assert line == ("error: s.yaml:4:11: byte 0xe9 at line 4, column 11 is not valid UTF-8 (after 'notes: caf'); "
                    "save the file as UTF-8")
    # columns count characters, not bytes
    line = validate(tmp_path, "x: \u20ac\u20ac".encode() + b"\xff\n")
    assert "s.yaml:1:6: byte 0xff at line 1, column 6" in line


def test_evaluate_from_past_the_end_states_both_values(tmp_path):
    line = validate(tmp_path, "name: s\nduration: 2.5\nevaluate_from: 4\n")
    assert line == ("error: s.yaml:3 [evaluate_from]: evaluate_from (4 s) must be earlier than the end of the run "
                    "(duration 2.5 s)")


def test_an_unknown_parameter_of_a_controller_fmu_gets_the_closest_and_the_list(tmp_path, barc_fmu):
    line = validate(tmp_path, "name: s\nduration: 1\nplant: {initial: {vx: 1.0}}\n"
                              "reference: {type: signals, vx: 1.0, omega: 0.0}\n"
                              "controller: {type: fmu, fmu: PI_Controller, parameters: {proportional_yaw: 1}}\n")
    assert "[controller.parameters.proportional_yaw]: the FMU PI_Controller has no parameter 'proportional_yaw'; did you mean " \
           "'kp_yaw' (proportional gain of the yaw-rate loop" in line
    assert "its parameters: kp_speed, ki_speed, kp_yaw, ki_yaw," in line


def test_a_mapped_parameter_the_fmu_lacks_says_where_the_name_came_from(tmp_path, barc_fmu):
    line = validate(tmp_path, "name: s\nduration: 1\nplant:\n  mapping: {weight: masse}\n  parameters: {weight: 2}\n")
    assert "s.yaml:5 [plant.parameters.weight]: the FMU BARC has no parameter 'masse' (plant.mapping maps " \
           "'weight' to it); did you mean 'm' (vehicle mass)?" in line


def test_a_table_file_that_is_not_utf8_is_located_too(tmp_path, barc_fmu):
    """Every text file a scenario names is read the same way: a table CSV in Latin-1 is bad input at its line
    and column, not a traceback."""
    (tmp_path / "speed.csv").write_bytes("t,v\n0,1.0\n# caf".encode() + b"\xe9\n1,1.2\n")
    line = validate(tmp_path, "name: s\nduration: 1\nplant: {initial: {vx: 1.0}}\ncontroller: {type: pi}\n"
                              "reference:\n  type: signals\n  vx: {type: table, file: speed.csv}\n  omega: 0\n")
    assert line.startswith("error: s.yaml:7 [reference.vx.file]: ") and line.endswith(
        "speed.csv: cannot read table file: byte 0xe9 at line 3, column 6 is not valid UTF-8 (after '# caf'); save the file as "
        "UTF-8")
