"""What one process keeps between the runs of a suite, so a sweep pays for its plant once per process, not per run.

Inside a scope (`scope()`, or a worker's whole life: `start_worker_scope`):
- the FMU file of each `plant.fmu` value is resolved once (resolving a builtin name hashes its sources);
- a TS model file is loaded once while its content is the same, and the blocks of every run share the model;
  a racing line is planned once per track and settings (`reference.racing`); blocks only read both. Such
  values are kept for the `KEPT_VALUES` keys last used;
- a plant whose run ended without an error is kept idle under its configuration (FMU file, mapping,
  parameters, the rest of the scenario's `plant` section), and the next run with the same configuration gets it
  back reset (fmi2Reset restores the FMU's start values; the run's parameters and initial state are then set
  and the FMU initialized, exactly as for a new instance) instead of extracting, loading and instantiating the
  FMU again (a large part of a short run's cost, docs/performance.md). At most `KEPT_PLANTS` idle plants, the least recently used closed.

Outside a scope every call resolves and builds afresh, as a single `run_scenario` does. A scope belongs to the
process that opened it: a forked worker starts its own (`start_worker_scope`) and never touches the plants
of its parent's.
"""
from __future__ import annotations

import contextlib
import json
import os
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

KEPT_PLANTS = 4
"""Idle plants a scope keeps (a sweep over a few plant parameter values keeps one per value)."""
KEPT_VALUES = 32
"""Values a scope's `cached` keeps, the least recently used dropped (a racing line is about 0.7 MB, and a sweep
over its settings makes a new one per point)."""


class Scope:
    """The FMU files resolved and the idle plants of one process (see the module docstring)."""

    def __init__(self, kept_plants: int = KEPT_PLANTS) -> None:
        self.kept_plants = kept_plants
        self.pid = os.getpid()
        self._cache: OrderedDict[Any, Any] = OrderedDict()
        self._idle: OrderedDict[str, Any] = OrderedDict()
        self._lent: dict[int, str] = {}

    def cached(self, key: Any, make: Callable[[], Any]) -> Any:
        """`make()` once per key in this scope while the key is among the `KEPT_VALUES` last used (what does not
        change during a suite: an FMU's path and model description, a TS model, a racing line)."""
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        value = self._cache[key] = make()
        while len(self._cache) > KEPT_VALUES:
            self._cache.popitem(last=False)
        return value

    def plant(self, key: str, initial: Any, build: Callable[[], Any]) -> Any:
        """An idle plant of this configuration reset to `initial`, else a new one from `build`."""
        plant = self._idle.pop(key, None)
        if plant is not None:
            try:
                plant.reset(dict(initial))
            except Exception:  # noqa: BLE001 - an FMU that cannot reset: a new instance instead
                _close(plant)
                plant = None
        if plant is None:
            plant = build()
        self._lent[id(plant)] = key
        return plant

    def release(self, plant: Any, reusable: bool) -> None:
        """Keep a plant idle for the next run with its configuration (`reusable`: its run ended without an
        error), closing the least recently used over the limit; else close it."""
        key = self._lent.pop(id(plant), None)
        if not reusable or key is None or self.kept_plants <= 0 or key in self._idle:
            _close(plant)
            return
        self._idle[key] = plant
        while len(self._idle) > self.kept_plants:
            _close(self._idle.popitem(last=False)[1])

    def close(self) -> None:
        """Close every idle plant (only in the process that opened the scope: a fork's copies are not its own)."""
        if os.getpid() != self.pid:
            return
        while self._idle:
            _close(self._idle.popitem()[1])


_current: Scope | None = None


def current() -> Scope | None:
    """The scope of this process, if one is open (a scope inherited through a fork does not count)."""
    return _current if _current is not None and _current.pid == os.getpid() else None


@contextlib.contextmanager
def scope(kept_plants: int = KEPT_PLANTS) -> Iterator[Scope]:
    """Open a scope for the block (an already open one is used as it is); its idle plants are closed at the end."""
    global _current
    if current() is not None:
        yield _current  # type: ignore[misc]
        return
    _current = opened = Scope(kept_plants)
    try:
        yield opened
    finally:
        _current = None
        opened.close()


def start_worker_scope() -> None:
    """For a worker process: a scope for its whole life, closed when it exits normally (recycled or at the end of
    the suite; a killed worker's extracted files are in its suite's scratch folder, removed by the suite)."""
    global _current
    from multiprocessing.util import Finalize

    _current = Scope()
    Finalize(_current, _current.close, exitpriority=10)


def plant_key(sc: Any, fmu: Path, mapping: Mapping[str, str], parameters: Mapping[str, float]) -> str:
    """A plant's configuration: runs with the same key can share one instance (reset between them): the FMU
    file, the mapping, the parameter values and the rest of the scenario's `plant` section but `initial`."""
    plant = {k: v for k, v in sc.data.get("plant", {}).items() if k != "initial"}
    return json.dumps([str(fmu), dict(mapping), dict(parameters), plant, sc.source], sort_keys=True, default=str)


def _close(plant: Any) -> None:
    closer = getattr(plant, "close", None)
    if closer is not None:
        closer()
