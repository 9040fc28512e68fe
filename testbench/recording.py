"""Synthetic recordings: drive a plant FMU (default the hi-fi BARC, `BARC_HiFi`) and write what a car's logger
would have: one CSV file per topic with ROS-style stamps (`t_s`, `t_ns`), each at its own rate with jitter.

- `cmd.csv` (`steer` rad, `accel` m/s^2): the driver's commands at the control rate; the plant gets each
  command at its stamp and holds it to the next.
- `imu.csv` (`yaw_rate` in deg/s, as gyros report it), `odom.csv` (`v_long` m/s from the wheel encoders):
  sampled from the plant at their own stamps, with Gaussian noise. No `vy` (a car does not measure it).
- `truth/runK.csv` (`vx, vy, omega` at the command stamps, noise-free): for checking what is learned from the
  topics; outside the recording's folder, so it is never read as one of its topics.

The drive: random speed targets reached by a P-law with an acceleration dither, random steering targets (scaled
to a yaw-rate limit at the measured speed, rate-limited), a stop with a standstill in the middle, and a
reversing stretch after it. The plant FMU does not reverse, so that stretch is a slow forward drive logged with
the signs of the speed, yaw rate and acceleration turned: it is outside the vehicle envelope and is dropped
when the log is read, as a real reversing part would be. Every draw comes from the seed.

`python -m testbench.recording OUT_DIR [--count N] [--duration S] [--seed K] [--fmu F] [--gzip]` writes
OUT_DIR/run1 ... runN and OUT_DIR/truth/ (the shipped `scenarios/logs/` come from `--gzip` with the defaults).
"""
from __future__ import annotations

import argparse
import gzip
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from testbench.atomic import write_text
from testbench.envelope import STEP
from testbench.vehicle import BARC

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Topic:
    """A logged topic: its rate [Hz], the std of its stamps' jitter [s] and of its value's noise."""

    rate: float
    jitter: float
    noise: float = 0.0


CMD = Topic(1.0 / STEP, 0.002)
IMU = Topic(50.0, 0.001, 0.3)       # deg/s
ODOM = Topic(25.0, 0.002, 0.01)     # m/s
STEER_RATE = 0.8
"""The driver's largest steering rate [rad/s]."""
JERK = 4.0
"""The driver's largest rate of change of the acceleration command [m/s^3]."""


def _stamps(topic: Topic, duration: float, rng: np.random.Generator, start: float) -> np.ndarray:
    """Nominal periodic stamps plus jitter (kept increasing)."""
    n = int(duration * topic.rate)
    t = start + np.arange(n) / topic.rate + rng.normal(0.0, topic.jitter, n)
    return np.maximum.accumulate(t)


