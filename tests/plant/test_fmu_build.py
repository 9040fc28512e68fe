"""Building, checking and loading FMUs: build_fmu / ensure_built / check_fmu and the bad-FMU paths of FMUPlant."""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from fmus import build_faulty_fmu  # tests/fmus: tests/ is on sys.path for tests/conftest.py

from testbench.envelope import STEP
from testbench.errors import InputError
from testbench.plant.barc import STATE, BarcPlant
from testbench.plant.build import FMUBuildError, build_fmu, builtin_fmus, ensure_built, fmi_include
from testbench.plant.check import check_fmu
from testbench.plant.fmuplant import FMUPlant

HOST = Path(__file__).parent / "c_host" / "host.c"


def _variant(tmp: Path, name: str, md: Callable[[str], str] = str, c: Callable[[str], str] = str) -> Path:
    """A copy of fmus/barc with its model description and C source edited."""
    folder = tmp / name
    shutil.copytree(builtin_fmus()["BARC"], folder)
    for path, edit in ((folder / "modelDescription.xml", md), (folder / "sources" / "barc.c", c)):
        path.write_text(edit(path.read_text()))
    return folder


def _rezip(src: Path, dst: Path, edit: Callable[[str, bytes], bytes | None]) -> Path:
    """Copy an FMU, passing each member through edit(name, data) (None drops it)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            data = edit(name, zin.read(name))
            if data is not None:
                zout.writestr(name, data)
    return dst


def _guid(fmu: Path) -> str:
    return fmpy.read_model_description(str(fmu), validate=False).guid


def _drop_pose_rename_vx(xml: str) -> str:
    """Another plant's interface: no pose (X, Y, psi and their starts), vx called v_long."""
    root = ET.fromstring(xml.encode())
    variables = root.find("ModelVariables")
    for v in list(variables):
        if v.get("name") in {"X", "Y", "psi", "X0", "Y0", "psi0"}:
            variables.remove(v)
        elif v.get("name") in {"vx", "vx0"}:
            v.set("name", v.get("name").replace("vx", "v_long"))
    index = {v.get("name"): str(i + 1) for i, v in enumerate(variables)}
    structure = root.find("ModelStructure")
    structure.clear()
    outputs, initial = ET.SubElement(structure, "Outputs"), ET.SubElement(structure, "InitialUnknowns")
    for v in variables:
        if v.get("causality") == "output":
            ET.SubElement(outputs, "Unknown", index=index[v.get("name")], dependencies="")
            ET.SubElement(initial, "Unknown", index=index[v.get("name")], dependencies=index[v.get("name") + "0"])
    return ET.tostring(root, encoding="unicode")


def _fmutool_check(fmu: Path) -> subprocess.CompletedProcess:
    pytest.importorskip("fmu_manipulation_toolbox")
    code = "import sys; from fmu_manipulation_toolbox.cli.fmutool import fmutool; sys.argv[0] = 'fmutool'; fmutool()"
    return subprocess.run([sys.executable, "-c", code, "-input", str(fmu), "-check"], check=False, capture_output=True,
                          text=True, timeout=120)


def _rebuild(fmu: Path, tmp: Path) -> Path:
    """The FMU's library compiled again, warning-free, from its sources/ alone (the SourceFiles it lists)."""
    unzipped = Path(fmpy.extract(str(fmu), tmp / f"{fmu.stem}-unzipped"))
    md = fmpy.read_model_description(str(fmu), validate=False)
    files = [unzipped / "sources" / f for bc in md.buildConfigurations for fs in bc.sourceFileSets
             for f in fs.sourceFiles]
    lib = tmp / f"{fmu.stem}-rebuilt{fmpy.sharedLibraryExtension}"
    run = subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
                          str(unzipped / "sources"), *map(str, files), "-o", str(lib), "-lm"],
                         check=False, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return lib


def _host(tmp: Path) -> Path:
    exe = tmp / "host"
    subprocess.run(["cc", "-O2", "-I", str(fmi_include()), str(HOST), "-o", str(exe), "-ldl"], check=True,
                   capture_output=True, text=True)
    return exe


