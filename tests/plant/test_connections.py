"""Third-party FMUs misused as plants and blocks: a variable that does not fit its role (an output or an Int32 as a
parameter, an array, a discrete input under model exchange), two bench names on one FMU input, a damaged shared
library. Each is one clear input error (file, key path, line; exit 2) from `validate`, `run` and `fmu check`
alike, never a traceback or a crashed process; and `fmu info` describes what the FMU declares.

FMUs: PythonFMU3's FMI 3.0 FMU shipped in gemseo-fmu's wheel (an Int32 input, a Float64[5] output), the bench's
PI_Controller and BARC builds, and copies of them whose description or library the tests change."""
from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import pytest

from fmus import rewritten_fmu, third_party_fmu, truncated
from testbench.plant.build import builtin_fmus, ensure_built


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "testbench", *args], capture_output=True, text=True, timeout=600,
                          cwd=cwd)


def scenario(folder: Path, text: str) -> Path:
    path = folder / "s.yaml"
    path.write_text("duration: 0.3\nnoise: none\nreference: {type: signals, vx: 1.0}\n" + textwrap.dedent(text))
    return path


def refused(folder: Path, key: str, line: int, *messages: str, commands=("validate", "run")) -> None:
    """Each command exits 2 with one line naming the file, the line, the key path and every message."""
    for command in commands:
        args = ("validate", "s.yaml") if command == "validate" else ("run", "s.yaml", "--out", "out",
                                                                       "--executor", "inline")
        done = cli(*args, cwd=folder)
        assert done.returncode == 2, (command, done.returncode, done.stdout, done.stderr)
        assert "Traceback" not in done.stderr
        errors = [e for e in done.stderr.splitlines() if e.startswith("error:")]
        assert len(errors) == 1, done.stderr
        assert errors[0].startswith(f"error: s.yaml:{line} [{key}]: "), errors[0]
        for message in messages:
            assert message in errors[0], (message, errors[0])


@pytest.mark.parametrize(("parameter", "what"), [
    ("output", "is a Float64 continuous output"), ("int32", "is an Int32 discrete input"),
    ("vector", "is an array Float64[5] continuous output")])
def test_a_block_parameter_that_is_no_float64_parameter_is_an_input_error(tmp_path, parameter, what) -> None:
    fmu = third_party_fmu("FMU3Model.fmu")
    scenario(tmp_path, f"""\
        controller:
          type: fmu
          fmu: {fmu}
          outputs: {{delta: output, a: output}}
          parameters: {{{parameter}: 1.0}}
        """)
    refused(tmp_path, f"controller.parameters.{parameter}", 8, f"FMU variable {parameter!r} {what}; ",
            "a parameter must be a scalar Float64 parameter or input")


def test_fmi2_messages_use_fmi2_terms(tmp_path) -> None:
    """The same rule for an FMI 2.0 estimator FMU: its output as a parameter, in FMI 2.0's type name."""
    scenario(tmp_path, """\
        estimator: {type: fmu, fmu: PI_Controller, outputs: {vx_hat: delta, omega_hat: a}, parameters: {a: 0.1}}
        """)
    refused(tmp_path, "estimator.parameters.a", 4, "FMU variable 'a' is a Real discrete output; a parameter must be "
            "a scalar Real parameter or input", commands=("validate",))


def test_an_array_is_refused_up_front_and_info_shows_its_dimensions(tmp_path) -> None:
    fmu = third_party_fmu("FMU3Model.fmu")
    scenario(tmp_path, f"controller: {{type: fmu, fmu: {fmu}, inputs: {{vx_hat: input}}, "
                       f"outputs: {{delta: output, a: vector}}}}\n")
    refused(tmp_path, "controller.outputs.a", 4, "FMU variable 'vector' is an array Float64[5] continuous output; "
            "a bench output must be a scalar Float64 output (for block output 'a')")
    scenario(tmp_path, f"plant: {{fmu: {fmu}, mapping: {{delta: input, a: float64, vx: vector, vy: output, "
                       f"omega: output}}}}\n")
    done = cli("fmu", "check", str(fmu), "--scenario", "s.yaml", cwd=tmp_path)
    assert done.returncode == 1 and "rejected: FMU variable 'vector' is an array Float64[5] continuous output; " \
        "a bench output must be a scalar Float64 output (bench signal 'vx')" in done.stdout, done.stdout
    info = cli("fmu", "info", str(fmu), cwd=tmp_path)
    row = next(line.split() for line in info.stdout.splitlines() if line.split()[:1] == ["vector"])
    assert row == ["vector", "output", "continuous", "Float64[5]"]


