"""Files the package carries and the per-user cache of what it builds.

Package data is read through `importlib.resources`, so a wheel (`pip install .`) works from any folder as a
checkout does: the FMU sources (`testbench.plant.fmus`, the repository's `fmus/`), the shipped TS model
(`testbench.model.shipped`, `models/`), the example scenarios (`testbench.examples`, `scenarios/`), the tracks
and the scenario schema. Built FMUs go to `cache_dir()`, never into the installed package.
"""
from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

CACHE_ENV = "TESTBENCH_CACHE_DIR"
"""Environment variable that overrides the cache folder (e.g. a shared folder on a cluster, or a CI cache)."""


def package_path(package: str, *parts: str) -> Path:
    """A file or folder of package data as a real path (the package is installed unzipped)."""
    path = files(package).joinpath(*parts)
    if not isinstance(path, Path):  # pragma: no cover - only a zipped install would get here
        raise RuntimeError(f"package data of {package} is not on the file system: {path}")
    return path


def fmu_sources() -> Path:
    """The folder of the bench's FMU source folders (`barc/`, `barc_hifi/`, shared `common/`, `include/`)."""
    return package_path("testbench.plant.fmus")


def shipped_model_path() -> Path:
    """The learned TS model the blocks use unless a scenario names another (`barc_ts.json`)."""
    return package_path("testbench.model.shipped", "barc_ts.json")


def examples() -> Path:
    """The example scenario suite (the repository's `scenarios/`)."""
    return package_path("testbench.examples")


def cache_dir() -> Path:
    """The per-user cache folder (`$TESTBENCH_CACHE_DIR`, else the platform's user cache folder)."""
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override)
    import platformdirs

    return Path(platformdirs.user_cache_dir("testbench", appauthor=False))


def install_command(extra: str) -> str:
    """The command that adds the optional dependencies `extra`, fitting how this testbench was installed: from
    a source checkout (an editable install, or run from the repository) `pip install -e 'CHECKOUT[extra]'`
    (`.` when the working folder is the checkout), else `pip install 'testbench[extra]'`."""
    import shlex

    root = Path(__file__).resolve().parent.parent
    pyproject = root / "pyproject.toml"
    try:
        checkout = pyproject.is_file() and 'name = "testbench"' in pyproject.read_text(encoding="utf-8")
    except OSError:
        checkout = False
    if not checkout:
        return f"pip install {shlex.quote(f'testbench[{extra}]')}"
    where = "." if root == Path.cwd().resolve() else str(root)
    return f"pip install -e {shlex.quote(f'{where}[{extra}]')}"