# --------------------------------------------------------------------------------------- the good FMU


def test_fmpy_validation_and_check_fmu_pass(barc_fmu: Path) -> None:
    assert validate_fmu(str(barc_fmu)) == []
    assert check_fmu(barc_fmu).problems == []


def test_independent_checker_agrees(barc_fmu: Path, tmp_path: Path) -> None:
    good = _fmutool_check(barc_fmu)
    assert good.returncode == 0, good.stderr + good.stdout
    assert "compliant with FMI-2.0" in good.stderr + good.stdout
    # ... and it does catch a broken ModelStructure (an output left out of <Outputs>)
    broken = _rezip(barc_fmu, tmp_path / "broken.fmu", lambda name, data: data.replace(
        b'<Unknown index="3" dependencies=""/>', b"") if name == "modelDescription.xml" else data)
    assert _fmutool_check(broken).returncode != 0
    assert any("Outputs" in p for p in check_fmu(broken).warnings)


def test_fmu_carries_sources_and_hash(barc_fmu: Path) -> None:
    with zipfile.ZipFile(barc_fmu) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "sources/barc.c", "sources/model.h", "sources/slave.c", "sources/slave.h",
            "sources/fmi2_slave.c", "sources/fmi3_slave.c", "sources/fmi2Functions.h", "sources/fmi3Functions.h", "sources/fmi2FunctionTypes.h", "sources/fmi2TypesPlatform.h",
            f"binaries/{fmpy.platform}/BARC{fmpy.sharedLibraryExtension}", "resources/source_hash.txt"} <= names
    sources = fmpy.read_model_description(str(barc_fmu), validate=False).buildConfigurations[0].sourceFileSets
    assert sources[0].sourceFiles == ["barc.c", "slave.c", "fmi2_slave.c"]


def test_every_fmu_rebuilds_warning_free_from_its_sources_alone(tmp_path: Path) -> None:
    """BARC_HiFi and the fault-injection FMU too (the C host test below covers BARC's rebuilt library)."""
    for fmu in (build_fmu(builtin_fmus()["BARC_HiFi"], tmp_path / "BARC_HiFi.fmu"), build_faulty_fmu(tmp_path)):
        lib = ctypes.CDLL(str(_rebuild(fmu, tmp_path)))
        assert hasattr(lib, "fmi2DoStep") and not hasattr(lib, "MODEL")  # internal, even without -fvisibility


