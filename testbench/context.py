"""What the runs of one suite share, in one object handed down to each run: `RunContext`.

A run depends on its scenario and on its run context, nothing else of its process:
- values that do not change during a suite, made once (`cached`): an FMU's resolved file and model
  description, a TS model while its file's content is the same, a racing line per track and settings. They are
  kept for the `KEPT_VALUES` keys last used; blocks only read them;
- idle plants: a plant whose run ended without an error is kept under its configuration (FMU file, mapping,
  parameters, the rest of the scenario's `plant` section), and the next run with the same configuration gets it
  back reset (fmi2Reset restores the FMU's start values; the run's parameters and initial state are then set and
  the FMU initialized, exactly as for a new instance) instead of extracting, loading and instantiating the FMU
  again. At most `kept_plants` idle plants, the least recently used closed;
- the files each distinct loop's blocks read (`note_files`, by build spec): a run's input hash lists them
  without building the loop again;
- the provenance of the code that runs (`provenance`: version, git commit, Python, platform), found once.

Who makes one: the suite (one for its own process, one per worker process, which takes the suite's provenance),
or `run_scenario` (a fresh one per call unless given one). A context belongs to the process that made it: a
forked copy never closes its parent's plants.
"""
from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

KEPT_PLANTS = 4
"""Idle plants a context keeps by default (a sweep over a few plant parameter values keeps one per value)."""
KEPT_VALUES = 32
"""Values `cached` keeps, the least recently used dropped (a sweep over a racing line's settings makes a new
line per point)."""


class RunContext:
    """The caches, idle plants, files read and provenance that the runs of a suite share (module docstring).

    `provenance`: the suite process's, for a context made in a worker (None: found on first use)."""

    def __init__(self, kept_plants: int = KEPT_PLANTS, provenance: Mapping[str, Any] | None = None) -> None:
        self.kept_plants = kept_plants
        self.pid = os.getpid()
        self._provenance = dict(provenance) if provenance is not None else None
        self._cache: OrderedDict[Any, Any] = OrderedDict()
        self._idle: OrderedDict[str, Any] = OrderedDict()
        self._lent: dict[int, str] = {}
        self._files: dict[str, tuple[Path, ...]] = {}

    @property
    def provenance(self) -> dict[str, Any]:
        """Where this context's results come from (`provenance.process_provenance`), found once."""
        if self._provenance is None:
            from testbench.provenance import process_provenance

            self._provenance = process_provenance()
        return dict(self._provenance)

    def cached(self, key: Any, make: Callable[[], Any]) -> Any:
        """`make()` once per key while the key is among the `KEPT_VALUES` last used."""
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        value = self._cache[key] = make()
        while len(self._cache) > KEPT_VALUES:
            self._cache.popitem(last=False)
        return value

    def note_files(self, spec: str, files: Sequence[Path]) -> None:
        """The files the blocks of the loop with this build spec read (found by building it here or elsewhere)."""
        self._files[spec] = tuple(files)

    def files(self, spec: str) -> tuple[Path, ...] | None:
        """The files noted for this build spec, None when its loop was not built with this context."""
        return self._files.get(spec)

    def plant(self, key: str, initial: Mapping[str, float], build: Callable[[], Any]) -> Any:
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
        """Close every idle plant (only in the process that made the context: a fork's copies are not its own)."""
        if os.getpid() != self.pid:
            return
        while self._idle:
            _close(self._idle.popitem()[1])

    def __enter__(self) -> RunContext:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _close(plant: Any) -> None:
    closer = getattr(plant, "close", None)
    if closer is not None:
        closer()
