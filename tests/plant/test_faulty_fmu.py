"""How the bench's FMU plant handles a misbehaving FMU: BARC_faulty (tests/fmus) fails on purpose at fault_time
with an error, NaN outputs, a hang, a segmentation fault or a fatal status. Hangs and crashes run in a child."""
from __future__ import annotations

import select
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

# tests/fmus: tests/ is on sys.path for tests/conftest.py
from fmus import FAULT_MODES, build_faulty_fmu
from testbench.envelope import STEP
from testbench.errors import InputError, SimulationError
from testbench.plant.barc import STATE
from testbench.plant.check import check_fmu
from testbench.plant.fmuplant import FMUPlant
from testbench.run import run_scenario

FAULT_TIME = 0.5
FAULT_STEP = 15  # the doStep at t = 15/30 s = FAULT_TIME
U = np.array([0.05, 1.2])


@pytest.fixture(scope="module")
def faulty(tmp_path_factory) -> Path:
    return build_faulty_fmu(tmp_path_factory.mktemp("faulty"))


def _plant(fmu: Path, mode: str) -> FMUPlant:
    return FMUPlant(fmu, parameters={"fault_time": FAULT_TIME, "fault_mode": FAULT_MODES[mode]})


def _steps_until_error(plant: FMUPlant, steps: int = 30) -> tuple[int, SimulationError | None]:
    for k in range(steps):
        try:
            plant.do_step(k * STEP, STEP, U)
        except SimulationError as exc:
            return k, exc
    return steps, None


def test_is_a_valid_plant_and_exactly_barc_without_a_fault(faulty, barc_fmu) -> None:
    assert check_fmu(faulty).problems == [] and validate_fmu(str(faulty)) == []
    inputs = [np.array([0.2 * np.sin(0.1 * k), 1.0 + np.cos(0.05 * k)]) for k in range(90)]
    rows = []
    for fmu in (barc_fmu, faulty):
        with FMUPlant(fmu, initial={"vx": 1.3}) as plant:
            for k, u in enumerate(inputs):
                plant.do_step(k * STEP, STEP, u)
            rows.append([plant.outputs()[s] for s in STATE])
    assert rows[1] == rows[0]


def test_error_raises_with_the_logged_message_at_the_fault_time_and_again_after_reset(faulty) -> None:
    with _plant(faulty, "error") as plant:
        for _ in range(2):  # reset restores the start values; FMUPlant re-applies the fault parameters
            before = plant.outputs()
            k, exc = _steps_until_error(plant)
            assert k == FAULT_STEP and exc is not None
            assert "fmi2DoStep failed with status Error" in str(exc)
            assert "injected fault: fmi2DoStep fails at t=0.5000 (fault_time=0.5)" in str(exc)
            assert plant.outputs()["vx"] > before["vx"]  # the steps before the fault ran
            plant.reset()


def test_fatal_status_raises(faulty) -> None:
    with _plant(faulty, "fatal") as plant:
        k, exc = _steps_until_error(plant)
    assert k == FAULT_STEP and "status Fatal" in str(exc) and "injected fault: fmi2DoStep fatal at t=0.5000" in str(exc)


def test_bad_fault_mode_is_an_input_error(faulty) -> None:
    with pytest.raises(InputError, match=r"fault_mode=7 is not valid"):
        FMUPlant(faulty, parameters={"fault_mode": 7})


def test_nan_outputs_pass_through_the_plant_and_stop_the_run(faulty) -> None:
    """The FMU returns fmi2OK with NaN outputs. FMUPlant hands them on unchanged (it does not check values);
    the co-simulation master refuses them: the run ends as an error at the first NaN sample."""
    with _plant(faulty, "nan") as plant:
        k, exc = _steps_until_error(plant, FAULT_STEP + 1)
        assert exc is None and k == FAULT_STEP + 1
        assert all(np.isnan(v) for v in plant.outputs().values())
    result = run_scenario({
        "name": "nan_plant", "duration": 1.0, "noise": "none",
        "plant": {"fmu": str(faulty), "parameters": {"fault_time": FAULT_TIME, "fault_mode": FAULT_MODES["nan"]}},
        "reference": {"type": "signals", "vx": 1.2, "omega": 0.2},
        "estimator": {"type": "measured"}, "controller": {"type": "pi"}})
    assert result.status == "error" and "non-finite" in result.error
    t = np.asarray(result.trace["time"])
    assert t[-1] == pytest.approx(FAULT_TIME) and np.all(np.isfinite(np.asarray(result.trace["vx"])))


CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from testbench.plant.fmuplant import FMUPlant
    with FMUPlant(sys.argv[1], parameters={"fault_time": 0.1, "fault_mode": int(sys.argv[2])}) as plant:
        for k in range(3):
            plant.do_step(k / 30, 1 / 30, np.array([0.0, 1.0]))
        print("before the fault", flush=True)
        plant.do_step(3 / 30, 1 / 30, np.array([0.0, 1.0]))  # t = 0.1: the faulty step
        print("after the fault", flush=True)
""")


def test_hang_blocks_the_step_until_the_child_is_killed(faulty) -> None:
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(faulty), str(FAULT_MODES["hang"])],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert select.select([child.stdout], [], [], 120)[0], "the child did not reach the fault"
        assert child.stdout.readline() == "before the fault\n"
        with pytest.raises(subprocess.TimeoutExpired):
            child.wait(timeout=1.5)
    finally:
        child.kill()
        out, err = child.communicate(timeout=30)
    assert child.returncode == -signal.SIGKILL and "after the fault" not in out, err


def test_segfault_kills_only_the_child(faulty) -> None:
    result = subprocess.run([sys.executable, "-c", CHILD, str(faulty), str(FAULT_MODES["segfault"])],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == -signal.SIGSEGV, result.stderr
    assert result.stdout == "before the fault\n"
    with _plant(faulty, "none") as plant:  # this process and the FMU library are fine
        steps, exc = _steps_until_error(plant)
    assert exc is None and steps == 30 and np.isfinite(plant.outputs()["vx"])