def test_c_host_runs_the_binary_and_the_rebuilt_sources(barc_fmu: Path, tmp_path: Path) -> None:
    """A C program (no libm, only dlopen) runs the shipped binary and one rebuilt from the FMU's sources/."""
    unzipped = fmpy.extract(str(barc_fmu), tmp_path / "fmu")
    rebuilt = _rebuild(barc_fmu, tmp_path)
    host = _host(tmp_path)
    ref = BarcPlant(initial={"vx": 1.2})
    for k in range(90):
        ref.do_step(k * STEP, STEP, np.array([0.1, 1.5]))
    for lib in (unzipped / "binaries" / fmpy.platform / f"BARC{fmpy.sharedLibraryExtension}", rebuilt):
        run = subprocess.run([str(host), str(lib), _guid(barc_fmu), "90", repr(STEP), "0.1", "1.5", "1.2"],
                             check=False, capture_output=True, text=True, timeout=60)
        assert run.returncode == 0, run.stderr
        np.testing.assert_allclose([float(v) for v in run.stdout.split()], ref.state, rtol=0, atol=1e-12)
    bad = subprocess.run([str(host), str(rebuilt), "{not-the-guid}", "1", "0.1", "0", "0", "1"],
                         check=False, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "GUID mismatch" in bad.stderr


def test_fmpy_simulate_fmu_agrees_with_the_reference(barc_fmu: Path) -> None:
    """fmpy's own co-simulation master drives the FMU to the same state as BarcPlant."""
    u = np.array([(0.0, 0.12, 1.3)], dtype=[("time", float), ("delta", float), ("a", float)])
    result = fmpy.simulate_fmu(str(barc_fmu), stop_time=60 * STEP, output_interval=STEP, input=u,
                               start_values={"vx0": 1.5}, output=list(STATE))
    ref = BarcPlant(initial={"vx": 1.5})
    for k in range(60):
        ref.do_step(k * STEP, STEP, np.array([0.12, 1.3]))
    np.testing.assert_allclose([result[s][-1] for s in STATE], ref.state, atol=1e-10)


def test_every_fmi2_function_is_exported_and_unsupported_ones_fail_cleanly(barc_fmu: Path, tmp_path: Path,
                                                                            capsys) -> None:
    header = (fmi_include() / "fmi2Functions.h").read_text()
    names = re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", header)
    assert len(names) == 44
    unzipped = fmpy.extract(str(barc_fmu), tmp_path / "fmu")
    slave = FMU2Slave(guid=_guid(barc_fmu), unzipDirectory=str(unzipped), modelIdentifier="BARC")
    try:
        assert all(hasattr(slave.dll, n) for n in names)
        slave.instantiate()
        c = ctypes.c_void_p(slave.component)
        derivs = slave.dll.fmi2GetDerivatives
        derivs.argtypes, derivs.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t], ctypes.c_int
        assert derivs(c, None, 0) == 3  # fmi2Error
        vr, value = (ctypes.c_uint * 1)(0), (ctypes.c_int * 1)()
        assert slave.fmi2GetInteger(c, vr, 0, value) == 0  # nothing asked: fine
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.fmi2GetInteger(c, vr, 1, value)
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.setReal([2], [1.0])  # vx is an output
        slave.freeInstance()
    finally:
        del slave
    log = capsys.readouterr().out
    assert "fmi2GetDerivatives is not allowed: this is a co-simulation instance" in log
    assert "no Integer variables" in log and "vx is an output" in log


# --------------------------------------------------------------------------------------- building


def test_ensure_built_rebuilds_exactly_when_sources_change(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("TESTBENCH_CACHE_DIR", str(tmp_path / "cache"))
    src = _variant(tmp_path, "barc")
    out = ensure_built(src)
    assert out.parent.parent == tmp_path / "cache" / "fmus" and out.name == "BARC.fmu"
    first = out.stat()
    assert ensure_built(src) == out and out.stat().st_mtime_ns == first.st_mtime_ns  # unchanged: not rebuilt
    (src / "sources" / "barc.c").write_text((src / "sources" / "barc.c").read_text() + "/* edited */\n")
    edited = ensure_built(src)
    assert edited != out  # a new build of the new sources
    with zipfile.ZipFile(edited) as zf:
        assert zf.read("sources/barc.c").endswith(b"/* edited */\n")
    assert [p.name for p in out.parent.iterdir()] == [p.name for p in edited.parent.iterdir()] == ["BARC.fmu"]


def test_concurrent_builds_leave_a_valid_fmu(tmp_path: Path) -> None:
    out = tmp_path / "BARC.fmu"
    code = f"from testbench.plant.build import build_fmu; build_fmu({str(builtin_fmus()['BARC'])!r}, {str(out)!r})"
    procs = [subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True) for _ in range(3)]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.stderr.read()
    assert check_fmu(out).problems == [] and [p.name for p in tmp_path.iterdir()] == ["BARC.fmu"]


def test_compiler_errors_are_reported(tmp_path: Path) -> None:
    src = _variant(tmp_path, "broken", c=lambda text: text + "\n#error broken on purpose\n")
    with pytest.raises(FMUBuildError, match="broken on purpose"):
        build_fmu(src, tmp_path / "broken.fmu")
    assert not (tmp_path / "broken.fmu").exists()


