"""Where a run's result comes from and what it depends on: the code's provenance (version, git checkout, Python,
platform), file digests, the digest of a run's inputs (`--resume`) and the `provenance` of its metrics.json,
from the resolved FMU file and the files its blocks read (`testbench.run` finds those through the loop)."""
from __future__ import annotations

import functools
import hashlib
import json
import platform
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from testbench.version import VERSION

if TYPE_CHECKING:
    from testbench.scenario import Scenario


def process_provenance() -> dict[str, Any]:
    """Where the results of the code running here come from: the testbench version, the git commit of the
    checkout the package runs from (and whether it has uncommitted changes; null when it is not a git checkout),
    Python and platform. Runs `git`: a `RunContext` finds it once for all its runs."""
    commit, dirty = _checkout()
    return {"testbench_version": VERSION, "git_commit": commit, "git_dirty": dirty,
            "python": platform.python_version(), "platform": platform.platform()}


def _checkout() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git work tree whose top folder holds this package, or (None, None)."""
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel", "HEAD")
    if top is None or len(top.split()) != 2 or Path(top.split()[0]).resolve() != root:
        return None, None
    status = git("status", "--porcelain")
    return top.split()[1], None if status is None else bool(status.strip())


def file_digest(path: Path | None) -> str | None:
    """sha256 of a file's content (None when there is no such file)."""
    if path is None or not path.is_file():
        return None
    stat = path.stat()
    return _digest_of(path.resolve(), (stat.st_mtime_ns, stat.st_ctime_ns, stat.st_size, stat.st_ino, stat.st_dev))


@functools.lru_cache(maxsize=256)
def _digest_of(path: Path, identity: tuple[int, ...]) -> str:
    """sha256 of a file, again when its identity (mtime, ctime, size, inode, device) changed: a rewrite with the
    same size and modification time still changes the ctime, which tools that keep mtimes cannot set back."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def inputs_digest(sc: Scenario, fmu: Path, files: Sequence[Path]) -> str:
    """What a run's result depends on: the merged scenario data, the package version, the plant FMU file and
    every file its blocks read, by content."""
    parts = {"scenario": sc.data, "name": sc.name, "version": VERSION, "fmu": file_digest(fmu),
             "files": sorted((p.name, file_digest(p)) for p in files)}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


@functools.lru_cache(maxsize=16)
def _fmu_identity(path: Path, digest: str) -> dict[str, Any]:
    import fmpy

    md = fmpy.read_model_description(str(path), validate=False)
    kinds = [k for k in (md.coSimulation, md.modelExchange) if k is not None]
    return {"file": path.name, "sha256": digest, "model_identifier": kinds[0].modelIdentifier if kinds else None,
            "fmi_version": md.fmiVersion}


def provenance(sc: Scenario, process: Mapping[str, Any], path: Path, files: Sequence[Path],
               settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """The `provenance` of a run's metrics.json (docs/results.md): the process's (`process_provenance`, as its
    run context found it), the seed, the FMU file's (`path`) and the model's identity, every file the blocks
    read and the blocks' effective settings (null when the run could not build them)."""
    from testbench.resources import shipped_model_path

    digest = file_digest(path)
    fmu = _fmu_identity(path.resolve(), digest) if digest else {"file": path.name, "sha256": None,
                                                              "model_identifier": None, "fmi_version": None}
    model_path = (sc.model or shipped_model_path()).resolve()
    model = {"file": model_path.name, "sha256": file_digest(model_path)} if model_path in files else None
    return {**process, "seed": sc.seed, "fmu": fmu, "model": model,
            "files": [{"file": p.name, "sha256": file_digest(p)} for p in files],
            "settings": dict(settings) if settings is not None else None}
