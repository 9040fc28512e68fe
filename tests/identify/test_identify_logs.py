"""Identification from recorded logs: recordings held out whole, the input latency found, `identify --data`."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbench.identify.logs import dataset_from_logs, find_delays
from testbench.identify.recordings import DataSettings
from testbench.logs import LogFormat, read_files
from testbench.recording import write_recording
from testbench.vehicle import Vehicle

STEP = 1.0 / 30.0
FORMAT = {"time": ["t_s", "t_ns"], "scale": {"omega": 0.0174533},
          "signals": {"delta": "cmd.steer", "a": "cmd.accel", "vx": "odom.v_long", "vy": None, "omega": "imu.yaw_rate"}}


def shift_commands(folder: Path, seconds: float) -> None:
    """Stamp the commands `seconds` earlier than the plant got them (a logger's latency)."""
    lines = (folder / "cmd.csv").read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        sec, ns, *rest = line.split(",")
        total = int(sec) * 1_000_000_000 + int(ns) - round(seconds * 1e9)
        out.append(",".join([str(total // 1_000_000_000), str(total % 1_000_000_000), *rest]))
    (folder / "cmd.csv").write_text("\n".join(out) + "\n")


@pytest.fixture(scope="module")
def logs(tmp_path_factory, barc_fmu) -> Path:
    root = tmp_path_factory.mktemp("logs")
    for k in range(3):
        write_recording(root / f"run{k + 1}", duration=20.0, seed=10 + k, fmu="BARC", truth=root / f"truth{k}.csv")
        shift_commands(root / f"run{k + 1}", 0.06)
    return root


def test_the_input_latency_is_found(logs):
    fmt = LogFormat.from_mapping(FORMAT)
    tables = [read_files([logs / f"run{k}" / f"{t}.csv" for t in ("cmd", "imu", "odom")], fmt) for k in (1, 2)]
    found = find_delays(tables, fmt, STEP, Vehicle(), 0.2)
    assert found["a"]["delay_s"] == pytest.approx(0.06, abs=0.011)
    assert found["delta"]["delay_s"] == pytest.approx(0.06, abs=0.016)
    assert found["a"]["residual"] < 0.7 * found["a"]["residual_at_0"]


def test_recordings_are_held_out_whole(logs):
    data = DataSettings.from_mapping({**FORMAT, "logs": ["run1", "run2", "run3"], "window": 40})
    made = dataset_from_logs(data, logs, STEP, (0.6, 0.2, 0.2), 30)
    parts = {rec["name"]: rec["part"] for rec in made.meta["logs"]}
    assert parts == {"1:run1": "train", "2:run2": "check", "3:run3": "test"}
    per_part = {p: sum(r["windows"] for r in made.meta["logs"] if r["part"] == p) for p in ("train", "check", "test")}
    assert {p: len(idx) for p, idx in made.parts.items()} == per_part
    assert made.states.shape[1:] == (41, 3) and made.inputs.shape[1:] == (40, 2)
    assert made.meta["vy"]["method"].startswith("reconstructed") and made.meta["vy"]["posterior_std_median"] > 0
    # the smoothed vy against the truth of the test recording (windows of the 3rd recording)
    assert made.meta["time_alignment"]["input_delay_s"]["a"] == pytest.approx(0.06, abs=0.011)
    assert np.isfinite(made.states).all() and (made.states[:, :, 0] >= 0.1 - 0.05).all()


def test_fewer_than_three_recordings_are_split_by_time(logs):
    made = dataset_from_logs(DataSettings.from_mapping({**FORMAT, "logs": ["run1"], "window": 32}), logs, STEP,
                             (0.6, 0.2, 0.2), 30)
    assert made.meta["held_out"].startswith("by time")
    train, check, test = (made.parts[p] for p in ("train", "check", "test"))
    assert len(train) and len(check) and len(test) and train.max() < check.min() <= check.max() < test.min()
    assert len(train) + len(check) + len(test) == len(made.states)


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "testbench", *args], cwd=cwd, capture_output=True, text=True,
                          check=False, timeout=900)


def test_identify_data_writes_the_report_on_held_out_recordings(logs, tmp_path):
    settings = tmp_path / "identify.yaml"
    settings.write_text(json.dumps({"data": FORMAT, "vertex_contraction": None,
                                    "anfis": {"mfs": [2, 1, 1, 1, 1], "epochs": 5}}))
    done = cli("identify", "--settings", str(settings), "--data", *(str(logs / f"run{k}") for k in (1, 2, 3)),
               "--out", str(tmp_path / "m.json"), "--report", str(tmp_path / "rep"), cwd=tmp_path)
    assert done.returncode in (0, 1), done.stderr
    report = json.loads((tmp_path / "rep" / "identification.json").read_text())
    assert set(report["one_step_pct"]) == {"ts", "arx", "persistence"}
    assert set(report["open_loop_rmse"]) >= {"ts", "arx", "arx_over_ts"}
    assert report["dataset"]["source"] == "logs" and [r["part"] for r in report["dataset"]["logs"]] == \
        ["train", "check", "test"]
    # even a small model of little data (2 rules, 360 samples) beats persistence and ARX where they are weak
    assert report["one_step_pct"]["ts"]["vx"] < 0.5 * report["one_step_pct"]["persistence"]["vx"]
    assert report["open_loop_rmse"]["arx_over_ts"]["omega"] > 2
    assert any("training samples" in w for w in report["dataset"]["warnings"])  # 360 < MIN_TRAIN_STEPS
    html = (tmp_path / "rep" / "identification.html").read_text()
    card = html[html.index("Data: recorded logs"):]
    card = card[:card.index("</section>")]
    for text in ("1:run1", "2:run2", "3:run3", "Input latency", "reconstructed", "training samples"):
        assert text in card
    delay = report["dataset"]["time_alignment"]["input_delay_s"]["a"]
    assert delay == pytest.approx(0.06, abs=0.011) and f"<td>{delay:g}</td>" in card.replace(" class=\"num\"", "")
    model = json.loads((tmp_path / "m.json").read_text())
    assert model["provenance"]["plant"]["kind"] == "logs"
    # a retrain from logs: no plant to excite, the held-out recordings are the independent data
    settings.write_text(json.dumps({"data": FORMAT, "vertex_contraction": None,
                                    "anfis": {"mfs": [2, 1, 1, 1, 1], "epochs": 1}}))
    again = cli("identify", "--settings", str(settings), "--data", *(str(logs / f"run{k}") for k in (1, 2, 3)),
                "--out", str(tmp_path / "m.json"), "--report", str(tmp_path / "rep2"), cwd=tmp_path)
    assert again.returncode in (0, 1), again.stderr
    record = json.loads((tmp_path / "rep2" / "identification.json").read_text())["retrain"]
    assert record["decided_on"] == "test" and set(record["figures"]) == {"test"} and "independent" not in record
    assert record["figures"]["test"]["samples"] == report["dataset"]["samples"]["test"]
    assert "held-out recordings" in record["rule"] and "held-out recordings" in again.stderr


def test_a_bad_log_exits_2_naming_file_and_line(logs, tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    for t in ("cmd", "imu", "odom"):
        (bad / f"{t}.csv").write_text((logs / "run1" / f"{t}.csv").read_text())
    lines = (bad / "imu.csv").read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0] + ",n/a"
    (bad / "imu.csv").write_text("\n".join(lines) + "\n")
    settings = tmp_path / "identify.yaml"
    settings.write_text(json.dumps({"data": FORMAT}))
    done = cli("identify", "--settings", str(settings), "--data", str(bad), str(logs / "run2"), str(logs / "run3"),
               "--out", str(tmp_path / "m.json"), "--report", str(tmp_path / "rep"), cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"{bad / 'imu.csv'}:6" in done.stderr and "'yaw_rate'" in done.stderr


def test_the_shipped_recordings_are_what_the_docs_say():
    from testbench.identify.settings import IdentifySettings

    folder = Path(__file__).resolve().parents[2] / "scenarios" / "logs"
    settings = IdentifySettings.load(folder / "identify.yml")
    data = DataSettings.from_mapping(settings.data)
    fmt = data.log_format()
    from testbench.identify.logs import recording_files
    from testbench.logs import join

    total = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
    assert total < 700_000 and len(data.logs) == 6
    for entry in data.logs:
        files = recording_files(entry, folder)
        assert [f.name for f in files] == ["cmd.csv.gz", "imu.csv.gz", "odom.csv.gz"]
        rec = join(read_files(files, fmt), fmt, STEP)
        rates = {s: v["rate_hz"] for s, v in rec.describe()["streams"].items()}
        assert rates["delta"] == pytest.approx(30, rel=0.02) and rates["omega"] == pytest.approx(50, rel=0.02)
        assert rates["vx"] == pytest.approx(25, rel=0.02) and not rec.measures_vy
        assert (rec.values["vx"] < -0.1).any() and len(rec.segments) >= 2  # reversing and standstill split it
        assert rec.time[-1] > 59.0
