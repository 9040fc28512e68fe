"""Build FMI 2.0 and FMI 3.0 FMUs from their C sources, into the per-user cache.

A source folder has the layout of the Modelica Reference-FMUs: `modelDescription.xml`, `sources/*.c` (the
`SourceFiles` of an FMI 2.0 description, or the `SourceFileSet` of an FMI 3.0 `sources/buildDescription.xml`,
each in `sources/` or among the shared FMI front ends of the bench's `common/`: `slave.c`, `fmi2_slave.c`,
`fmi3_slave.c`), optionally `resources/`. `build_fmu` compiles it with the system C compiler and zips it,
atomically, into an `.fmu` that keeps all its sources (any FMI tool can rebuild it from `sources/` alone) and
the content hash of what it was built from (`resources/source_hash.txt`).

`ensure_built` puts the FMU at `<cache>/fmus/<modelIdentifier>-<hash>/<modelIdentifier>.fmu`, so a path names
one build of one
set of sources: a changed source gives a new file, concurrent builds of the same sources write the same bytes
(the zip is reproducible) and rename over each other harmlessly.

The bench's own FMUs (`builtin_fmus()`: BARC, BARC_FMI3, BARC_HiFi, PI_Controller) are package data; a scenario
names them by model identifier (`plant: {fmu: BARC_HiFi}`), and a builtin may carry a bench mapping
(`mapping.yaml` in its folder). A folder that is not an FMU source folder is an `InputError`; a compiler that
fails is an `FMUBuildError`.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

from dataclasses import dataclass

import fmpy
import yaml
from fmpy.model_description import read_build_description

from testbench.errors import InputError, closest, listing
from testbench.resources import cache_dir, fmu_sources

CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden")
LIBS = ("-lm",)
HASH_ENTRY = "resources/source_hash.txt"
MAPPING_FILE = "mapping.yaml"
"""A builtin FMU's bench mapping (bench name -> FMU variable name), beside its modelDescription.xml."""
DEFAULT_PLANT = "BARC"


class FMUBuildError(RuntimeError):
    """An FMU source folder could not be compiled or packed (the message holds the compiler's output)."""


def fmi_include() -> Path:
    """The vendored FMI 2.0 and 3.0 headers (BSD-2-Clause, Modelica Association); packed into every built FMU."""
    return fmu_sources() / "include"


def fmi_common() -> Path:
    """The FMI front ends shared by our models (`model.h`: a model defines `MODEL`, its variable table and
    hooks; `slave.c` the version-independent half; `fmi2_slave.c`, `fmi3_slave.c` the standards' functions).
    A model lists `slave.c` and one front end among its source files."""
    return fmu_sources() / "common"


@dataclass(frozen=True)
class Sources:
    """What building a source folder needs from its descriptions."""

    identifier: str
    fmi_version: str
    c_files: tuple[Path, ...]

    @property
    def binary_dir(self) -> str:
        """`binaries/<platform>`: FMI 2.0 names platforms `linux64`, FMI 3.0 `x86_64-linux`."""
        return f"binaries/{fmpy.platform if self.fmi_version == '2.0' else fmpy.platform_tuple}"


@functools.lru_cache(maxsize=1)
def builtin_fmus() -> dict[str, Path]:
    """The bench's FMUs: model identifier -> source folder (package data)."""
    found = {}
    for folder in sorted(fmu_sources().iterdir()):
        if (folder / "modelDescription.xml").is_file():
            found[_build_inputs(folder).identifier] = folder
    return found


def builtin_mapping(name: str) -> dict[str, str]:
    """The bench mapping shipped with a builtin FMU ({} when it uses the bench's own names)."""
    path = builtin_fmus()[name] / MAPPING_FILE
    return dict(yaml.safe_load(path.read_text(encoding="utf-8")) or {}) if path.is_file() else {}


