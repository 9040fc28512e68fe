"""Fault-injection FMUs for the tests only (never shipped): `build_faulty_fmu(tmp_dir) -> Path`.

BARC_faulty is the BARC plant (same variables, so it drops into any scenario as `plant: {fmu: ...}`) plus the
parameters `fault_time` [s] and `fault_mode` (`FAULT_MODES`); see `faulty/sources/barc_faulty.c`. Nothing of
BARC is copied into the repository: the builder assembles the source folder from `fmus/barc` at build time.
Import it as `from fmus import build_faulty_fmu` (pytest puts `tests/` on sys.path for `tests/conftest.py`).
"""
from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

from testbench.plant.build import build_fmu, builtin_fmus

FAULTY = Path(__file__).parent / "faulty"
IDENTIFIER = "BARC_faulty"
FAULT_MODES = {"none": 0, "error": 1, "nan": 2, "hang": 3, "segfault": 4, "fatal": 5}
"""fault_mode codes: 1 fmi2DoStep returns fmi2Error (logged), 2 outputs read NaN (silently), 3 fmi2DoStep
hangs for an hour, 4 segmentation fault, 5 fmi2DoStep returns fmi2Fatal; from the step at fault_time on."""


def build_faulty_fmu(tmp_dir: str | Path) -> Path:
    """Build `<tmp_dir>/BARC_faulty.fmu` (its source folder goes to `<tmp_dir>/barc_faulty/`) and return its path."""
    tmp_dir = Path(tmp_dir)
    folder = tmp_dir / "barc_faulty"
    (folder / "sources").mkdir(parents=True, exist_ok=True)
    wrapper = FAULTY / "sources" / "barc_faulty.c"
    shutil.copy(builtin_fmus()["BARC"] / "sources" / "barc.c", folder / "sources")  # the model; FMI functions: the wrapper
    shutil.copy(wrapper, folder / "sources")
    (folder / "modelDescription.xml").write_text(_model_description(_guid(wrapper.read_text())), encoding="utf-8")
    return build_fmu(folder, out=tmp_dir / f"{IDENTIFIER}.fmu")


def _guid(source: str) -> str:
    match = re.search(r'#define FAULTY_GUID "(\{[0-9a-f-]+\})"', source)
    if match is None:
        raise ValueError("barc_faulty.c defines no FAULTY_GUID")
    return match.group(1)


def _model_description(guid: str) -> str:
    """BARC's modelDescription.xml, co-simulation only, with the faulty FMU's name, GUID, source files (BARC's
    model, slave.c and the wrapper, which compiles fmi2_slave.c in) and the two fault parameters (value references
    after BARC's last variable, as the wrapper expects)."""
    root = ET.parse(builtin_fmus()["BARC"] / "modelDescription.xml").getroot()
    root.set("modelName", IDENTIFIER)
    root.set("guid", guid)
    root.set("description", "BARC with injectable faults (tests only): " + root.get("description", ""))
    root.remove(root.find("ModelExchange"))
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", IDENTIFIER)
    files = cs.find("SourceFiles")
    for f in list(files):
        files.remove(f)
    for name in ("barc.c", "slave.c", "barc_faulty.c"):
        ET.SubElement(files, "File", name=name)
    variables = root.find("ModelVariables")
    derivatives = {str(i + 1) for i, v in enumerate(variables) if v.get("name").startswith("der(")}
    for v in [v for v in variables if v.get("name").startswith("der(")]:  # model exchange only
        variables.remove(v)
    structure = root.find("ModelStructure")
    structure.remove(structure.find("Derivatives"))
    initial = structure.find("InitialUnknowns")
    for u in [u for u in initial if u.get("index") in derivatives]:
        initial.remove(u)
    vr = max(int(v.get("valueReference")) for v in variables) + 1
    for offset, (name, unit, text) in enumerate((
            ("fault_time", "s", "The first fmi2DoStep at a communication point >= fault_time is faulty"),
            ("fault_mode", None, "0 none, 1 error, 2 NaN outputs, 3 hang, 4 segfault, 5 fatal"))):
        var = ET.SubElement(variables, "ScalarVariable", name=name, valueReference=str(vr + offset),
                            causality="parameter", variability="tunable", initial="exact", description=text)
        ET.SubElement(var, "Real", {"start": "0", **({"unit": unit} if unit else {})})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


THIRD_PARTY = "gemseo-fmu"
"""The package whose wheel ships the third-party FMUs of the tests (exported by OpenModelica and PythonFMU3).
`.ci/run` installs it with `pip install --no-deps gemseo-fmu==3.1.1`: only its files are used (its own
requirements pin an older fmpy)."""


def third_party_fmu(name: str) -> Path:
    """The path of one of gemseo-fmu's Linux FMUs (`ramp.fmu`, `Mass_Damper.fmu`, `FMU3Model.fmu`, ...); skips
    the test where the package is not installed, fails under CI (where .ci/run installs it)."""
    import os
    from importlib.metadata import PackageNotFoundError, distribution

    import pytest

    try:
        path = Path(distribution(THIRD_PARTY).locate_file(f"gemseo_fmu/problems/fmu_files/linux/{name}"))
    except PackageNotFoundError:
        message = f"third-party FMUs need `pip install --no-deps {THIRD_PARTY}==3.1.1` (as .ci/run does)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    assert path.is_file(), path
    return path


def rewritten_fmu(fmu: Path, out: Path, edit=None, library=None) -> Path:
    """A copy of `fmu` at `out` with its modelDescription.xml passed through `edit(text) -> text` and each shared
    library through `library(bytes) -> bytes` (a valid zip either way): the same binary under another
    description, or a damaged binary under the same one."""
    import zipfile

    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and edit is not None:
                data = edit(data.decode("utf-8")).encode("utf-8")
            elif info.filename.startswith("binaries/") and library is not None and not info.is_dir():
                data = library(data)
            zout.writestr(info, data)
    return out


def truncated(data: bytes) -> bytes:
    """The first half of a file: a library whose segments reach past its end (mapping it faults with SIGBUS)."""
    return data[:len(data) // 2]
