"""The replay reference: a recording of the BARC plant played through the BARC FMU matches it within the sensor
noise; a plant with another rolling resistance does not; the shipped replay scenarios pass."""
from __future__ import annotations

from pathlib import Path

import pytest

from testbench import run_scenario
from testbench.errors import InputError
from testbench.recording import ODOM, write_recording

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def barc_log(tmp_path_factory, barc_fmu) -> Path:
    folder = tmp_path_factory.mktemp("logs") / "run1"
    write_recording(folder, duration=20.0, seed=5, fmu="BARC")  # stops at 9 s
    return folder


def scenario(folder: Path, **extra) -> dict:
    return {"name": "replay", "duration": 8.0, "noise": "none", "controller": {"type": "open-loop"},
            "reference": {"type": "replay", "log": [str(folder / f"{t}.csv") for t in ("cmd", "imu", "odom")],
                          "time": ["t_s", "t_ns"], "scale": {"omega": 0.0174533},
                          "signals": {"delta": "cmd.steer", "a": "cmd.accel", "vx": "odom.v_long", "vy": None,
                                      "omega": "imu.yaw_rate"}}, **extra}


def test_matching_plant_within_the_noise_mismatched_clearly_not(barc_log, tmp_path):
    matched = run_scenario(scenario(barc_log), tmp_path)
    assert matched.status == "passed"
    assert matched.metrics["rmse_vx"] < 1.2 * ODOM.noise  # the odometry's noise, nothing more
    assert matched.metrics["fit_vx_pct"] > 95 and matched.metrics["fit_omega_pct"] > 90
    trace = matched.trace
    assert trace["vx"][0] == pytest.approx(max(trace["vx_ref"][0], 0.0))  # starts from the log's first sample
    mismatched = run_scenario(scenario(barc_log, plant={"parameters": {"mu": 0.15}}))
    assert mismatched.metrics["rmse_vx"] > 10 * matched.metrics["rmse_vx"]
    assert mismatched.metrics["fit_vx_pct"] < matched.metrics["fit_vx_pct"] - 20


def test_a_scenario_longer_than_the_recording_is_refused(barc_log):
    with pytest.raises(InputError, match="set duration to at most") as err:
        run_scenario({**scenario(barc_log), "duration": 30.0})
    assert "reference.log" in str(err.value)


def test_the_shipped_replays_pass(tmp_path):
    results = [run_scenario(REPO / "scenarios" / "logs" / f"{n}.yaml") for n in ("replay_hifi", "replay_barc")]
    assert [r.status for r in results] == ["passed", "passed"]
    hifi, barc = (r.metrics["rmse_vx"] for r in results)
    assert hifi < 0.01 < 3 * hifi < barc
