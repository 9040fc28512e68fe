"""The numba kernels' on-disk cache: say once on the console when the kernels are compiled.

The closed loop's compiled kernels (`KERNEL_MODULES`) are compiled by numba when their module is imported and
their machine code is cached on disk, where numba chooses (beside the source in `__pycache__`, under
NUMBA_CACHE_DIR when set, or in the user's cache folder when the package's folder is not writable). The first
run after an install (or after a change to a kernel's source, or to numba) compiles them and is silent for a
long while without this note; later runs load them. Warming the cache at install time is not possible: pip
runs no code of a wheel it installs, and numba's cache belongs to the machine it was made on.
"""
from __future__ import annotations

import os
import pickle
import sys
from pathlib import Path
from typing import Any, TextIO

KERNEL_MODULES = ("testbench.linalg", "testbench.model.kernels", "testbench.controller.condense",
                  "testbench.estimator.window", "testbench.reference.preview", "testbench.reference.track")
"""The modules whose functions numba compiles with `cache=True`; each calls `note_compiling(__file__)` first."""

_noted: list[str] = []
"""The source files this process has said it compiles (one note per process)."""


def _locator(source: Path) -> Any:
    """numba's own cache locator for a source file (the first of its locator classes that accepts it)."""
    from numba.core.caching import CacheImpl

    def probe() -> None:  # numba's locators read only a function's line number
        return None

    classes: list[Any] = list(CacheImpl._locator_classes)
    for cls in classes:
        locator = cls.from_function(probe, str(source))
        if locator is not None:
            return locator
    return None


def cache_folder(source: Path) -> Path | None:
    """Where numba caches the kernels of `source` (None: nowhere, numba will not cache them)."""
    locator = _locator(source)
    return Path(locator.get_cache_path()) if locator is not None else None


def is_cached(source: Path) -> bool:
    """Whether numba's cache holds kernels of `source` that numba will load: an index of this module for this
    Python, written by this numba version for the source as it is now (numba's own test, `IndexDataCacheFile`)."""
    import numba

    locator = _locator(source)
    if locator is None:
        return False
    stamp = locator.get_source_stamp()
    suffix = f".py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}.nbi"
    for index in Path(locator.get_cache_path()).glob(f"{source.stem}.*{suffix}"):
        try:
            with open(index, "rb") as fh:
                if pickle.load(fh) != numba.__version__:
                    continue
                saved, overloads = pickle.loads(fh.read())
        except (OSError, EOFError, pickle.UnpicklingError, ValueError):
            continue
        if saved == stamp and overloads:
            return True
    return False


def note_compiling(source: str | os.PathLike[str], stream: TextIO | None = None) -> bool:
    """Before a kernel module's functions are compiled: when their cache is cold, print one line saying so
    (once per process, to stderr); returns whether it printed."""
    path = Path(source)
    if _noted:
        return False
    try:
        cold = not is_cached(path)
    except Exception:  # numba's cache internals moved: stay silent rather than break the import
        return False
    if not cold:
        return False
    _noted.append(str(path))
    folder = cache_folder(path)
    where = f" into {folder}" if folder is not None else ""
    print(f"testbench: compiling the closed loop's numba kernels{where}; this happens once after an install or "
          "upgrade, later runs load them", file=stream or sys.stderr, flush=True)
    return True