def test_identifier_comes_from_the_model_description(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("TESTBENCH_CACHE_DIR", str(tmp_path / "cache"))
    src = _variant(tmp_path, "other", md=lambda t: t.replace('modelIdentifier="BARC"', 'modelIdentifier="Other"'))
    out = build_fmu(src)
    assert out.parent.parent == tmp_path / "cache" / "fmus" and out.name == "Other.fmu"
    assert check_fmu(out).problems == []
    with FMUPlant(out) as plant:
        plant.do_step(0.0, STEP, np.array([0.0, 1.0]))


# --------------------------------------------------------------------------------------- bad FMUs


def test_wrong_guid_is_an_input_error(tmp_path: Path) -> None:
    zero = 'guid="{00000000-0000-0000-0000-000000000000}"'
    src = _variant(tmp_path, "guid", md=lambda text: re.sub(r'guid="\{[^}]+\}"', zero, text))
    fmu = build_fmu(src, tmp_path / "guid.fmu")
    with pytest.raises(InputError, match="GUID mismatch") as err:
        FMUPlant(fmu)
    assert err.value.file == str(fmu)


def test_other_interface_through_mapping(tmp_path: Path) -> None:
    fmu = build_fmu(_variant(tmp_path, "nopose", md=_drop_pose_rename_vx), tmp_path / "nopose.fmu")
    assert check_fmu(fmu).problems == ["required variable 'vx' (bench signal 'vx') is missing"]
    assert check_fmu(fmu, mapping={"vx": "v_long"}).problems == []
    with pytest.raises(InputError, match="no variable 'vx'"):
        FMUPlant(fmu)
    with FMUPlant(fmu, mapping={"vx": "v_long", "vx0": "v_long0"}, initial={"vx": 1.5, "X": 3.0}) as plant:
        assert plant.outputs()["vx"] == 1.5 and np.isnan(plant.outputs()["X"])  # no pose: NaN, X0 ignored
        ref = BarcPlant(initial={"vx": 1.5})
        for k in range(30):
            plant.do_step(k * STEP, STEP, np.array([0.1, 1.0]))
            ref.do_step(k * STEP, STEP, np.array([0.1, 1.0]))
        out = plant.outputs()
        np.testing.assert_allclose([out["vx"], out["vy"], out["omega"]], ref.state[:3], atol=1e-12)


def test_check_fmu_and_fmu_plant_report_broken_files(barc_fmu: Path, tmp_path: Path) -> None:
    text = tmp_path / "notes.fmu"
    text.write_text("not a zip")
    no_binary = _rezip(barc_fmu, tmp_path / "nobinary.fmu", lambda n, d: None if n.startswith("binaries/") else d)
    fmi1 = _rezip(barc_fmu, tmp_path / "fmi1.fmu", lambda n, d: d.replace(b'fmiVersion="2.0"', b'fmiVersion="1.0"')
                  if n == "modelDescription.xml" else d)
    no_md = _rezip(barc_fmu, tmp_path / "nomd.fmu", lambda n, d: None if n == "modelDescription.xml" else d)
    cases = {text: "not a zip file", no_binary: "no binary for this platform", fmi1: "FMI version 1.0",
             no_md: "no modelDescription.xml", tmp_path / "missing.fmu": "no such file"}
    for fmu, problem in cases.items():
        problems = check_fmu(fmu).problems
        assert problems and problem in problems[0], (fmu.name, problems)
        with pytest.raises(InputError, match=problem) as err:
            FMUPlant(fmu)
        assert err.value.file == str(fmu)
    cs_only = build_fmu(builtin_fmus()["BARC_HiFi"], tmp_path / "BARC_HiFi.fmu")
    assert check_fmu(cs_only, interface="model-exchange").problems == [
        "no model-exchange interface (the FMU has: co-simulation)"]
    with pytest.raises(InputError, match="no model-exchange interface"):
        FMUPlant(cs_only, interface="model-exchange")


def test_unsafe_zip_paths_are_refused(barc_fmu: Path, tmp_path: Path) -> None:
    """A member reaching out of the extraction folder (which lives in the system temp folder) is refused."""
    escaped = f"escaped-{uuid.uuid4().hex}.txt"
    fmu = _rezip(barc_fmu, tmp_path / "evil.fmu", lambda n, d: d)
    with zipfile.ZipFile(fmu, "a") as zf:
        zf.writestr(f"resources/../../{escaped}", "gotcha")
    with pytest.raises(InputError, match="unsafe path") as err:
        FMUPlant(fmu)
    assert err.value.file == str(fmu)
    assert not (Path(tempfile.gettempdir()) / escaped).exists()
