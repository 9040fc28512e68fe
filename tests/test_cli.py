"""The command line as users and CI call it: exit status 0 / 1 / 2, one-line errors, no tracebacks."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "testbench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


GOOD = """\
duration: 1.0
plant:
  initial: {vx: 1.0}
reference:
  type: signals
  vx: 1.0
  omega: 0.2
controller: {type: pi}
criteria:
  rate_violations: {max: 0}
"""


def test_validate_ok_and_schema(tmp_path, barc_fmu):
    (tmp_path / "good.yaml").write_text(GOOD)
    done = cli("validate", str(tmp_path / "good.yaml"))
    assert done.returncode == 0 and "ok" in done.stdout
    schema = json.loads(cli("validate", "--schema").stdout)
    assert schema["title"] == "testbench scenario"


@pytest.mark.parametrize("edit, where, message", [
    (lambda t: t.replace("duration: 1.0", "duration: 1.0\nspeed: 3"), ":2 [speed]",
     "unknown key 'speed'; did you mean 'seed'?"),
    (lambda t: t.replace("duration: 1.0", "duraton: 1.0"), ":1 [duraton]",
     "unknown key 'duraton'; did you mean 'duration'?"),
    (lambda t: t.replace("{type: pi}", "{type: pid}"), ":8 [controller.type]",
     "unknown controller 'pid'; did you mean 'pi'?"),
    (lambda t: t.replace("{type: pi}", "{type: pi, kp_sped: 1}"), ":8 [controller.kp_sped]",
     "unknown setting 'kp_sped'; did you mean 'kp_speed'?"),
    (lambda t: t.replace("duration: 1.0", "duration: '1.0'"), ":1 [duration]", "'1.0' is not a number"),
    (lambda t: t.replace("  initial: {vx: 1.0}", "  initial: {vx: 1.0}\n  parameters: {mu: -0.1}"),
     ":4 [plant.parameters.mu]", ("rolling resistance coefficient (a deceleration mu*g, not tyre-road friction), "
                                  "must be >= 0 (got -0.1)")),
    (lambda t: t.replace("  omega: 0.2", "  omega: 0.2\n  a: 1"), ":4 [reference]", "channels"),
    (lambda t: t + "plant:\n  fmu: missing.fmu\n", ":11 [plant]", ""),
    (lambda t: t.replace("plant:\n", "plant:\n  mapping: {vx: speed}\n"), ":3 [plant.mapping.vx]", "speed"),
    (lambda t: t.replace("reference:", "reference: [\n"), ":", "YAML syntax error"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, barc_fmu, edit, where, message):
    path = tmp_path / "bad.yaml"
    path.write_text(edit(GOOD))
    for command in (("validate", str(path)), ("run", str(path), "--out", str(tmp_path / "out"))):
        done = cli(*command)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
        assert f"{path}{where}" in done.stderr and message in done.stderr, done.stderr


def test_run_exit_status_and_out_refusal(tmp_path, barc_fmu):
    (tmp_path / "good.yaml").write_text(GOOD)
    out = tmp_path / "out"
    done = cli("run", str(tmp_path / "good.yaml"), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "1 passed, 0 failed, 0 error" in done.stdout
    assert {p.name for p in out.iterdir()} >= {"summary.json", "junit.xml", "index.html", "good"}
    again = cli("run", str(tmp_path / "good.yaml"), "--out", str(out))
    assert again.returncode == 2 and again.stderr == (f"error: {out}: already holds results: use --resume to finish "
                                                      "that run, --overwrite to replace it, or choose another --out\n")
    (tmp_path / "good.yaml").write_text(GOOD.replace("max: 0", "max: -1"))
    failed = cli("run", str(tmp_path / "good.yaml"), "--out", str(out), "--overwrite")
    assert failed.returncode == 1 and "0 passed, 1 failed" in failed.stdout


def test_default_out_is_a_new_timestamped_folder(tmp_path, barc_fmu):
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "good.yaml").write_text(GOOD)
    assert cli("run", cwd=tmp_path).returncode == 0
    assert cli("run", cwd=tmp_path).returncode == 0
    runs = [p for p in (tmp_path / "reports").iterdir() if p.is_dir() and p.name != "latest"]
    assert len(runs) == 2 and (tmp_path / "reports" / "latest" / "summary.json").exists()
    assert (tmp_path / "reports" / "history.sqlite").is_file()  # the results root's history


def test_usage_errors_exit_2(tmp_path):
    assert cli("run", "--jobs").returncode == 2
    assert cli("frobnicate").returncode == 2
    missing = cli("run", "no/such/dir")
    assert missing.returncode == 2 and "no such file or folder" in missing.stderr
    (tmp_path / "good.yaml").write_text(GOOD)
    (tmp_path / "afile").write_text("x")
    for args, message in ((["--timeout", "0"], "error: --timeout must be a number of seconds > 0, got 0\n"),
                          (["--jobs", "0"], "error: --jobs must be at least 1\n"),
                          (["--out", str(tmp_path / "afile")],
                           f"error: {tmp_path / 'afile'}: --out must be a folder, this is a file\n"),
                          (["--executor", "dask", "--scheduler", "nowhere:port", "--out", str(tmp_path / "o")],
                           ("error: cannot reach the Dask scheduler 'nowhere:port': invalid literal for int() with "
                            "base 10: 'port'\n"))):
        done = cli("run", str(tmp_path / "good.yaml"), *args)
        assert done.returncode == 2 and done.stderr.endswith(message) and "Traceback" not in done.stderr
    for args in (["identify", "--settings", "no/such.yaml"], ["bench", "warp_speed"], ["validate"],
                 ["init", str(tmp_path / "afile")], ["validate", str(tmp_path / "afile")]):
        done = cli(*args, cwd=tmp_path)
        assert done.returncode == 2 and done.stderr.startswith("error: ") and "Traceback" not in done.stderr, args


def test_validate_and_run_default_to_scenarios_and_hint_at_init(tmp_path, barc_fmu):
    """Both commands work on ./scenarios/ by default; without one they say how to start (testbench init); a
    -k selection says how many runs it kept of how many."""
    for command in ("validate", "run"):
        done = cli(command, cwd=tmp_path)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert done.stderr == (f"error: no scenarios/ folder in the working folder ({tmp_path}): give scenario files "
                               "or folders, or write a starter suite with `testbench init DIR`\n")
    assert list(tmp_path.iterdir()) == []  # nothing made
    (tmp_path / "scenarios").mkdir()
    done = cli("validate", cwd=tmp_path)
    assert done.returncode == 2 and "no scenario files (*.yaml) in scenarios: add some, or write a starter suite " \
        "with `testbench init DIR`" in done.stderr, done.stderr
    mu = ", ".join(f"{0.01 * (i + 1):.2f}" for i in range(20))
    (tmp_path / "scenarios" / "s.yaml").write_text(f"name: s\nduration: 0.5\nsweep:\n  grid:\n"
                                                   f"    plant.parameters.mu: [{mu}]\n")
    done = cli("validate", cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.splitlines() == ["scenarios/s.yaml: ok (20 runs)",
                                                                 "1 file, 0 invalid, 20 runs"], done.stdout
    done = cli("run", "-k", "s--003 or s--007 or s--011", "--executor", "inline", "--out", "out", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "running 3 of 20 scenario runs (3 selected by -k/--tag) in this process; results in out" in done.stderr
    assert done.stdout.startswith("3 passed, 0 failed, 0 error")


@pytest.mark.parametrize("reader, status", [("head -1", (0, 141)), ("true", (141,))])
def test_a_closed_pipe_ends_quietly(reader, status):
    """`testbench validate --schema | head -1`: the reader leaves early (`true` before anything is written, so the
    write always fails; `head` after the first line, the rest may still fit the pipe): no traceback, and the
    SIGPIPE status when the write failed."""
    done = subprocess.run(f"{sys.executable} -m testbench validate --schema | {reader}; exit ${{PIPESTATUS[0]}}",
                          shell=True, executable="/bin/bash", cwd=REPO, capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.stderr == "" and done.returncode in status


def test_bench_help_lists_every_figure():
    from testbench.bench import FIGURES

    done = cli("bench", "--help")
    figures = done.stdout.split("figures:\n", 1)[1].splitlines()
    assert done.returncode == 0 and [line.split()[0] for line in figures] == list(FIGURES)
    assert "mpc_step_ms                  median and p99 of one TS-MPC call" in done.stdout


def test_fmu_build_and_check(tmp_path, barc_fmu):
    built = cli("fmu", "build", "--out", str(tmp_path / "B.fmu"))
    assert built.returncode == 0 and (tmp_path / "B.fmu").is_file()
    assert cli("fmu", "check", str(tmp_path / "B.fmu")).returncode == 0
    (tmp_path / "s.yaml").write_text(GOOD.replace("plant:\n", "plant:\n  parameters: {grip: 1.0}\n"))
    needs = cli("fmu", "check", str(tmp_path / "B.fmu"), "--scenario", str(tmp_path / "s.yaml"))
    assert needs.returncode == 1 and "grip" in needs.stdout
    (tmp_path / "junk.fmu").write_text("not a zip")
    for command in ("check", "info"):  # not an FMU, or no such file: bad input
        junk = cli("fmu", command, str(tmp_path / "junk.fmu"))
        assert junk.returncode == 2 and "not an FMU: not a zip file" in junk.stderr and "Traceback" not in junk.stderr
        missing = cli("fmu", command, str(tmp_path / "missing.fmu"))
        assert missing.returncode == 2 and "missing.fmu: no such file" in missing.stderr


def test_fmu_build_tells_bad_folders_from_compile_failures(tmp_path):
    not_a_source = cli("fmu", "build", str(tmp_path))
    assert not_a_source.returncode == 2 and "not an FMU source folder" in not_a_source.stderr
    from testbench.plant.build import builtin_fmus

    shutil.copytree(builtin_fmus()["PI_Controller"], tmp_path / "pi")
    (tmp_path / "pi" / "sources" / "pi_controller.c").write_text("#error broken on purpose\n")
    broken = cli("fmu", "build", str(tmp_path / "pi"), "--out", str(tmp_path / "pi.fmu"))
    assert broken.returncode == 1 and "broken on purpose" in broken.stderr and "Traceback" not in broken.stderr


def test_fmu_check_and_info_know_each_kind(tmp_path):
    for name, kind in (("BARC", "FMI 2.0 co-simulation"), ("BARC_FMI3", "FMI 3.0 co-simulation"),
                       ("PI_Controller", None)):
        done = cli("fmu", "check", name)
        if kind:
            assert done.returncode == 0 and done.stdout.strip() == f"{name}: ok ({kind})", done.stdout
        else:  # a controller is no plant
            assert done.returncode == 1 and "rejected: required variable 'vx'" in done.stdout
    me = cli("fmu", "check", "BARC_FMI3", "--interface", "model-exchange")
    assert me.returncode == 0 and me.stdout.strip() == "BARC_FMI3: ok (FMI 3.0 model-exchange)"
    hifi = cli("fmu", "check", "BARC_HiFi", "--interface", "model-exchange")
    assert hifi.returncode == 1 and "no model-exchange interface (the FMU has: co-simulation)" in hifi.stdout
    info = cli("fmu", "info", "BARC", "--ssv", str(tmp_path / "barc.ssv"))
    assert info.returncode == 0 and "FMI version: 2.0" in info.stdout
    assert "interfaces: co-simulation (BARC), model-exchange (BARC)" in info.stdout
    assert any(line.split()[:7] == ["mu", "parameter", "tunable", "Real", "0.1", "Rolling", "resistance"]
               for line in info.stdout.splitlines())
    assert "wrote 17 parameter(s)" in info.stdout and (tmp_path / "barc.ssv").is_file()


def test_fmu_check_hints_at_the_mapping_beside_the_fmu(tmp_path):
    from testbench.plant.build import build_fmu, builtin_fmus

    fmu = build_fmu(builtin_fmus()["BARC_HiFi"], tmp_path / "BARC_HiFi.fmu")
    shutil.copy(builtin_fmus()["BARC_HiFi"] / "mapping.yaml", tmp_path / "BARC_HiFi.mapping.yaml")
    done = cli("fmu", "check", str(fmu))
    assert done.returncode == 1 and done.stdout.count("rejected: required variable") == 5
    assert "hint: map the bench's signals to the FMU's names in a scenario's plant.mapping" in done.stdout
    assert "BARC_HiFi.mapping.yaml beside the FMU" in done.stdout and "--scenario SCENARIO" in done.stdout


def test_bench_prints_the_figures_as_json(tmp_path, barc_fmu):
    done = cli("bench", "fmu_step_us", "--out", str(tmp_path / "b.json"))
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert json.loads((tmp_path / "b.json").read_text()) == figures
    assert set(figures) == {"fmu_step_us", "cores"} and 0 < figures["fmu_step_us"]["median"] <= figures["fmu_step_us"]["p99"]
    assert figures["cores"] == len(os.sched_getaffinity(0))  # printed with every set of figures
    bad = cli("bench", "warp_speed")
    assert bad.returncode == 2 and "unknown figure" in bad.stderr


def test_version():
    from testbench import __version__

    done = cli("--version")
    assert done.returncode == 0 and done.stdout.strip() == f"testbench {__version__}"
    assert __version__[0].isdigit()


def test_init_writes_a_suite_that_validates(tmp_path, barc_fmu):
    done = cli("init", str(tmp_path / "mine"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    files = sorted(p.relative_to(tmp_path / "mine").as_posix() for p in (tmp_path / "mine").rglob("*") if p.is_file())
    assert "README.md" in files and "scenarios/paper_racing.yaml" in files and "scenarios/estimation/base.yaml" in files
    checked = cli("validate", "scenarios", cwd=tmp_path / "mine")
    assert checked.returncode == 0 and checked.stdout.count(": ok") == len([f for f in files if f.endswith(".yaml")])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    refused = cli("init", str(tmp_path / "full"), cwd=tmp_path)
    assert refused.returncode == 2 and "not an empty folder" in refused.stderr and "Traceback" not in refused.stderr


def test_fmu_build_and_check_by_builtin_name(tmp_path, barc_fmu):
    built = cli("fmu", "build", "BARC_HiFi")
    assert built.returncode == 0 and built.stdout.strip().endswith("BARC_HiFi.fmu")
    checked = cli("fmu", "check", "BARC_HiFi")  # its own mapping comes with the name
    assert checked.returncode == 0 and checked.stdout.strip() == "BARC_HiFi: ok (FMI 2.0 co-simulation)"