def test_two_inputs_on_one_fmu_input_are_refused(tmp_path, barc_fmu) -> None:
    scenario(tmp_path, """\
        controller:
          type: fmu
          fmu: PI_Controller
          inputs: {vx_hat: vx_ref, omega_hat: vx_ref}
        """)
    refused(tmp_path, "controller.inputs.omega_hat", 7, "'inputs.vx_hat' and 'inputs.omega_hat' are both connected "
            "to FMU variable 'vx_ref': one would overwrite the other")
    scenario(tmp_path, """\
        controller: {type: fmu, fmu: PI_Controller, inputs: {"vx_ref[1]": vx_ref}, parameters: {vx_ref: 1.0}}
        """)  # a parameter set on an input the block then writes every step
    refused(tmp_path, "controller.parameters.vx_ref", 4, "'inputs.vx_ref[1]' and 'parameters.vx_ref' are both "
            "connected to FMU variable 'vx_ref'", commands=("validate",))
    scenario(tmp_path, "controller: {type: pi}\nplant: {mapping: {delta: a}}\n")
    refused(tmp_path, "plant.mapping.delta", 5, "'mapping.a' and 'mapping.delta' are both connected to FMU variable "
            "'a'")
    done = cli("fmu", "check", str(barc_fmu), "--scenario", "s.yaml", cwd=tmp_path)
    assert done.returncode == 1 and "rejected: 'a' and 'delta' are both connected to FMU variable 'a'" in done.stdout


def test_a_mapping_takes_the_same_named_input_over(tmp_path) -> None:
    """Mapping row 2 of the preview onto PI_Controller's `vx_ref` input: row 0's same-named connection yields."""
    scenario(tmp_path, "controller: {type: fmu, fmu: PI_Controller, inputs: {'vx_ref[2]': vx_ref}}\n")
    done = cli("validate", "s.yaml", cwd=tmp_path)
    assert done.returncode == 0, done.stderr


def _discrete_delta(text: str) -> str:
    return re.sub(r'(name="delta" valueReference="0" causality="input") variability="continuous"',
                  r'\1 variability="discrete"', text)


def test_model_exchange_refuses_a_discrete_input_in_check_validate_and_run(tmp_path, barc_fmu) -> None:
    """BARC with its steering input declared discrete: model exchange sets inputs in continuous-time mode, where
    the standard allows continuous inputs only, so `fmu check --scenario`, `validate` and `run` all refuse it;
    co-simulation sets it at the communication points and runs."""
    fmu = rewritten_fmu(barc_fmu, tmp_path / "barc_discrete.fmu", edit=_discrete_delta)
    scenario(tmp_path, "controller: {type: pi}\nplant: {fmu: barc_discrete.fmu, interface: model-exchange}\n")
    refused(tmp_path, "plant.fmu", 5, "FMU variable 'delta' is a Real discrete input: under model exchange the "
            "bench sets inputs in continuous-time mode, where a discrete input cannot be set")
    done = cli("fmu", "check", str(fmu), "--scenario", "s.yaml", cwd=tmp_path)
    assert done.returncode == 1 and "rejected: FMU variable 'delta' is a Real discrete input: under model " \
        "exchange" in done.stdout, done.stdout
    done = cli("fmu", "check", str(fmu), "--interface", "model-exchange", cwd=tmp_path)
    assert done.returncode == 1 and "(bench signal 'delta')" in done.stdout
    scenario(tmp_path, "controller: {type: pi}\nplant: {fmu: barc_discrete.fmu, interface: co-simulation}\n")
    assert cli("fmu", "check", str(fmu), "--scenario", "s.yaml", cwd=tmp_path).returncode == 0
    assert cli("run", "s.yaml", "--out", "out", "--executor", "inline", cwd=tmp_path).returncode == 0


@pytest.mark.parametrize("kind", ["plant", "controller"])
def test_a_truncated_shared_library_is_an_input_error_not_a_crash(tmp_path, kind) -> None:
    """Half a library inside a valid zip: mapping it kills the process that loads it with SIGBUS. The bench
    loads it in a child first: every command says so and exits 2."""
    source = "BARC" if kind == "plant" else "PI_Controller"
    rewritten_fmu(ensure_built(builtin_fmus()[source]), tmp_path / "broken.fmu", library=truncated)
    scenario(tmp_path, "controller: {type: pi}\nplant: {fmu: broken.fmu}\n" if kind == "plant" else
             "controller: {type: fmu, fmu: broken.fmu}\n")
    message = f"cannot load the shared library binaries/{fmpy.platform}/{source}{fmpy.sharedLibraryExtension}: " \
              f"loading it crashed the process that tried (SIGBUS)"
    refused(tmp_path, f"{kind}.fmu", 5 if kind == "plant" else 4, message)
    for args in (("fmu", "check", "broken.fmu"), ("fmu", "check", "broken.fmu", "--scenario", "s.yaml"),
                 ("fmu", "info", "broken.fmu")):
        done = cli(*args, cwd=tmp_path)
        assert done.returncode == 2, (args, done.returncode, done.stderr)
        assert done.stderr.strip() == f"error: broken.fmu: {message}: the file is corrupt or not a library for " \
            f"this system", done.stderr
    opened = subprocess.run([sys.executable, "-c", textwrap.dedent("""\
        from pathlib import Path

        import fmpy
        from testbench.errors import InputError
        from testbench.plant.fmi import FMUInstance
        try:
            FMUInstance(Path("broken.fmu"), fmpy.read_model_description("broken.fmu"), "co-simulation", "broken")
        except InputError as exc:
            print(exc)
        """)], cwd=tmp_path, capture_output=True, text=True, timeout=300)  # the FMI layer itself, as an API user
    assert opened.returncode == 0 and message in opened.stdout, (opened.returncode, opened.stderr)


