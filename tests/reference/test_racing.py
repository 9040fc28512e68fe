"""The `racing` reference source on its own: references on and off the centre line, rate limits, the mode
switch, lap counting with an ideal follower, pose noise, settings; and `track_metrics` on synthetic traces."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from testbench.blocks import REFERENCE_COLUMNS, BlockContext, check_block, resolve
from testbench.context import RunContext
from testbench.envelope import STEP, X_MAX
from testbench.errors import InputError, SimulationError
from testbench.reference.laps import track_metrics
from testbench.reference.profile import BRAKE_LIMIT, DRIVE_LIMIT
from testbench.reference.racing import COLUMNS, RacingPlanner, steady_sideslip
from testbench.reference.track import Track
from testbench.vehicle import BARC

KAPPA = math.pi / 4.5


def planner(seed: int = 0, vx0: float = 1.0, run_context: RunContext | None = None, **settings) -> RacingPlanner:
    context = BlockContext(seed=seed) if run_context is None else BlockContext(seed=seed, run_context=run_context)
    p = resolve("reference", "racing")({"type": "racing", **settings}, context)
    p.reset(0, np.array([vx0, 0.0, 0.0]), np.zeros(2))
    return p


def pose(track: Track, s: float, ey: float = 0.0, epsi: float = 0.0) -> dict[str, float]:
    x, y, psi = track.centerline(s)
    return {"vx": 1.0, "omega": 0.0, "X": x - ey * math.sin(psi), "Y": y + ey * math.cos(psi), "psi": psi + epsi}


def test_block_protocol_and_info():
    p = planner()
    check_block(p, "reference")
    rows = p.make_step(0.0, pose(p.track, 0.3, ey=0.05, epsi=0.02), 7)
    assert rows.shape == (7, len(p.columns)) and p.columns == COLUMNS
    assert set(COLUMNS) <= set(REFERENCE_COLUMNS)
    # the lateral columns: the errors to the centre line now, its curvature ahead, the bounds
    assert rows[:, 2:4] == pytest.approx(np.tile([0.05, 0.02], (7, 1)), abs=1e-9)
    assert np.all(rows[:, 4] == 0.0)  # the first straight
    assert rows[:, 5:] == pytest.approx(np.tile([-0.35, 0.35], (7, 1)))  # half width 0.4 less the bound margin
    p = planner()
    rows = p.make_step(0.0, pose(p.track, 0.3), 7)
    assert p.info == pytest.approx({"s": 0.3, "ey": 0.0, "epsi": 0.0, "lap": 0.0, "mode": 0.0}, abs=1e-12)
    assert p.track.name == "l_shape" and p.profile.lap_time == pytest.approx(7.912, abs=1e-3)


def test_on_the_centre_line_the_yaw_rate_is_curvature_times_speed():
    p = planner(start_s=3.0, sideslip=False)
    rows = p.make_step(0.0, pose(p.track, 3.0), 7)  # inside the first left arc, at the cruise speed
    assert rows[:, 0] == pytest.approx(np.ones(7))
    assert rows[:, 1] == pytest.approx(np.full(7, KAPPA), abs=1e-12)
    # with the sideslip the car is on its course when its heading is beta to the outside of the tangent
    beta = steady_sideslip(1.0, KAPPA)
    assert 0.07 < beta < 0.09
    p = planner(start_s=3.0)
    assert p.make_step(0.0, pose(p.track, 3.0, epsi=-beta), 7)[:, 1] == pytest.approx(np.full(7, KAPPA), abs=1e-12)
    p = planner(start_s=3.0)
    assert np.all(p.make_step(0.0, pose(p.track, 3.0), 7)[:, 1] < KAPPA)  # heading on the tangent: steer out
    # approaching the left -> right flip at s = 5.5: the feed-forward ramps through zero, centred on the flip
    s0 = 5.5 - 3 * STEP  # row 3 is at the flip
    p = planner(start_s=s0, sideslip=False)
    rows = p.make_step(0.0, pose(p.track, s0), 7)
    width = 0.3 * 1.0
    expected = [KAPPA * (min(1, max(-1, (5.5 - (s0 + i * STEP)) / (width / 2)))) for i in range(7)]
    assert rows[:, 1] == pytest.approx(expected, abs=1e-12)
    assert rows[3, 1] == pytest.approx(0.0, abs=1e-12)


def test_path_following_correction_sign_size_and_decay():
    p = planner(k_ey=1.0, k_epsi=2.0)
    rows = p.make_step(0.0, pose(p.track, 0.4, ey=0.1), 7)  # 0.1 m left of the start straight, v = 1
    assert rows[0, 1] == pytest.approx(-1.0 * 1.0 * 0.1)  # steer right, back to the line
    assert np.all(np.diff(np.abs(rows[:3, 1])) < 0)  # the predicted error shrinks: the correction decays
    p = planner(k_ey=1.0, k_epsi=2.0)
    rows = p.make_step(0.0, pose(p.track, 0.4, epsi=-0.2), 7)  # heading 0.2 rad to the right of the track
    assert rows[0, 1] == pytest.approx(2.0 * math.sin(0.2))
    p = planner()
    rows = p.make_step(0.0, pose(p.track, 0.4, ey=-0.35, epsi=-1.0), 7)
    assert np.max(np.abs(rows[:, 1])) == pytest.approx(float(X_MAX[2]))  # clipped to the envelope


def ideal_run(p: RacingPlanner, steps: int, n: int = 7, s0: float = 0.0):
    """The car follows the reference perfectly: on the centre line, advancing by v_ref * h per step."""
    s, rows, infos = s0, [], []
    for k in range(steps):
        r = p.make_step(k * STEP, pose(p.track, s), n)
        rows.append(r)
        infos.append(dict(p.info))
        s += r[0, 0] * STEP
    return np.array(rows), infos


class VectorReference:
    """The module docstring's preview written with numpy arrays over the rows (the planner itself runs one
    plain-float loop): projection of the whole trace at once, the path's tables by np.interp, the profile, the mean
    curvature, the blend, the lateral columns."""

    def __init__(self, p: RacingPlanner, v0: float):
        self.p, self.s, self.v, self.plan = p, p.settings.start_s, v0, np.array([v0])

    def path(self, s: float, sigma: np.ndarray, width: np.ndarray):
        """Offset, heading offset and arc length at centre progress s; mean curvature and centre progress at the
        arc lengths sigma (np.interp on the racing line's tables, periodic; the track itself for the centre line)."""
        track, line = self.p.track, self.p.path
        if self.p.settings.line == "centre":
            return 0.0, 0.0, s, np.asarray(track.mean_curvature(sigma, width)), sigma
        turn = line.heading[-1] - line.heading[0]

        def heading(at):
            laps = np.floor(at / line.length)
            return np.interp(at - laps * line.length, line.sigma, line.heading) + laps * turn

        theta = line.heading - track.heading(line.s)
        kappa = (heading(sigma + width / 2) - heading(sigma - width / 2)) / width
        laps = np.floor(sigma / line.length)
        centre = np.interp(sigma - laps * line.length, line.sigma, line.s) + laps * track.length
        return (np.interp(s, line.s, line.offset), np.interp(s, line.s, theta), np.interp(s, line.s, line.sigma),
                kappa, centre)

    def rows(self, t: float, pose: dict[str, float], n: int) -> np.ndarray:
        cfg, h, track = self.p.settings, STEP, self.p.track
        s, ey, epsi = (float(a[0]) for a in track.project(np.array([pose["X"]]), np.array([pose["Y"]]),
                                                          np.array([pose["psi"]]), s_guess=np.array([self.s])))
        speed = self.plan[np.minimum(np.arange(1, n + 1), len(self.plan) - 1)]
        offset, theta, sigma, _, _ = self.path(s, np.zeros(1), np.ones(1))
        s_i = sigma + h * np.concatenate([[0.0], np.cumsum(speed[:-1])])
        _, _, _, kappa, centre = self.path(s, s_i, cfg.smoothing_time * speed)
        racing = np.clip((t + h * np.arange(n) - cfg.switch_time) / max(cfg.switch_ramp, 1e-12), 0.0, 1.0)
        fastest = np.asarray(self.p.profile(s_i))
        target = np.minimum(cfg.cruise_speed, fastest) + racing * np.maximum(fastest - cfg.cruise_speed, 0.0)
        v, omega, prev = np.empty(n), np.empty(n), self.v
        k_ey, k_epsi = cfg.gains(BARC)
        e_y, e_psi = ey - offset, epsi - theta
        for i in range(n):
            prev = min(max(target[i], prev - BRAKE_LIMIT * h), prev + DRIVE_LIMIT * h)
            course = e_psi + steady_sideslip(prev, kappa[i])
            omega[i] = np.clip(kappa[i] * prev - prev * (k_ey * e_y + k_epsi * np.sin(course)),
                               -X_MAX[2], X_MAX[2])
            v[i] = prev
            e_y, e_psi = e_y + h * prev * np.sin(course), e_psi + h * (omega[i] - kappa[i] * prev)
        self.s, self.v, self.plan = s, v[0], v
        bound = track.half_width - cfg.bound_margin
        return np.column_stack([v, omega, np.full(n, ey), np.full(n, epsi), track.curvature(centre),
                                np.full(n, -bound), np.full(n, bound)])


@pytest.mark.parametrize("line", ["centre", "racing"])
def test_preview_matches_a_vectorized_reference(line):
    """Off the path, in every kind of segment, through the switch to racing: the same rows (round-off)."""
    p = planner(vx0=0.8, switch_time=4.0, switch_ramp=1.0, line=line)
    ref = VectorReference(p, 0.8)
    rng = np.random.default_rng(11)
    s = 0.0
    for k in range(round(12 / STEP)):
        seen = pose(p.track, s, ey=0.15 * math.sin(0.7 * k * STEP), epsi=0.05 * rng.standard_normal())
        rows = p.make_step(k * STEP, seen, 7)
        np.testing.assert_allclose(rows, ref.rows(k * STEP, seen, 7), rtol=0, atol=1e-9)
        s += rows[0, 0] * STEP


def test_speed_is_rate_limited_switches_mode_and_reaches_the_profile():
    p = planner(vx0=0.5, switch_time=10.0, switch_ramp=2.0)
    up, down = DRIVE_LIMIT, BRAKE_LIMIT
    rows, infos = ideal_run(p, steps=round(30 / STEP))
    v = rows[:, 0, 0]
    assert v[0] == pytest.approx(0.5 + up * STEP)  # from the car's speed at t = 0
    dv = np.diff(v)
    assert np.all(dv <= up * STEP + 1e-12) and np.all(dv >= -down * STEP - 1e-12)
    preview = np.diff(rows[:, :, 0], axis=1)
    assert np.all(preview <= up * STEP + 1e-12) and np.all(preview >= -down * STEP - 1e-12)
    t = np.arange(len(v)) * STEP
    mode = np.array([i["mode"] for i in infos])
    assert np.all(mode == (t >= 10.0))
    assert v[(t > 2) & (t < 10)] == pytest.approx(np.ones(np.sum((t > 2) & (t < 10))))
    # racing: once the ramp is over the reference is the profile (the ideal car stays on it)
    late = t > 13
    s = np.array([i["s"] for i in infos])
    assert v[late] == pytest.approx(p.profile(s[late]), abs=1e-9)
    assert np.min(v[late]) == pytest.approx(np.min(p.profile.v), abs=1e-3)
    assert np.max(np.abs(rows[:, :, 1])) <= X_MAX[2]


def test_laps_are_counted_from_progress():
    p = planner(switch_time=0.0, switch_ramp=0.0, vx0=2.0)
    rows, infos = ideal_run(p, steps=round(25 / STEP))
    s_total = np.concatenate([[0.0], np.cumsum(rows[:-1, 0, 0] * STEP)])
    laps = np.array([i["lap"] for i in infos])
    assert laps == pytest.approx(np.floor(s_total / p.track.length + 1e-9))
    assert laps[-1] == 3  # 25 s at ~2.5 m/s on a 19.23 m lap


def test_start_s_and_the_start_line_seen_with_noise():
    p = planner(start_s=10.0)
    p.make_step(0.0, pose(p.track, 10.0), 1)
    assert p.info["s"] == pytest.approx(10.0) and p.info["lap"] == 0
    p = planner()  # start_s = 0, but the car is at s = 10: found by a search of the whole track
    p.make_step(0.0, pose(p.track, 10.0, ey=0.1), 1)
    assert p.info["s"] == pytest.approx(10.0) and p.info["ey"] == pytest.approx(0.1) and p.info["lap"] == 0
    p = planner()
    p.make_step(0.0, pose(p.track, p.track.length - 0.01), 1)  # just behind the line: not a lap
    assert p.info["lap"] == 0 and p.info["s"] == pytest.approx(p.track.length - 0.01)


def test_a_plant_without_pose_is_a_clear_error():
    p = planner()
    with pytest.raises(SimulationError, match="needs the plant's pose"):
        p.make_step(0.0, {"vx": 1.0, "omega": 0.0, "X": math.nan, "Y": math.nan, "psi": math.nan}, 1)


def test_pose_noise_is_seeded_and_has_the_set_size():
    on_line = pose(Track.load("l_shape"), 0.5)

    def lateral(seed: int) -> np.ndarray:
        p = planner(seed=seed, pose_noise=[0.02, 0.01])
        out = []
        for k in range(600):
            p.make_step(k * STEP, on_line, 1)
            out.append((p.info["ey"], p.info["epsi"]))
        return np.array(out)

    a, b, c = lateral(1), lateral(1), lateral(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.std(a[:, 0]) == pytest.approx(0.02, rel=0.1) and np.std(a[:, 1]) == pytest.approx(0.01, rel=0.1)
    quiet = planner(seed=1)
    quiet.make_step(0.0, on_line, 1)
    assert quiet.info["ey"] == 0.0


def test_settings_and_tracks_from_the_scenario(tmp_path):
    p = planner(track="oval", profile={"accel_factor": 0.25}, cruise_speed=1.5)
    assert p.track.name == "oval" and p.settings.profile.accel_factor == 0.25
    inline = planner(track={"segments": [[2.0, 0.0], [math.pi, 1.0], [2.0, 0.0], [math.pi, 1.0]], "half_width": 0.3})
    assert inline.track.closed and inline.track.length == pytest.approx(4 + 2 * math.pi)
    (tmp_path / "t.yaml").write_text("half_width: 0.3\nsegments: [[2.0, 0.0], [3.14159, 1.0]]\n")
    ctx = BlockContext(base_dir=tmp_path)
    assert resolve("reference", "racing")({"track": "t.yaml"}, ctx).track.name == "t"
    factory = resolve("reference", "racing")
    for bad, key, match in (({"speed": 1}, "reference.speed", "unknown setting"),
                            ({"pose_noise": [0.1]}, "reference.pose_noise", "pose_noise"),
                            ({"pose_noise": [0.1, -1]}, "reference", "pose_noise"),
                            ({"cruise_speed": 0.0}, "reference", "cruise_speed"),
                            ({"profile": {"v_max": -1}}, "reference.profile", "v_max"),
                            ({"line": "shortest"}, "reference", "line"),
                            ({"racing_line": {"margin": -0.1}}, "reference.racing_line", "margin"),
                            ({"racing_line": {"margin": 0.5}, "line": "racing"}, "reference.racing_line", "no room"),
                            ({"bound_margin": -1}, "reference", "bound_margin"),
                            ({"track": "nowhere"}, "reference.track", "track not found"),
                            ({"track": {"segments": [[1, 0]]}}, "reference.track", "half_width"),
                            ({"track": {"segments": [[1, 0]], "half_width": 1, "hw": 1}}, "reference.track.hw",
                             "unknown track key")):
        with pytest.raises(InputError, match=match) as err:
            factory(bad, BlockContext())
        assert err.value.key == key


def synthetic_trace(track: Track, offset: float, v: float = 2.0, duration: float = 25.0):
    t = np.arange(0.0, duration, STEP)
    s = v * t
    x, y, psi = track.centerline(s)
    mode = (t >= 10.0).astype(float)
    return {"time": t, "X": x - offset * np.sin(psi), "Y": y + offset * np.cos(psi), "psi": psi,
            "vx": np.full_like(t, v), "vx_ref": v - 0.1 - 0.1 * mode, "omega": np.zeros_like(t),
            "omega_ref": 0.05 * (1 - mode), "mode": mode}


def test_track_metrics_on_a_synthetic_trace():
    track = Track.load("l_shape")
    trace = synthetic_trace(track, offset=0.1)
    m = track_metrics(trace, track)
    lap = track.length / 2.0
    assert m["lap_times_s"] == pytest.approx([lap, lap]) and m["best_lap_s"] == pytest.approx(lap)
    assert m["max_abs_ey"] == pytest.approx(0.1) and m["track_violations"] == 0
    assert track_metrics(trace, track, half_width=0.1 - 1e-9)["track_violations"] == len(trace["time"])
    assert m["rmse_vx_cruise"] == pytest.approx(0.1) and m["rmse_vx_racing"] == pytest.approx(0.2)
    assert m["rmse_omega_cruise"] == pytest.approx(0.05) and m["rmse_omega_racing"] == pytest.approx(0.0)
    no_pose = dict(trace, X=np.full_like(trace["X"], np.nan))
    m = track_metrics(no_pose, track)
    assert m["lap_times_s"] == [] and math.isnan(m["max_abs_ey"]) and m["rmse_vx_racing"] == pytest.approx(0.2)


def test_steady_sideslip_matches_the_reference_plant():
    """The linear-tyre sideslip against the nonlinear steady state of the BARC equations on the 1.43 m radius."""
    from scipy.optimize import fsolve

    from testbench.plant.barc import BarcParameters, derivatives

    p = BarcParameters()
    for v in (0.5, 1.0, 1.5, 2.0):
        def rates(z, v=v):
            return derivatives(np.array([v, z[0], v * KAPPA]), np.array([z[1], z[2]]), p)

        vy = fsolve(rates, [0.0, 0.1, 1.0], xtol=1e-12)[0]
        assert steady_sideslip(v, KAPPA) == pytest.approx(math.atan(vy / v), abs=2e-3)


def test_scenario_errors_name_the_scenario_key_and_line(tmp_path, barc_fmu):
    from testbench.loop import validate

    scenario = tmp_path / "race.yaml"
    scenario.write_text("duration: 1.0\nreference:\n  type: racing\n  track: nowhere\ncontroller: {type: pi}\n")
    with pytest.raises(InputError, match="track not found") as err:
        validate(scenario)
    assert err.value.file == str(scenario) and err.value.key == "reference.track" and err.value.line == 4
    scenario.write_text("duration: 1.0\nreference: {type: racing, track: oval, k_ey: -1}\ncontroller: {type: pi}\n")
    with pytest.raises(InputError, match="k_ey must be >= 0") as err:
        validate(scenario)
    assert err.value.key == "reference" and err.value.line == 2


def test_a_racing_line_is_planned_once_per_run_context():
    """Planners built with one run context (a worker's life) for the same track and line settings share one
    planned line, and plan the same preview as a planner that planned its own; other settings plan another
    line, and another run context plans its own."""
    own = planner(line="racing")
    shared = RunContext()
    first, second = planner(line="racing", run_context=shared), planner(line="racing", run_context=shared)
    other = planner(line="racing", run_context=shared, racing_line={"margin": 0.1})
    assert second.path is first.path and other.path is not first.path and own.path is not first.path
    assert planner(line="racing", run_context=RunContext()).path is not first.path
    seen = pose(own.track, 0.4, ey=0.05)
    np.testing.assert_array_equal(second.make_step(0.0, seen, 7), own.make_step(0.0, seen, 7))
    assert other.path.offset != pytest.approx(first.path.offset)


CIRCUIT = {"file": str(Path(__file__).parents[2] / "scenarios" / "circuits" / "Norisring.csv"), "scale": 0.1}


def test_the_lateral_bounds_are_the_local_widths_less_the_margin():
    p = planner(track=CIRCUIT, bound_margin=0.07, switch_time=0.0)
    track = p.track
    for s in (3.0, 60.0, 150.0):
        p.reset(0, np.array([1.0, 0.0, 0.0]), np.zeros(2))
        p._s = p._progress = s  # the guess of the projection: the car is there
        rows = p.make_step(0.0, pose(track, s, ey=0.05), 6)
        # the rows' centre progress: s plus what the first plan's speed (the car's) drives (centre line: sigma = s)
        driven = s + STEP * np.arange(6)
        left, right = track.widths_at(driven)
        np.testing.assert_allclose(rows[:, COLUMNS.index("ey_max")], left - 0.07, atol=2e-3)
        np.testing.assert_allclose(rows[:, COLUMNS.index("ey_min")], -(right - 0.07), atol=2e-3)
        assert abs(rows[0, COLUMNS.index("ey_max")] + rows[0, COLUMNS.index("ey_min")]) > 0.01


def test_track_violations_and_border_distance_use_the_local_widths():
    p = planner(track=CIRCUIT)
    track = p.track
    s = np.linspace(0.0, 200.0, 2001)
    left, right = track.widths_at(s)
    ey = np.where(s < 100.0, left - 0.01, -(right + 0.01))  # inside on the left, then just off on the right
    x, y, psi = track.centerline(s)
    trace = {"time": s / 2.0, "X": x - ey * np.sin(psi), "Y": y + ey * np.cos(psi), "psi": psi,
             "vx": np.full_like(s, 2.0), "vx_ref": np.full_like(s, 2.0), "omega": 0 * s, "omega_ref": 0 * s}
    m = track_metrics(trace, track)
    assert m["track_violations"] == int(np.sum(s >= 100.0))  # the narrowest half width would count them all
    assert m["min_border_distance"] == pytest.approx(-0.01, abs=1e-6)
    assert np.mean(ey[s < 100.0] > track.half_width) > 0.5


def test_sector_times_split_each_lap_at_the_boundaries():
    track = Track.load("l_shape")
    v, t = 2.0, np.arange(0.0, 25.0, STEP)
    x, y, psi = track.centerline(v * t)
    trace = {"time": t, "X": x, "Y": y, "psi": psi, "vx": np.full_like(t, v), "vx_ref": np.full_like(t, v),
             "omega": 0 * t, "omega_ref": 0 * t}
    third = track.length / 3
    m = track_metrics(trace, track, sectors=[third, 2 * third])
    assert m["laps_completed"] == 2 and m["sector_times_s"] == pytest.approx([third / v] * 6, abs=1e-9)
    m = track_metrics(trace, track, sectors=[5.0])
    assert m["sector_times_s"] == pytest.approx([2.5, (track.length - 5.0) / v] * 2, abs=1e-9)
    assert planner(sectors=4).sector_boundaries == pytest.approx([track.length * k / 4 for k in (1, 2, 3)])
    with pytest.raises(InputError, match="sectors must be"):
        planner(sectors=[3.0, 2.0])
    with pytest.raises(InputError, match="inside the lap"):
        planner(sectors=[3.0, 30.0])


def test_the_planner_writes_its_track_and_the_line_it_follows():
    """`files`: track.csv with the centre line and borders, plus the racing line's points when the planner
    follows one (the first row at the line's start); a centre-line planner writes no line columns."""
    import io

    centre, racing = planner(line="centre"), planner(line="racing")
    for p in (centre, racing):
        table = np.loadtxt(io.StringIO(p.files(None)["track.csv"]), delimiter=",", skiprows=1)
        left, _ = p.track.borders()
        assert table.shape[0] == len(left)
        x, y, _ = p.track.centerline(0.0)
        np.testing.assert_allclose(table[0, :2], [x, y], atol=1e-5)
    header = racing.files(None)["track.csv"].splitlines()[0].split(",")
    assert header[-2:] == ["X_line", "Y_line"] and "X_line" not in centre.files(None)["track.csv"].splitlines()[0]
    table = np.loadtxt(io.StringIO(racing.files(None)["track.csv"]), delimiter=",", skiprows=1)
    line_x, line_y = racing.path.points()
    np.testing.assert_allclose(table[0, -2:], [line_x[0], line_y[0]], atol=1e-5)


def test_line_min_time_follows_the_min_time_line_of_its_profile():
    """`line: min-time` plans `plan_min_time_line` with the scenario's profile and the steering cap: on a
    grip-limited profile its lap is faster than the racing line's."""
    from testbench.reference.line import RacingLine

    profile = {"friction": "ellipse", "a_lat_max": 3.0}
    fast, racing = planner(line="min-time", profile=profile), planner(line="racing", profile=profile)
    assert isinstance(fast.path, RacingLine)
    assert fast.profile.lap_time < racing.profile.lap_time - 0.1
    with pytest.raises(InputError, match=r"\[reference\]: .*line must be one of .*'min-time'"):
        planner(line="fastest")


def test_the_profile_takes_the_scenario_vehicles_envelope_unless_it_sets_its_own(tmp_path):
    """`vehicle: {accel: [-2, 6], speed: [0.1, 2.0], yaw_rate: 1.5}`: the profile's drive and brake limits are
    6 - mu g and 2 + mu g, its top speed 2.0 and yaw-rate bound 1.5 (the scenario's own profile keys win); the
    default vehicle gives BARC's constants."""
    from testbench.reference.profile import BRAKE_LIMIT, DRIVE_LIMIT
    from testbench.vehicle import Vehicle

    mu_g = 4.0 - DRIVE_LIMIT
    car = Vehicle(accel=(-2.0, 6.0), speed=(0.1, 2.0), yaw_rate=1.5)
    fast = resolve("reference", "racing")({"type": "racing"}, BlockContext(seed=0, vehicle=car))
    vp = fast.settings.profile
    assert (vp.drive_limit, vp.brake_limit) == pytest.approx((6.0 - mu_g, 2.0 + mu_g))
    assert (vp.v_max, vp.omega_max) == (2.0, 1.5)
    assert fast.profile.v.max() == pytest.approx(0.95 * 2.0)
    own = resolve("reference", "racing")({"type": "racing", "profile": {"v_max": 1.0}},
                                         BlockContext(seed=0, vehicle=car)).settings.profile
    assert own.v_max == 1.0 and own.omega_max == 1.5
    default = planner().settings.profile
    assert (default.drive_limit, default.brake_limit) == (DRIVE_LIMIT, BRAKE_LIMIT)
    with pytest.raises(InputError, match=r"\[vehicle.accel\]: the vehicle's largest acceleration 0.5"):
        resolve("reference", "racing")({"type": "racing"},
                                       BlockContext(seed=0, vehicle=Vehicle(accel=(-1.0, 0.5))))
