"""Recorded logs (testbench.logs): topic files at their own rates joined on time and resampled to the step,
checked against the signals they were written from."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from testbench.errors import InputError
from testbench.logs import LogFormat, read_recording
from testbench.vehicle import Vehicle

STEP = 1.0 / 30.0
EPOCH = 1_700_000_000
FMT = LogFormat.from_mapping({"time": ["t_s", "t_ns"], "scale": {"omega": math.pi / 180},
                              "signals": {"delta": "cmd.steer", "a": "cmd.accel", "vx": "odom.v_long", "vy": None,
                                          "omega": "imu.yaw_rate"}})


def vx_of(t):
    return 1.0 + 0.05 * t


def omega_of(t):
    return 0.5 * np.sin(t)


def steer_of(t):
    return 0.1 * np.sign(np.sin(2.0 * t))


def write(path: Path, header: str, stamps: np.ndarray, *columns: np.ndarray) -> None:
    sec = EPOCH + np.floor(stamps).astype(int)
    ns = np.round((stamps - np.floor(stamps)) * 1e9).astype(int)
    rows = [",".join([str(s), str(n), *(repr(float(c[i])) for c in columns)]) for i, (s, n) in enumerate(zip(sec, ns))]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")


def make_log(folder: Path, duration: float = 10.0, seed: int = 0, drop: tuple[float, float] | None = None) -> list[Path]:
    """cmd at 30 Hz, imu at 50 Hz (deg/s), odom at 25 Hz, each jittered, from known signals of time."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    t_cmd = 0.004 + np.arange(int(duration * 30)) / 30 + rng.normal(0, 0.002, int(duration * 30))
    t_imu = 0.011 + np.arange(int(duration * 50)) / 50 + rng.normal(0, 0.001, int(duration * 50))
    t_odom = 0.017 + np.arange(int(duration * 25)) / 25 + rng.normal(0, 0.002, int(duration * 25))
    if drop is not None:
        t_odom = t_odom[(t_odom < drop[0]) | (t_odom > drop[1])]
    write(folder / "cmd.csv", "t_s,t_ns,steer,accel", t_cmd, steer_of(t_cmd), 0.5 + 0.0 * t_cmd)
    write(folder / "imu.csv", "t_s,t_ns,yaw_rate", t_imu, np.degrees(omega_of(t_imu)))
    write(folder / "odom.csv", "t_s,t_ns,v_long", t_odom, vx_of(t_odom))
    return [folder / f"{n}.csv" for n in ("cmd", "imu", "odom")]


def test_topics_are_joined_and_resampled(tmp_path):
    rec = read_recording(make_log(tmp_path / "run1"), FMT, STEP)
    cmd = np.loadtxt(tmp_path / "run1" / "cmd.csv", delimiter=",", skiprows=1)
    t_cmd = (cmd[:, 0] - EPOCH) + cmd[:, 1] * 1e-9
    starts = [np.loadtxt(tmp_path / "run1" / f"{n}.csv", delimiter=",", skiprows=1, max_rows=1) for n in ("imu", "odom")]
    begin = max((s[0] - EPOCH) + s[1] * 1e-9 for s in starts)
    assert rec.time[0] == pytest.approx(t_cmd[t_cmd >= begin][0], abs=1e-9)  # the first command after all began
    np.testing.assert_allclose(np.diff(rec.time), STEP, atol=1e-9)
    t = rec.time
    np.testing.assert_allclose(rec.values["vx"], vx_of(t), atol=1e-9)  # linear: interpolation is exact
    np.testing.assert_allclose(rec.values["omega"], omega_of(t), atol=2e-4)  # deg/s scaled, interpolated at 50 Hz
    assert np.isnan(rec.values["vy"]).all() and not rec.measures_vy
    # delta: the held command averaged over each step, against a fine numerical integral of the held signal
    fine = np.linspace(0.0, 1.0, 2001)[:-1]
    for k in (3, 40, 150):
        tk = t[k] + STEP * fine
        held = cmd[np.searchsorted(t_cmd, tk, side="right") - 1, 2]
        assert rec.values["delta"][k] == pytest.approx(held.mean(), abs=2e-4)
    described = rec.describe()
    assert described["streams"]["omega"]["rate_hz"] == pytest.approx(50, rel=0.01)
    assert described["streams"]["vx"]["rate_hz"] == pytest.approx(25, rel=0.01)
    assert rec.segments == [(0, len(t))] and described["vy"] == "reconstructed"


def test_gaps_and_the_envelope_split_segments(tmp_path):
    rec = read_recording(make_log(tmp_path / "run1", drop=(4.0, 5.0)), FMT, STEP)
    (_, b0), (a1, b1) = rec.segments
    assert rec.time[b0 - 1] < 4.0 and rec.time[a1] > 5.0 - 1e-9 and b1 == len(rec.time)
    tight = read_recording(make_log(tmp_path / "run2"), FMT, STEP, Vehicle(speed=(0.1, 1.25)))  # vx > 1.25 at 5 s
    assert tight.segments == [(0, int(np.flatnonzero(tight.values["vx"] > 1.25)[0]))]