def drive(duration: float, rng: np.random.Generator, fmu: str = "BARC_HiFi",
          parameters: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """Drive the plant for `duration` s; returns the topics' stamps and values and the truth at the commands."""
    from testbench.plant.build import builtin_mapping, is_builtin, plant_fmu
    from testbench.plant.fmuplant import FMUPlant

    mapping = builtin_mapping(fmu) if is_builtin(fmu) else {}
    t_cmd = _stamps(CMD, duration, rng, 0.0)
    t_imu = _stamps(IMU, duration - 0.1, rng, 0.013)
    t_odom = _stamps(ODOM, duration - 0.1, rng, 0.021)
    events = sorted({*t_cmd.tolist(), *t_imu.tolist(), *t_odom.tolist()})
    wheelbase, friction = 0.25, 0.1 * 9.81
    stop_at, stand, reverse = 0.45 * duration, 2.0, 3.0
    (d_lo, a_lo), (d_hi, a_hi) = BARC.u_min.tolist(), BARC.u_max.tolist()
    out: dict[str, list[tuple[float, ...]]] = {k: [] for k in ("cmd", "imu", "odom", "truth")}
    plant = FMUPlant(plant_fmu(fmu), mapping=mapping, parameters=parameters, initial={"vx": 0.0})
    try:
        delta = accel = 0.0
        v_goal, v_ref, steer_goal, dither, dither_goal = 1.0, 0.0, 0.0, 0.0, 0.0
        next_speed = next_steer = 0.0
        stopped_since = None
        imu_i = odom_i = cmd_i = 0
        vx_meas = vx_seen = 0.0
        t_prev = 0.0
        for t in events:
            if t > t_prev:
                plant.do_step(t_prev, t - t_prev, np.array([delta, accel]))
                t_prev = t
            y = plant.outputs()
            backwards = stopped_since is not None and stopped_since + stand <= t < stopped_since + stand + reverse
            sign = -1.0 if backwards else 1.0
            if imu_i < len(t_imu) and t == t_imu[imu_i]:
                out["imu"].append((t, sign * y["omega"] / DEG + rng.normal(0.0, IMU.noise)))
                imu_i += 1
            if odom_i < len(t_odom) and t == t_odom[odom_i]:
                vx_meas = y["vx"] + rng.normal(0.0, ODOM.noise)
                vx_seen += 0.3 * (vx_meas - vx_seen)  # the driver's (filtered) speed
                out["odom"].append((t, sign * vx_meas))
                odom_i += 1
            if cmd_i < len(t_cmd) and t == t_cmd[cmd_i]:
                cmd_i += 1
                if t >= next_speed:
                    v_goal, next_speed = rng.uniform(0.3, 2.3), t + rng.uniform(1.0, 4.0)
                if t >= next_steer:
                    steer_goal, next_steer = rng.uniform(-1.0, 1.0), t + rng.uniform(0.1, 1.0)
                    dither_goal = rng.uniform(-1.5, 1.5)
                goal = v_goal
                if t >= stop_at and (stopped_since is None or t < stopped_since + stand):
                    goal = 0.0
                    if stopped_since is None and y["vx"] < 0.01:
                        stopped_since = t
                elif backwards:
                    goal = 0.3
                v_ref += STEP / 0.5 * (goal - v_ref)
                limit = min(d_hi, 1.8 * wheelbase / max(vx_seen, 0.3))
                delta += float(np.clip(0.15 * (steer_goal * limit - delta), -STEER_RATE * STEP, STEER_RATE * STEP))
                dither += 0.1 * (dither_goal - dither)
                delta = float(np.clip(delta, d_lo, d_hi))
                stopping = goal == 0.0
                a_goal = -1.0 if stopping and vx_seen > 0.05 else 0.0 if stopping else \
                    friction + 2.0 * (v_ref - vx_seen) + dither
                accel += float(np.clip(np.clip(a_goal, a_lo, a_hi) - accel, -JERK * STEP, JERK * STEP))
                out["cmd"].append((t, delta, sign * accel))
                out["truth"].append((t, y["vx"], y["vy"], y["omega"]))
    finally:
        plant.close()
    return {k: np.array(v) for k, v in out.items()}


def _csv(header: str, rows: np.ndarray, formats: tuple[str, ...], epoch: int) -> str:
    """Rows (time, values...) as `t_s,t_ns,...` with the stamp split as ROS writes it."""
    lines = [header]
    for row in rows:
        ns = round((row[0] % 1.0) * 1e9)
        sec = epoch + int(row[0] // 1.0)
        if ns >= 1_000_000_000:
            sec, ns = sec + 1, ns - 1_000_000_000
        lines.append(f"{sec},{ns}," + ",".join(f % v for f, v in zip(formats, row[1:])))
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str, compress: bool) -> None:
    """A topic file, gzip-compressed (`.csv.gz`, reproducible: no time stamp in the gzip header) or plain."""
    if compress:
        path = path.with_name(path.name + ".gz")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(gzip.compress(text.encode(), compresslevel=9, mtime=0))
    else:
        write_text(path, text)


def write_recording(folder: Path, duration: float, seed: int, fmu: str = "BARC_HiFi",
                    parameters: dict[str, float] | None = None, epoch: int = 1_700_000_000,
                    truth: Path | None = None, compress: bool = False) -> None:
    """One recording's topic files into `folder`, its truth into `truth` (default: `folder/truth.csv`)."""
    rng = np.random.default_rng(seed)
    data = drive(duration, rng, fmu, parameters)
    epoch += 100 * seed  # each recording at its own wall-clock time
    _write(folder / "cmd.csv", _csv("t_s,t_ns,steer,accel", data["cmd"], ("%.5f", "%.4f"), epoch), compress)
    _write(folder / "imu.csv", _csv("t_s,t_ns,yaw_rate", data["imu"], ("%.3f",), epoch), compress)
    _write(folder / "odom.csv", _csv("t_s,t_ns,v_long", data["odom"], ("%.4f",), epoch), compress)
    _write(truth or folder / "truth.csv", _csv("t_s,t_ns,vx,vy,omega", data["truth"], ("%.5f",) * 3, epoch),
           compress)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m testbench.recording", description=__doc__.splitlines()[0])
    p.add_argument("out", help="folder for run1 ... runN")
    p.add_argument("--count", type=int, default=6)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=1, help="recording k uses seed + k")
    p.add_argument("--fmu", default="BARC_HiFi", help="the plant FMU (a builtin name or a file)")
    p.add_argument("--gzip", action="store_true", help="write .csv.gz files")
    args = p.parse_args(argv)
    out = Path(args.out)
    for k in range(args.count):
        write_recording(out / f"run{k + 1}", args.duration, args.seed + k, args.fmu,
                        truth=out / "truth" / f"run{k + 1}.csv", compress=args.gzip)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