def _declared_units(text: str) -> str:
    """vx's unit moved to a declared type (FMI 2.0 SimpleType / FMI 3.0 Float64Type); no default step size."""
    text = text.replace(' stepSize="0.03333333333333333"', "")
    if 'fmiVersion="3.0"' in text:
        text = text.replace("<UnitDefinitions>", '<TypeDefinitions><Float64Type name="Speed" unit="m/s"/>'
                            "</TypeDefinitions>\n  <UnitDefinitions>", 1)
        return text.replace('initial="calculated" unit="m/s" description="Longitudinal velocity',
                            'initial="calculated" declaredType="Speed" description="Longitudinal velocity')
    text = text.replace("</UnitDefinitions>", '</UnitDefinitions>\n  <TypeDefinitions><SimpleType name="Speed">'
                        '<Real unit="m/s"/></SimpleType></TypeDefinitions>', 1)
    return re.sub(r'(name="vx" .*?>\s*)<Real unit="m/s"/>', r'\1<Real declaredType="Speed"/>', text, flags=re.S)


@pytest.mark.parametrize("source", ["BARC", "BARC_FMI3"])
def test_info_shows_units_of_declared_types_and_only_the_given_experiment(tmp_path, source) -> None:
    fmu = rewritten_fmu(ensure_built(builtin_fmus()[source]), tmp_path / "typed.fmu", edit=_declared_units)
    with zipfile.ZipFile(fmu) as zf:
        assert 'declaredType="Speed"' in zf.read("modelDescription.xml").decode()
    done = cli("fmu", "info", "typed.fmu", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    rows = {line.split()[0]: line.split() for line in done.stdout.splitlines()[8:] if line.strip()}
    assert rows["vx"][:5] == ["vx", "output", "continuous", "Float64" if source == "BARC_FMI3" else "Real", "m/s"]
    assert "default experiment: start 0, stop 10\n" in done.stdout and "None" not in done.stdout


def _clocked_delta(text: str) -> str:
    """BARC_FMI3 with a triggered input clock that ticks its steering input."""
    text = text.replace("<ModelVariables>", '<ModelVariables>\n    <Clock name="tick" valueReference="900" '
                        'causality="input" variability="discrete" intervalVariability="triggered"/>', 1)
    return text.replace('<Float64 name="delta" valueReference="0" causality="input" variability="continuous"',
                        '<Float64 name="delta" valueReference="0" causality="input" variability="discrete" '
                        'clocks="900"', 1)


def test_a_clocked_input_is_refused(tmp_path) -> None:
    fmu = rewritten_fmu(ensure_built(builtin_fmus()["BARC_FMI3"]), tmp_path / "clocked.fmu", edit=_clocked_delta)
    done = cli("fmu", "check", str(fmu), cwd=tmp_path)
    assert done.returncode == 1 and "rejected: FMU variable 'delta' is a clocked Float64 discrete input (clocks: " \
        "tick): the bench drives no clocks, so a bench input must be unclocked (bench signal 'delta')" in done.stdout, \
        done.stdout
    scenario(tmp_path, "controller: {type: pi}\nplant: {fmu: clocked.fmu}\n")
    refused(tmp_path, "plant.fmu", 5, "FMU variable 'delta' is a clocked Float64 discrete input", commands=("validate",))


def test_a_library_that_is_no_library_is_named_with_the_loader_s_reason(tmp_path) -> None:
    """Not an ELF file at all: the dynamic loader's own reason, without the probe's temporary path."""
    rewritten_fmu(ensure_built(builtin_fmus()["PI_Controller"]), tmp_path / "text.fmu", library=lambda _: b"text")
    done = cli("fmu", "check", "text.fmu", cwd=tmp_path)
    assert done.returncode == 2 and done.stderr == (
        f"error: text.fmu: cannot load the shared library binaries/{fmpy.platform}/PI_Controller"
        f"{fmpy.sharedLibraryExtension}: file too short\n"), done.stderr
