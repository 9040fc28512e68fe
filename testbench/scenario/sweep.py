"""Sweeps: one scenario -> its runs (grid x points x seeds), each a scenario with its own name, seed and label."""
from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import zlib
from typing import Any, Mapping

import numpy as np

from testbench.errors import InputError
from testbench.scenario.load import Scenario, _key_path, build
from testbench.yamlio import format_path, locate

SHORT_PREFIXES = ("plant.parameters.",)
"""Prefixes a run's label leaves out (`plant.parameters.mu=0.05` reads as `mu=0.05`)."""


def expand(sc: Scenario) -> list[Scenario]:
    """The runs of a scenario: itself, or one per sweep point (grid x points x seeds), each with its own seed.

    Point p, repetition r runs as `<name>--<p:03d>` for r = 0 and `<name>--<p:03d>-<r:03d>` for r >= 1, so
    adding seeds never renames a run; its seed is derived from the scenario seed, the values the point sets and
    r (so adding seeds or points never changes the draws of an existing point), and `sweep_point` records what
    it set and its label (`mu=0.05 noise.scale=100 seed=1`). A value that makes the scenario invalid is an
    input error naming the sweep key and the line of the value.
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
    for p, point in enumerate(points):
        data = copy.deepcopy(base)
        origins = dict(sc.origins)
        for key, value in point.items():
            path = tuple(key.split("."))
            try:
                _set(data, path, value)
            except InputError as exc:
                raise sweep_error(sc, point, exc) from None
            origins[path] = locate(sc.origins, where_set(sc, point, key))  # type: ignore[assignment]
        key_of_point = zlib.crc32(json.dumps(point, sort_keys=True).encode())
        checked: Scenario | None = None
        for rep in range(reps):
            seed = int(np.random.SeedSequence([sc.seed, key_of_point, rep]).generate_state(1)[0])
            name = f"{sc.name}--{p:03d}" + (f"-{rep:03d}" if rep else "")
            run_data = {**data, "seed": seed, "name": name}
            if checked is None or len(name) != len(checked.name):
                try:  # the point's first run (and each new name length) through the whole schema
                    run = checked = build(run_data, origins, sc.source, sc.name)
                except InputError as exc:
                    raise sweep_error(sc, point, exc) from None
            else:  # a repetition differs from the checked run only in its seed and name (same length)
                run = dataclasses.replace(checked, name=name, seed=seed, data=run_data)
            object.__setattr__(run, "sweep_point", {"base": sc.name, "index": p * reps + rep, "point": point,
                                                    "repetition": rep,
                                                    "label": label(point, rep if reps > 1 else None)})
            runs.append(run)
    return runs


def label(point: Mapping[str, Any], repetition: int | None = None) -> str:
    """The values a sweep run sets, for people: `mu=0.05 noise.scale=100 seed=1` (seed: the repetition)."""
    parts = [f"{_short(k)}={_text(v)}" for k, v in point.items()]
    if repetition is not None:
        parts.append(f"seed={repetition}")
    return " ".join(parts)


def _short(key: str) -> str:
    for prefix in SHORT_PREFIXES:
        if key.startswith(prefix):
            return key[len(prefix):]
    return key


def _text(value: Any) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


def where_set(sc: Scenario, point: Mapping[str, Any], key: str) -> tuple[Any, ...]:
    """The key path in the scenario file that set a point's value of `key` (a grid key's list item, or the
    point of `points` that set it)."""
    sweep = sc.data.get("sweep", {})
    grid = sweep.get("grid", {})
    for j, entry in enumerate(sweep.get("points", [])):  # a point's own values win over the grid's
        if key in entry and entry[key] == point[key]:
            return ("sweep", "points", j, key)
    if key in grid:
        for j, value in enumerate(grid[key]):
            if value == point[key] and type(value) is type(point[key]):
                return ("sweep", "grid", key, j)
        return ("sweep", "grid", key)
    return ("sweep",)


def sweep_error(sc: Scenario, point: Mapping[str, Any], exc: InputError) -> InputError:
    """An error in one sweep variant, located at the sweep key (and value) that caused it.

    The swept key that the error's key path lies on (or under) is named; an error elsewhere (a combination of
    values) names the whole point. Errors in another file (a table CSV) keep their own location.
    """
    if exc.file not in (None, sc.source) and not (exc.file or "").startswith("<"):
        return exc
    err_path = _key_path(exc.key or "")
    for key in point:
        path = tuple(key.split("."))
        n = min(len(path), len(err_path))
        if n and path[:n] == tuple(map(str, err_path[:n])):
            where = where_set(sc, point, key)
            if len(err_path) < len(path):  # the path itself goes wrong (a misspelled key): name the key
                where = where[:-1] if isinstance(where[-1], int) else where
                message = f"sweep key {key}: {exc.message} (at {exc.key})"
            else:
                detail = f" (at {exc.key})" if exc.key != key else ""
                message = f"sweep value {key} = {point[key]!r}: {exc.message}{detail}"
            file, line = locate(sc.origins, where)
            return InputError(message, file=file or sc.source, key=format_path(where), line=line)
    file, line = locate(sc.origins, ("sweep",))
    at = f"{exc.key}: " if exc.key else ""
    return InputError(f"sweep point {label(point)}: {at}{exc.message}", file=file or sc.source, key="sweep",
                      line=line)


def _set(data: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    node = data
    for part in path[:-1]:
        child = node.get(part)
        if isinstance(child, str) and part == "noise":
            child = {"preset": child}  # `noise: paper` with a swept `noise.scale`
        if child is None:
            child = {}
        if not isinstance(child, dict):
            raise InputError(f"{part!r} is not a mapping", key=".".join(path))
        node[part] = child
        node = child
    node[path[-1]] = value
