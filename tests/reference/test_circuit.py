"""Tracks from centre-line files against independent references: the loop the file's points describe (its
perimeter, its borders as polylines, brute-force distances) and the files' own widths."""
from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbench.errors import InputError
from testbench.reference.circuit import centreline_track
from testbench.resources import examples

CIRCUITS = examples() / "circuits"
HEADER = "# x_m,y_m,w_tr_right_m,w_tr_left_m\n"


def loop_points(n: int = 200, a: float = 60.0, b: float = 35.0, seed: int = 0) -> np.ndarray:
    """An ellipse run anticlockwise with widths that vary and differ left and right, and 2 cm of noise on the
    points: columns x, y, width right, width left."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x, y = a * np.cos(t) + 0.02 * rng.standard_normal(n), b * np.sin(t) + 0.02 * rng.standard_normal(n)
    return np.column_stack([x, y, 4.0 + 1.5 * np.sin(3 * t), 5.0 + np.cos(2 * t)])


def write(path: Path, rows: np.ndarray, header: str = HEADER) -> Path:
    path.write_text(header + "".join(",".join(f"{v:.6f}" for v in r) + "\n" for r in rows))
    return path


def file_borders(rows: np.ndarray, track, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The file's borders in track coordinates: each point plus its width along the normal of the file's own
    closed polyline (central differences)."""
    x, y = track.placement.to_track(rows[:, 0], rows[:, 1])
    p = np.column_stack([x, y])
    tangent = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    return p + scale * rows[:, 3:4] * normal, p - scale * rows[:, 2:3] * normal


def polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Brute-force distance of each point to a polyline."""
    a, d = line[:-1], np.diff(line, axis=0)
    rel = points[:, None, :] - a[None]
    u = np.clip(np.einsum("nij,ij->ni", rel, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return np.min(np.linalg.norm(rel - u[..., None] * d[None], axis=2), axis=1)


@pytest.mark.parametrize("scale", [1.0, 0.1])
def test_a_loop_file_becomes_a_closed_track_with_the_files_borders(tmp_path, scale):
    rows = loop_points()
    track = centreline_track(write(tmp_path / "loop.csv", rows), scale=scale)
    assert track.closed and track.closure_error()[0] < 1e-9 and track.heading(track.length) == pytest.approx(2 * math.pi)
    perimeter = np.sum(np.linalg.norm(np.diff(np.r_[rows[:, :2], rows[:1, :2]], axis=0), axis=1))
    assert track.length == pytest.approx(scale * perimeter, rel=2e-3)  # the polyline cuts the ellipse's curve
    assert track.centerline(0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)  # the plant's default pose
    left, right = track.borders(ds=0.05 * scale)
    want_left, want_right = file_borders(rows, track, scale)
    # the same borders: every file border point lies on the track's border (to the noise on the normals)
    assert np.max(polyline_distance(want_left, left)) < 0.04 * scale
    assert np.max(polyline_distance(want_right, right)) < 0.04 * scale
    wl, wr = track.widths_at(np.linspace(0.0, track.length, 500))
    assert np.all(wl > 0) and np.all(wr > 0) and 0 < track.half_width <= min(wl.min(), wr.min())
    assert np.ptp(wl) > 1.5 * scale and np.ptp(wr) > 2.5 * scale  # they vary, as the file's do


def test_header_names_the_columns_in_any_order_and_the_loop_end_may_be_written(tmp_path):
    rows = loop_points()
    plain = centreline_track(write(tmp_path / "a.csv", rows))
    swapped = rows[:, [3, 0, 2, 1]]
    again = centreline_track(write(tmp_path / "b.csv", np.r_[swapped, swapped[:1]],
                                   "# w_tr_left_m; x_m; w_tr_right_m; y_m\n"))
    assert again.length == pytest.approx(plain.length, rel=1e-12)
    assert np.array_equal(again.widths.left, plain.widths.left)


def test_an_open_file_is_an_open_track(tmp_path):
    rows = loop_points()[:100]
    track = centreline_track(write(tmp_path / "open.csv", rows), closed=False)
    assert not track.closed and track.laps(np.arange(3.0), np.array([0.0, 10.0, 1e4])) == []


@pytest.mark.parametrize(("body", "message", "line"), [
    ("1,2,3\n" * 12, "expected 4 columns", 2),
    ("0,0,1,1\n" * 3, "at least 10 points", None),
    ("".join(f"{i},{i % 2},1,1\n" for i in range(11)) + "11,0,nan,1\n", "w_tr_right_m is not a finite number", 13),
    ("".join(f"{i},{i % 2},1,1\n" for i in range(5)) + "5,0,-1,1\n" + "".join(f"{i},0,1,1\n" for i in range(6, 12)),
     "widths must be positive", 7),
    ("".join(f"{i},{i % 2},1,1\n" for i in range(5)) + "5,x,1,1\n", "not a number", 7),
])
def test_bad_files_name_the_file_and_line(tmp_path, body, message, line):
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + body)
    with pytest.raises(InputError, match=message) as err:
        centreline_track(path)
    assert err.value.file == str(path) and err.value.line == line


def test_a_missing_column_and_a_crossing_loop_are_refused(tmp_path):
    path = tmp_path / "names.csv"
    path.write_text("# x_m,y_m,w_tr_left_m\n" + "".join(f"{i},0,1\n" for i in range(12)))
    with pytest.raises(InputError, match="missing column"):
        centreline_track(path)
    t = np.linspace(0.0, 2 * np.pi, 120, endpoint=False)  # a figure eight turns 0 times
    eight = np.column_stack([40 * np.sin(t), 20 * np.sin(2 * t), np.full(120, 3.0), np.full(120, 3.0)])
    with pytest.raises(InputError, match="crosses"):
        centreline_track(write(tmp_path / "eight.csv", eight))


def test_a_loop_that_turns_once_but_crosses_itself_or_overlaps_is_refused_with_its_place(tmp_path):
    """z = e^it + 0.3 e^2it + 0.5 e^-2it turns once (clockwise) and crosses itself; a peanut (r = 1 + 0.8 cos 2t)
    has a waist where its two sides are 2 * 0.2 R apart: a track 0.25 R wide on the inside (left) overlaps there,
    0.05 R does not."""
    t = np.linspace(0.0, 2 * np.pi, 300, endpoint=False)
    z = 40 * (np.exp(1j * t) + 0.3 * np.exp(2j * t) + 0.5 * np.exp(-2j * t))
    path = write(tmp_path / "twice.csv", np.column_stack([z.real, z.imag, np.full(300, 1.0), np.full(300, 1.0)]))
    with pytest.raises(InputError, match=r"the centre line crosses itself at s = [\d.]+ m and s = [\d.]+ m of the "
                                         r"centre line \(x = -?[\d.]+, y = -?[\d.]+ in the file\)") as err:
        centreline_track(path)
    assert err.value.file == str(path)
    # the place named is on the file's loop (in its coordinates), near where it crosses itself
    x, y = (float(v) for v in re.search(r"x = (\S+), y = (\S+) in", str(err.value)).groups())
    assert np.min(np.abs(z - (x + 1j * y))) < 2.0
    r = 100 * (1 + 0.8 * np.cos(2 * t))
    rows = np.column_stack([r * np.cos(t), r * np.sin(t), np.full(300, 2.0), np.full(300, 25.0)])
    with pytest.raises(InputError, match="the left border .* overlaps itself"):
        centreline_track(write(tmp_path / "peanut.csv", rows))
    rows[:, 3] = 5.0
    assert centreline_track(write(tmp_path / "peanut.csv", rows)).overlap() is None


def test_smoothing_that_leaves_the_borders_is_refused_with_the_place(tmp_path):
    rows = loop_points()
    rows[:, 2:] = 0.05  # a 10 cm wide track: a 1 m smoothing cannot stay inside it
    with pytest.raises(InputError, match=r"leaves the track's (left|right) border at s = [\d.]+ m"):
        centreline_track(write(tmp_path / "narrow.csv", rows), smoothing=1.0)


@pytest.mark.parametrize("name", ["BrandsHatch", "Norisring"])
def test_shipped_circuits_keep_the_files_widths(name):
    rows = np.loadtxt(CIRCUITS / f"{name}.csv", delimiter=",", comments="#")
    track = centreline_track(CIRCUITS / f"{name}.csv", scale=0.1)
    assert track.closed
    left, right = track.widths_at(np.linspace(0.0, track.length, 2000))
    # the total width is the file's (smoothing moves the centre within it; inside hairpins it is limited)
    assert np.median(left + right) == pytest.approx(0.1 * np.median(rows[:, 2] + rows[:, 3]), rel=0.02)
    assert left.min() > 0 and right.min() > 0


SCENARIO = """\
extends: {base}
name: {name}
duration: 1.0
reference: {{track: {track}, switch_time: 0.0}}
criteria: null
"""


def test_track_files_next_to_a_scenario_are_read_from_its_folder_once(tmp_path):
    folder = tmp_path / "scen"
    folder.mkdir()
    write(folder / "loop.csv", loop_points())
    (folder / "square.yaml").write_text("half_width: 0.4\nsegments: [[2, 0], [1.5707963267948966, 1], [2, 0], "
                                        "[1.5707963267948966, 1], [2, 0], [1.5707963267948966, 1], [2, 0], "
                                        "[1.5707963267948966, 1]]\n")
    base = Path(__file__).parents[2] / "scenarios" / "paper_racing.yaml"
    names = []
    for name, track in (("yaml_track", "square.yaml"), ("csv_track", "{file: loop.csv, scale: 0.05}"),
                        ("csv_name", "loop.csv")):
        (folder / f"{name}.yaml").write_text(SCENARIO.format(base=base, name=name, track=track))
        names.append(f"scen/{name}.yaml")
    done = subprocess.run([sys.executable, "-m", "testbench", "validate", *names], cwd=tmp_path,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    (folder / "missing.yaml").write_text(SCENARIO.format(base=base, name="missing", track="{file: nowhere.csv}"))
    done = subprocess.run([sys.executable, "-m", "testbench", "validate", "scen/missing.yaml"], cwd=tmp_path,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2 and f"track file not found: {folder / 'nowhere.csv'}" in done.stdout + done.stderr


def test_a_bad_track_file_is_an_input_error_with_its_line(tmp_path):
    (tmp_path / "bad.csv").write_text(HEADER + "".join(f"{i},{i % 2},1,1\n" for i in range(11)) + "11,0,1,nan\n")
    base = Path(__file__).parents[2] / "scenarios" / "paper_racing.yaml"
    (tmp_path / "s.yaml").write_text(SCENARIO.format(base=base, name="bad", track="{file: bad.csv, scale: 0.1}"))
    done = subprocess.run([sys.executable, "-m", "testbench", "run", "s.yaml", "--out", "out"], cwd=tmp_path,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2 and "Traceback" not in done.stderr + done.stdout
    assert f"{tmp_path / 'bad.csv'}:13" in done.stderr + done.stdout
    assert "w_tr_left_m is not a finite number" in done.stderr + done.stdout
