"""The racing planner: the reference source `racing` that drives the car around a track (docs/model.md).

At every step it projects the pose it sees (the true pose plus optional noise) onto the track, with the previous
progress as the guess, and returns the preview rows [vx_ref, omega_ref, ...] for t_k, t_k + h, ... along the path
it follows (`line`: the centre line, or a racing line planned inside the track, `testbench.reference.line`; the
lateral and heading errors below are to that path, the progress its arc length):

- speed: the cruise speed (limited by the racing profile) before `switch_time`, then a blend over `switch_ramp`
  seconds into the racing velocity profile; the rows are rate limited in time by what the car can do (the
  profile's `drive_limit` and `brake_limit`: the scenario vehicle's acceleration bounds, BARC's [-1, 4] m/s^2,
  minus and plus mu*g), starting from the previous step's reference (the first from the car's speed at t = 0).
  The profile's top speed and yaw-rate bound are the vehicle's too unless the scenario sets them
  (`profile.envelope`). The profile itself uses a fraction of these limits, so along it the rate limit
  never binds: it shapes only the start, the switch and changes of the cruise speed;
- progress along the preview: s_i = s + h * sum of the reference speeds (those of the previous step's plan);
- yaw rate: the path-following law of `testbench.reference.following` (shared with the `path` and
  `iso3888-2` references) on the track: omega_ref_i = kappa(s_i) v_i - v_i (k_ey e_y + k_epsi sin(e_psi +
  beta)), kappa averaged over the distance driven in `smoothing_time`, clipped to |omega| <= 1.96 rad/s (the
  steady-state sideslip beta is up to 0.08 rad at 1 m/s in the 1.43 m corners: without it the car settles
  k_epsi / k_ey * beta = 0.16 m inside every corner);
- the lateral columns (`COLUMNS`) for a controller that bounds the lateral error: the errors to the centre line
  now, the centre-line curvature at each row's predicted progress and the bounds there: the track's widths right
  and left less bound_margin (`Track.widths_at`).
"""
from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from testbench.blocks import BlockContext, settings_from
from testbench.errors import InputError, SimulationError
from testbench.reference.following import (SLIP_TERMS, FollowingSettings, context_slip_terms, follow,  # noqa: F401
                                          law_vector, steady_sideslip)
from testbench.reference.laps import track_metrics
from testbench.reference.line import (CentreLine, Path, RacingLine, RacingLineSettings, load_line,
                                     plan_min_time_line, plan_racing_line)
from testbench.reference.preview import path_tables, profile_table, racing_rows, track_tables, width_tables
from testbench.reference.profile import VelocityProfile, envelope
from testbench.reference.track import PROJECT_WINDOW, Track, search_window
from testbench.reference.trackfile import track_csv
from testbench.plant.barc import BarcParameters
from testbench.vehicle import Vehicle

_CAR = BarcParameters()
_NOISE_BLOCK = 256
"""Steps of pose noise drawn at once."""
LINES = ("centre", "racing", "min-time")
COLUMNS = ("vx_ref", "omega_ref", "ey", "epsi", "kappa", "ey_min", "ey_max")
"""The columns of the planner's rows (`testbench.blocks.REFERENCE_COLUMNS`)."""


