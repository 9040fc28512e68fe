"""Sweeps: one scenario -> its runs (grid x points x seeds), each a scenario with its own name and seed."""
from __future__ import annotations

import copy
import itertools
import json
import zlib
from typing import Any

import numpy as np

from testbench.errors import InputError
from testbench.scenario.load import Scenario, build
from testbench.yamlio import locate


def expand(sc: Scenario) -> list[Scenario]:
    """The runs of a scenario: itself, or one per sweep point (grid x points x seeds), each with its own seed.

    Run i of a sweep is named `<name>--<p:03d>` for point p (`<name>--<p:03d>-<r:03d>` for repetition r when
    `seeds` > 1, so adding seeds never renames a run); its seed is derived from the scenario seed, the values the point
    sets and the repetition number (so adding seeds or points never changes the draws of an existing point), and
    `sweep_point` records what it set.
    """
    sweep = sc.data.get("sweep")
    if not sweep:
        return [sc]
    grid = sweep.get("grid", {})
    combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())] if grid else [{}]
    points = [{**c, **p} for c in combos for p in sweep.get("points", [{}])]
    reps = int(sweep.get("seeds", 1))
    base = {k: v for k, v in sc.data.items() if k != "sweep"}
    runs = []
    for i, ((p, point), rep) in enumerate(itertools.product(enumerate(points), range(reps))):
        data = copy.deepcopy(base)
        origins = dict(sc.origins)
        for key, value in point.items():
            path = tuple(key.split("."))
            _set(data, path, value)
            where = ("sweep", "grid", key) if key in grid else ("sweep", "points")
            origins[path] = locate(sc.origins, where)  # type: ignore[assignment]
        key_of_point = zlib.crc32(json.dumps(point, sort_keys=True).encode())
        data["seed"] = int(np.random.SeedSequence([sc.seed, key_of_point, rep]).generate_state(1)[0])
        name = f"{sc.name}--{p:03d}" + (f"-{rep:03d}" if reps > 1 else "")
        run = build({**data, "name": name}, origins, sc.source, sc.name)
        object.__setattr__(run, "sweep_point", {"base": sc.name, "index": i, "point": point, "repetition": rep})
        runs.append(run)
    return runs


def _set(data: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    node = data
    for part in path[:-1]:
        child = node.get(part)
        if isinstance(child, str) and part == "noise":
            child = {"preset": child}  # `noise: paper` with a swept `noise.scale`
        if child is None:
            child = {}
        if not isinstance(child, dict):
            raise InputError(f"sweep key {'.'.join(path)!r}: {part!r} is not a mapping", key="sweep")
        node[part] = child
        node = child
    node[path[-1]] = value