def is_builtin(spec: str | os.PathLike) -> bool:
    """Whether a scenario's `plant.fmu` value names one of the bench's FMUs rather than a path."""
    return isinstance(spec, str) and spec in builtin_fmus()


def plant_fmu(spec: str | os.PathLike | None = None) -> Path:
    """The FMU file for a `plant.fmu` value: a builtin name (built on first use), an FMU source folder (built
    into the cache), an `.ssp` (its one FMU, extracted into the cache) or an `.fmu` file (as it is). None: the
    default plant, BARC."""
    spec = DEFAULT_PLANT if spec is None else spec
    if is_builtin(spec):
        return ensure_built(builtin_fmus()[str(spec)])
    path = Path(spec)
    if not path.exists():
        raise _no_such_fmu(path)
    if path.is_dir() and (path / "modelDescription.xml").is_file():
        return ensure_built(path)
    if path.suffix.lower() == ".ssp":
        from testbench.plant.ssp import read_ssp

        return read_ssp(path).fmu
    return path


def _no_such_fmu(path: Path) -> InputError:
    """An FMU that is not there: the closest FMU file beside it, else the closest built-in FMU (`BARK`,
    `BARC.fmu` mean BARC), and the built-in FMUs and those files."""
    beside = sorted(p.name for p in path.parent.glob("*") if p.suffix.lower() in (".fmu", ".ssp")) \
        if path.parent.is_dir() else []
    found = (closest(path.name, beside) if beside else None) or closest(path.stem, builtin_fmus())
    what = "no such file" if path.suffix else "no such file or built-in FMU"
    hint = f"; did you mean {found!r}? " if found else "; "
    names = listing([*builtin_fmus(), *beside])
    return InputError(f"{what}{hint}built-in FMUs{' and FMUs there' if beside else ''}: {names}", file=str(path))


def default_fmu_path() -> Path:
    """The BARC plant FMU, built from its sources if it is not in the cache yet."""
    return plant_fmu(None)