def test_reversing_and_standstill_are_outside(tmp_path):
    files = make_log(tmp_path / "run1")
    odom = files[2].read_text().splitlines()
    rows = [odom[0]] + [",".join(r.split(",")[:2] + [str(-0.3 if 3.0 < i / 25 < 4.0 else 0.0 if 6 < i / 25 < 7 else
                                                         float(r.split(",")[2]))])
                        for i, r in enumerate(odom[1:])]
    files[2].write_text("\n".join(rows) + "\n")
    rec = read_recording(files, FMT, STEP)
    inside = rec.inside
    assert not inside[(rec.time > 3.1) & (rec.time < 3.9)].any() and not inside[(rec.time > 6.1) & (rec.time < 6.9)].any()
    assert len(rec.segments) == 3


@pytest.mark.parametrize("edit, message, line", [
    (lambda text: text.replace("0.5", "oops", 1), "column 'accel': 'oops' is not a number", 3),
    (lambda text: text.replace("t_ns", "nanos", 1), "no time column 't_ns'", 1),
    (lambda text: "\n".join(text.splitlines()[:5] + ["1,2"]) + "\n", "2 values, the header has 4 columns", 6),
])
def test_bad_files_name_file_line_and_column(tmp_path, edit, message, line):
    files = make_log(tmp_path / "run1")
    lines = files[0].read_text().splitlines()
    lines.insert(1, "# a comment line")
    files[0].write_text(edit("\n".join(lines) + "\n"))
    with pytest.raises(InputError) as err:
        read_recording(files, FMT, STEP)
    assert message in err.value.message and err.value.file == str(files[0]) and err.value.line == line


def test_unknown_columns_and_signals_are_named(tmp_path):
    files = make_log(tmp_path / "run1")
    wrong = LogFormat.from_mapping({"time": ["t_s", "t_ns"], "signals": {"vx": "odom.v_lng", "delta": "cmd.steer",
                                                                             "a": "cmd.accel", "omega": "imu.yaw_rate"}})
    with pytest.raises(InputError, match="no column 'odom.v_lng'.*did you mean 'odom.v_long'") as err:
        read_recording(files, wrong, STEP)
    assert err.value.key == "signals.vx"
    with pytest.raises(InputError, match="unknown signal 'yaw'"):
        LogFormat.from_mapping({"signals": {"yaw": "imu.yaw_rate"}})
    with pytest.raises(InputError, match="signals.omega must name a column"):
        LogFormat.from_mapping({"signals": {"omega": None}})


def test_semicolons_and_tabs_separate_columns_too(tmp_path):
    files = make_log(tmp_path / "run1")
    a = read_recording(files, FMT, STEP)
    for f, sep in zip(files, (";", "\t", ";")):
        f.write_text(f.read_text().replace(",", sep))
    b = read_recording(files, FMT, STEP)
    for s in ("delta", "a", "vx", "omega"):
        np.testing.assert_array_equal(a.values[s], b.values[s])


def test_one_column_of_seconds_and_gzip(tmp_path):
    import gzip

    files = make_log(tmp_path / "run1")
    fmt = LogFormat.from_mapping({"time": "t", "scale": FMT.scale, "signals": FMT.signals})
    for f in files:  # seconds + ns -> one column of epoch seconds, gzip-compressed
        data = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
        header = "t," + ",".join(f.read_text().splitlines()[0].split(",")[2:])
        rows = [",".join([f"{r[0] + r[1] * 1e-9:.9f}", *(repr(float(v)) for v in r[2:])]) for r in data]
        Path(str(f) + ".gz").write_bytes(gzip.compress((header + "\n" + "\n".join(rows) + "\n").encode()))
    a = read_recording(files, FMT, STEP)
    b = read_recording([Path(str(f) + ".gz") for f in files], fmt, STEP)
    assert len(a.time) == len(b.time)
    for s in ("delta", "a", "vx", "omega"):
        np.testing.assert_allclose(a.values[s], b.values[s], atol=1e-6)


def test_mdf4_logs_read_as_csv(tmp_path):
    asammdf = pytest.importorskip("asammdf")
    files = make_log(tmp_path / "run1")
    mdf = asammdf.MDF(version="4.10")
    for f in files:  # one channel group per topic, each with its own time stamps
        data = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
        names = f.read_text().splitlines()[0].split(",")[2:]
        stamps = (data[:, 0] - EPOCH) + data[:, 1] * 1e-9
        mdf.append([asammdf.Signal(data[:, 2 + i], stamps, name=n) for i, n in enumerate(names)])
    mdf.save(tmp_path / "log.mf4", overwrite=True)
    mdf.close()
    a = read_recording(files, FMT, STEP)
    b = read_recording([tmp_path / "log.mf4"], LogFormat.from_mapping(
        {"scale": FMT.scale, "signals": {"delta": "steer", "a": "accel", "vx": "v_long", "vy": None,
                                         "omega": "yaw_rate"}}), STEP)
    np.testing.assert_allclose(b.time - b.time[0], a.time - a.time[0], atol=1e-9)
    for s in ("delta", "a", "vx", "omega"):
        np.testing.assert_allclose(a.values[s], b.values[s], atol=1e-7)