@dataclass
class RacingSettings(FollowingSettings):
    """Settings of the `racing` reference source (`reference: {type: racing, ...}` in a scenario); the
    path-following gains `k_ey`, `k_epsi`, `smoothing_time`, `sideslip` are `FollowingSettings`'."""

    track: str | Mapping[str, Any] = "l_shape"
    """A shipped track name (`l_shape`, `oval`), a YAML track file or a centre-line file (`.csv`, relative to the
    scenario), inline `{segments: [[length, curvature], ...], half_width: m}`, or `{file: X.csv, scale: ...}`
    (`FILE_KEYS`, `testbench.reference.circuit`)."""
    cruise_speed: float = 1.0
    """Speed of the moderate driving before `switch_time` [m/s] (never above the racing profile)."""
    switch_time: float = 85.0
    """Time at which racing mode starts [s] (the paper switches after about 85 s)."""
    switch_ramp: float = 2.0
    """Duration of the blend from cruising into the racing profile [s]."""
    profile: VelocityProfile | Mapping[str, Any] = field(default_factory=VelocityProfile)
    """Racing velocity profile settings (see `VelocityProfile`)."""
    line: str | Mapping[str, Any] = "centre"
    """The path to follow: `centre` (the centre line), `racing` (a racing line planned inside the track,
    `racing_line`), `min-time` (the fastest of the racing line and lines weighted by the profile,
    `line.plan_min_time_line`) or `{file: line.csv}` (a racing line from a file, `line.load_line`, checked to keep
    `racing_line.margin` from the borders); the velocity profile is computed along it."""
    racing_line: RacingLineSettings | Mapping[str, Any] = field(default_factory=RacingLineSettings)
    """Settings of the racing line (see `RacingLineSettings`)."""
    bound_margin: float = 0.05
    """The controller's lateral bound (the `ey_min`, `ey_max` columns): -(width right - bound_margin) <= e_y <=
    width left - bound_margin [m], the widths at each row's progress."""
    pose_noise: tuple[float, float] = (0.0, 0.0)
    """Std of the noise on the pose the planner sees: [X and Y in m, psi in rad] (paper: none)."""
    sectors: int | list[float] = 1
    """Sectors of a lap for `sector_times_s`: a number of equal parts of the centre line, or the progress values
    [m] of the boundaries after the start line (ascending, inside the lap)."""
    start_s: float = 0.0
    """Progress of the car at t = 0 [m]: the first projection's guess and where lap counting starts. The plant's
    initial pose must be there (`Track.centerline(start_s)`; the default 0 is the plant's default pose)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.profile, Mapping):
            self.profile = settings_from(VelocityProfile, self.profile, "reference.profile")
        if isinstance(self.racing_line, Mapping):
            self.racing_line = settings_from(RacingLineSettings, self.racing_line, "reference.racing_line")
        if isinstance(self.line, Mapping):
            if set(self.line) != {"file"} or not isinstance(self.line["file"], str):
                raise ValueError(f"a line from a file is {{file: path}}, got {dict(self.line)!r}")
        elif self.line not in LINES:
            raise ValueError(f"line must be one of {LINES} or {{file: path}}, got {self.line!r}")
        if not self.bound_margin >= 0:
            raise ValueError(f"bound_margin must be >= 0, got {self.bound_margin!r}")
        noise = tuple(float(v) for v in self.pose_noise)
        if len(noise) != 2 or min(noise) < 0:
            raise ValueError(f"pose_noise must be [std of X and Y, std of psi] >= 0, got {self.pose_noise!r}")
        self.pose_noise = noise
        if not self.cruise_speed > 0:
            raise ValueError(f"cruise_speed must be > 0 m/s, got {self.cruise_speed!r}")
        if isinstance(self.sectors, bool) or not (
                (isinstance(self.sectors, int) and self.sectors >= 1)
                or (isinstance(self.sectors, list) and all(isinstance(b, (int, float)) and not isinstance(b, bool)
                                                           for b in self.sectors)
                    and all(b > 0 for b in self.sectors[:1]) and all(np.diff(self.sectors) > 0))):
            raise ValueError(f"sectors must be a number >= 1 or ascending positive progress values [m], got "
                             f"{self.sectors!r}")
        if not self.switch_ramp >= 0:
            raise ValueError(f"switch_ramp must be >= 0, got {self.switch_ramp!r}")


def _planned_line(track: Track, settings: RacingLineSettings, kappa_max: float,
                  cached: Callable[[Any, Callable[[], RacingLine]], RacingLine] | None,
                  min_time: tuple[VelocityProfile, float] | None = None) -> RacingLine:
    """`plan_racing_line` (or with `min_time`, the profile and the steering cap: `plan_min_time_line`), through
    `cached` (a run context's, `BlockContext.cached`) for the same track and settings: a suite builds a run's
    loop to validate it and again to run it, a sweep once per run; the line is not changed by its users."""
    def plan() -> RacingLine:
        if min_time is None:
            return plan_racing_line(track, settings, kappa_max)
        return plan_min_time_line(track, settings, min_time[0], kappa_max, min_time[1])

    if cached is None:
        return plan()
    widths = () if track.widths is None else tuple(a.tobytes() for a in track.widths)
    kind = () if min_time is None else (
        "min-time", json.dumps(dataclasses.asdict(min_time[0]), sort_keys=True, default=repr), min_time[1])
    key = ("racing line", track.lengths.tobytes(), track.curvatures.tobytes(), track.half_width, widths,
           json.dumps(dataclasses.asdict(settings), sort_keys=True, default=repr), kappa_max, *kind)
    return cached(key, plan)


class RacingPlanner:
    """The `racing` reference source; `track`, `path` and `profile` (along the path) are public for metrics and
    plots."""

    columns = COLUMNS
    modes = ("cruise", "racing")
    """Names of the values of its `mode` column (criteria windows may name them)."""

    def __init__(self, settings: RacingSettings, track: Track, step: float,
                 rng: Callable[[], np.random.Generator], imported: RacingLine | None = None,
                 cached: Callable[[Any, Callable[[], RacingLine]], RacingLine] | None = None,
                 vehicle: Vehicle | None = None, slip_terms: tuple[float, float, float] = SLIP_TERMS):
        """`imported`: the line of `settings.line: {file: ...}`, loaded (`line.load_line`); `cached`: a run
        context's cache (`BlockContext.cached`) for the planned line; `vehicle`: its steering bound limits the
        line's curvature, its yaw-rate bound the references (default BARC's)."""
        vehicle = vehicle or Vehicle()
        self.settings = settings
        self.track = track
        vp: VelocityProfile = settings.profile  # type: ignore[assignment]
        self.path: Path | CentreLine
        if settings.line in ("racing", "min-time") or imported is not None:
            line_settings: RacingLineSettings = settings.racing_line  # type: ignore[assignment]
            # the curvature at which the whole lap can be driven at the top speed, and that the steering allows
            kappa_steer = line_settings.steer_margin * vehicle.steer / (_CAR.lf + _CAR.lr)
            kappa_max = min(vp.yaw_margin * vp.omega_max / (vp.speed_margin * vp.v_max), kappa_steer)
            min_time = (vp, kappa_steer) if settings.line == "min-time" else None
            line = imported or _planned_line(track, line_settings, kappa_max, cached, min_time)
            self.path, self.profile = line, vp.build_on(line.sigma, np.abs(line.curvature), closed=True)
        else:
            self.path, self.profile = CentreLine(track), vp.build(track)
        tables = (profile_table(self.profile), *path_tables(self.path), track_tables(track)[1], *width_tables(track))
        self._tables = [array for table in tables for array in table]
        self._law = law_vector(settings, vehicle, slip_terms)
        self._cfg_row = np.array([step, settings.switch_time, max(settings.switch_ramp, 1e-12), settings.cruise_speed,
                                  settings.smoothing_time, vp.drive_limit * step, vp.brake_limit * step, settings.bound_margin, 0.0,
                                  0.0])
        self.step = step
        widest = track.half_width if track.widths is None else float(np.max(track.widths[1:]))
        self._reach = max(PROJECT_WINDOW, widest)
        """Largest |e_y| of a projection near the last progress that is believed (farther: off the track, or lost)."""
        self._new_rng = rng
        self.info: dict[str, float] = {}

    def reset(self, seed: int, x0: np.ndarray, u0: np.ndarray) -> None:
        self._rng = self._new_rng()
        self._noise: list[float] = []
        self._s = self.settings.start_s
        self._progress = self.settings.start_s
        self._v = float(x0[0])
        self._plan = np.array([self._v])
        self.info = {"s": math.nan, "ey": math.nan, "epsi": math.nan, "lap": 0.0, "mode": 0.0}

    def _pose_noise(self) -> list[float]:
        """This step's 3 standard normal draws: the generator's stream in order, drawn 3 * _NOISE_BLOCK at a time
        (the same numbers as one call per step, at a fraction of the cost)."""
        if not self._noise:
            self._noise = self._rng.standard_normal(3 * _NOISE_BLOCK).tolist()[::-1]
        noise = self._noise
        return [noise.pop(), noise.pop(), noise.pop()]

    def make_step(self, t: float, plant: Mapping[str, float], n: int) -> np.ndarray:
        cfg, track = self.settings, self.track
        X, Y, psi = plant["X"], plant["Y"], plant["psi"]
        if not (math.isfinite(X) and math.isfinite(Y) and math.isfinite(psi)):
            raise SimulationError("the racing planner needs the plant's pose X, Y, psi (this plant gives "
                                  f"X={X}, Y={Y}, psi={psi})")
        sd_xy, sd_psi = cfg.pose_noise
        noise = self._pose_noise()  # drawn every step: the draws never depend on the settings
        seen = (float(X) + sd_xy * noise[0], float(Y) + sd_xy * noise[1], float(psi) + sd_psi * noise[2])
        s, ey, epsi = track.project(*seen, s_guess=self._s, window=search_window(abs(plant.get("vx", 0.0)) * self.step))
        if abs(ey) > self._reach:  # not near the guess (e.g. a start away from start_s): search everywhere
            s, ey, epsi = track.project(*seen)
        if track.closed:
            half = 0.5 * track.length
            self._progress += (s - self._s + half) % track.length - half
        else:
            self._progress = s
        self._s = s
        offset, theta, sigma = self.path.frame(s)
        # the preview rows (compiled, `preview.racing_rows`): progress sigma_i along the path at the previous plan's
        # speeds (shifted by one step, last one held), the racing blend, the rate limit in time and the path's
        # curvature there; then the path-following law along the preview, on the errors to the path; the lateral
        # columns with the centre line's curvature
        cfg_row = self._cfg_row
        cfg_row[8], cfg_row[9] = ey, epsi
        out = np.empty((n, len(COLUMNS)))
        racing_rows(self._plan, t, sigma, ey - offset, epsi - theta, cfg_row, *self._tables, self._law,  # type: ignore[call-arg]
                    out)  # (the tables fill the kernel's positional arguments: mypy cannot count a list)
        self._plan = out[:, 0].copy()
        self._v = float(out[0, 0])
        lap = max(0.0, math.floor(self._progress / track.length)) if track.closed else 0.0
        self.info = {"s": s, "ey": ey, "epsi": epsi, "lap": lap, "mode": float(t >= cfg.switch_time)}
        return out

    def files(self, trace: Any) -> dict[str, str]:
        """`track.csv`: the track, and the racing line when the planner follows one."""
        return {"track.csv": track_csv(self.track, self.path if isinstance(self.path, RacingLine) else None)}

    def metrics(self, trace: Any, evaluate_from: float = 0.0) -> dict[str, Any]:
        """`track_metrics` of a run of this planner (true pose, its track and start)."""
        return track_metrics(trace, self.track, start_s=self.settings.start_s, evaluate_from=evaluate_from,
                             sectors=self.sector_boundaries)

    @property
    def sector_boundaries(self) -> list[float]:
        """Progress of the sector boundaries after the start line [m] (`RacingSettings.sectors`)."""
        sectors, length = self.settings.sectors, self.track.length
        if isinstance(sectors, int):
            return [length * k / sectors for k in range(1, sectors)]
        return [float(b) for b in sectors]


FILE_KEYS = ("file", "scale", "closed", "smoothing", "step", "name")
"""Keys of a centre-line file track (`track: {file: Monza.csv, scale: 0.1}`)."""


def load_track(spec: Any, context: BlockContext, where: str = "reference.track") -> Track:
    """The track of a scenario: a shipped name, a YAML segment file or a centre-line file (`.csv`; relative to the
    scenario file that names it), an inline mapping of segments, or `{file: ..., scale: ...}` (`FILE_KEYS`)."""
    try:
        if isinstance(spec, Mapping) and "file" in spec:
            return _file_track(spec, context, where)
        if isinstance(spec, Mapping):
            return Track.from_mapping(spec, where=where)
        if isinstance(spec, str) and spec.lower().endswith(".csv"):
            return _file_track({"file": spec}, context, where, key=where)
        if isinstance(spec, str):
            path = Track.find(spec, context.folder(where))  # a shipped name, else relative to the scenario's folder
            return Track.load(context.read_file(path.resolve(), key=where))
    except InputError as exc:
        # the runner reports errors at a key of the scenario: keep the track file's location in the message
        in_file = exc.file and exc.file != "<mapping>"
        raise InputError(str(exc) if in_file else exc.message, key=where if in_file else exc.key or where) from None
    raise InputError(f"track must be a name, a file or a mapping of segments, got {spec!r}", key=where)


def _file_track(spec: Mapping[str, Any], context: BlockContext, where: str, key: str | None = None) -> Track:
    """A centre-line file track (`testbench.reference.circuit`) from its mapping."""
    from testbench.reference.circuit import centreline_track

    unknown = sorted(set(spec) - set(FILE_KEYS))
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r} of a centre-line track; allowed: {', '.join(FILE_KEYS)}",
                         key=f"{where}.{unknown[0]}")
    path = context.read_file(str(spec["file"]), key=key or f"{where}.file")
    if not path.is_file():
        raise InputError(f"track file not found: {path}", key=f"{where}.file")
    options: dict[str, Any] = {}
    for name, kind in (("scale", float), ("smoothing", float), ("step", float), ("closed", bool), ("name", str)):
        if spec.get(name) is None:
            continue
        value = spec[name]
        if kind is float and (isinstance(value, bool) or not isinstance(value, (int, float))
                              or not (math.isfinite(value) and (value > 0 or name == "smoothing" and value == 0))):
            raise InputError(f"{name} must be a positive number, got {value!r}", key=f"{where}.{name}")
        if kind is bool and not isinstance(value, bool):
            raise InputError(f"closed must be true or false, got {value!r}", key=f"{where}.closed")
        options[name] = kind(value)
    return centreline_track(path, **options)


def racing_reference(settings: Mapping[str, Any], context: BlockContext) -> RacingPlanner:
    """`reference: {type: racing, track: l_shape, cruise_speed: 1.0, switch_time: 85, ...}`."""
    profile = settings.get("profile", {})
    if isinstance(profile, Mapping):  # the limits the scenario does not set are its vehicle's
        limits = envelope(context.vehicle)
        if not limits["drive_limit"] > 0 and "drive_limit" not in profile:
            raise InputError(f"the vehicle's largest acceleration {context.vehicle.accel[1]:g} m/s^2 does not "
                             f"overcome the rolling resistance mu*g = {_CAR.mu * _CAR.g:.3g} m/s^2: the racing "
                             "profile needs a positive drive limit (set reference.profile.drive_limit)",
                             key="vehicle.accel")
        settings = {**settings, "profile": {**limits, **profile}}
    cfg = settings_from(RacingSettings, settings, "reference")
    track = load_track(cfg.track, context)
    if isinstance(cfg.sectors, list) and cfg.sectors and cfg.sectors[-1] >= track.length:
        raise InputError(f"sector boundaries must lie inside the lap (0 .. {track.length:.2f} m), got "
                         f"{cfg.sectors[-1]!r}", key="reference.sectors")
    imported = None
    if isinstance(cfg.line, Mapping):
        path = context.read_file(cfg.line["file"], key="reference.line.file")
        if not path.is_file():
            raise InputError(f"line file not found: {path}", key="reference.line.file")
        try:
            imported = load_line(path, track, cfg.racing_line.margin)
        except ValueError as exc:
            raise InputError(str(exc), key="reference.line") from None
    if not cfg.cruise_speed >= context.vehicle.speed[0]:
        raise InputError(f"cruise_speed must be at least the vehicle's lowest speed {context.vehicle.speed[0]:g} "
                         f"m/s, got {cfg.cruise_speed!r}", key="reference.cruise_speed")
    try:
        return RacingPlanner(cfg, track, context.step, lambda: context.rng("planner"), imported, context.cached,
                             context.vehicle, context_slip_terms(context))
    except (ValueError, RuntimeError) as exc:  # no racing line on this track with these settings
        raise InputError(str(exc), key="reference.racing_line") from None