def build_fmu(source_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Compile `source_dir` into `out` (default: its cache path, see `ensure_built`) and return the path.

    The model identifier and the C files come from `modelDescription.xml` (its `SourceFiles`; else every
    `sources/*.c`); the library is built with `cc` (or `$CC`) `-shared -fPIC -O2 ... -lm`."""
    source_dir = Path(source_dir)
    sources = _build_inputs(source_dir)
    files = _packed_files(source_dir)
    digest = _digest(files)
    out = Path(out) if out is not None else cached_path(sources.identifier, digest)
    with tempfile.TemporaryDirectory(prefix="fmubuild-") as tmp:
        library = Path(tmp) / f"{sources.identifier}{fmpy.sharedLibraryExtension}"
        _compile(source_dir, list(sources.c_files), library)
        members = dict(files)
        members[f"{sources.binary_dir}/{library.name}"] = library
        _write_zip_atomically(out, members, {HASH_ENTRY: digest + "\n"})
    return out


def ensure_built(source_dir: str | os.PathLike) -> Path:
    """The FMU of `source_dir` in the cache, built on first use and again whenever its sources change."""
    source_dir = Path(source_dir)
    out = cached_path(_build_inputs(source_dir).identifier, _digest(_packed_files(source_dir)))
    return out if out.is_file() else build_fmu(source_dir, out)


def cached_path(identifier: str, digest: str) -> Path:
    """`<cache>/fmus/<modelIdentifier>-<hash>/<modelIdentifier>.fmu`: one folder per build, the usual file name."""
    return cache_dir() / "fmus" / f"{identifier}-{digest[:16]}" / f"{identifier}.fmu"


def stored_hash(fmu: str | os.PathLike) -> str | None:
    """The source hash a bench-built FMU records (None for other FMUs)."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            return zf.read(HASH_ENTRY).decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def _build_inputs(source_dir: Path) -> Sources:
    """Model identifier, FMI version and C files of an FMU source folder (InputError if it is not one)."""
    xml = source_dir / "modelDescription.xml"
    if not xml.is_file():
        raise InputError("no modelDescription.xml: not an FMU source folder", file=str(source_dir))
    try:
        md = fmpy.read_model_description(str(xml), validate=False)
    except Exception as exc:  # noqa: BLE001 (fmpy raises plain Exception)
        raise InputError(f"cannot read the model description: {exc}", file=str(xml)) from None
    identifiers = {i.modelIdentifier for i in (md.coSimulation, md.modelExchange) if i is not None}
    if len(identifiers) != 1:
        raise InputError(f"need exactly one model identifier for the shared library, got {identifiers or 'none'}",
                         file=str(xml))
    identifier = identifiers.pop()
    configurations = md.buildConfigurations
    build_description = source_dir / "sources" / "buildDescription.xml"
    if md.fmiVersion.startswith("3") and build_description.is_file():
        try:
            configurations = read_build_description(str(build_description), validate=False)
        except Exception as exc:  # noqa: BLE001
            raise InputError(f"cannot read the build description: {exc}", file=str(build_description)) from None
    names = [f for bc in configurations if bc.modelIdentifier == identifier
             for fs in bc.sourceFileSets for f in fs.sourceFiles]
    packed = _packed_files(source_dir)
    c_files = ([packed.get(f"sources/{n}", source_dir / "sources" / n) for n in names]
               or sorted((source_dir / "sources").glob("*.c")))
    missing = [str(f) for f in c_files if not f.is_file()]
    if not c_files or missing:
        raise InputError(f"missing C sources {missing or ['sources/*.c']}", file=str(source_dir))
    return Sources(identifier, "3.0" if md.fmiVersion.startswith("3") else md.fmiVersion, tuple(c_files))


def _packed_files(source_dir: Path) -> dict[str, Path]:
    """Archive name -> file for everything an FMU carries besides its binary (sorted, so hashes are stable)."""
    files = {"modelDescription.xml": source_dir / "modelDescription.xml"}
    files.update({f"sources/{h.name}": h for h in sorted(fmi_include().glob("*.h"))})
    files.update({f"sources/{f.name}": f for f in sorted(fmi_common().glob("*.[ch]"))})
    for folder in ("sources", "resources"):
        for f in sorted((source_dir / folder).rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                files[f"{folder}/{f.relative_to(source_dir / folder).as_posix()}"] = f
    files.pop(HASH_ENTRY, None)
    return dict(sorted(files.items()))


def _digest(files: Mapping[str, Path]) -> str:
    """Content hash of the packed files, the build flags and the platform."""
    h = hashlib.sha256(repr((CFLAGS, LIBS, fmpy.platform)).encode())
    for name, path in files.items():
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _compile(source_dir: Path, c_files: list[Path], library: Path) -> None:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise FMUBuildError(f"no C compiler {cc!r} on PATH (install one or set CC) to build {source_dir}")
    cmd = [cc, *CFLAGS, "-I", str(source_dir / "sources"), "-I", str(fmi_common()), "-I", str(fmi_include()),
           *map(str, c_files), "-o", str(library), *LIBS]
    result = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise FMUBuildError(f"compiling {source_dir} failed (exit {result.returncode}): {' '.join(cmd)}\n"
                            f"{result.stderr.strip() or result.stdout.strip()}")


def _write_zip_atomically(out: Path, files: Mapping[str, Path], texts: Mapping[str, str]) -> None:
    """Zip into a temporary file beside `out`, then rename it over `out` (readers never see a partial FMU)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            with zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
                # fixed member times and order: the same sources give the same FMU bytes (reproducible builds)
                members = {**{n: p.read_bytes() for n, p in files.items()}, **{n: t.encode() for n, t in texts.items()}}
                for name in sorted(members):
                    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                    info.compress_type = zipfile.ZIP_DEFLATED
                    info.external_attr = 0o644 << 16
                    zf.writestr(info, members[name])
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
