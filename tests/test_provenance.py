"""Where a result comes from: metrics.json's provenance, and an input hash that covers every file a run reads."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import subprocess
from pathlib import Path

import pytest

from scenarios_data import PI

from testbench.controller.mpc import MPCSettings
from testbench.plant.build import default_fmu_path
from testbench.provenance import process_provenance
from testbench.resources import shipped_model_path
from testbench.run import input_hash, run_scenario
from testbench.scenario import load_scenario
from testbench.suite import load_suite, run_suite
from testbench.version import VERSION

REPO = Path(__file__).resolve().parents[1]
TABLE = {"name": "table_run", "duration": 2.0, "seed": 3, "plant": {"initial": {"vx": 1.0}},
         "reference": {"type": "signals", "vx": {"type": "table", "file": "speed.csv"}, "omega": 0.2},
         "controller": {"type": "pi"}}


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_metrics_json_records_the_provenance(barc_fmu, tmp_path):
    spec = {**PI, "name": "mpc", "duration": 1.0, "estimator": {"type": "ts-mhe"},
            "controller": {"type": "ts-mpc", "horizon": 8}}
    run_scenario(spec, tmp_path)  # a fresh run context: this checkout's provenance as it is now
    prov = json.loads((tmp_path / "mpc" / "metrics.json").read_text())["provenance"]
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain"], cwd=REPO, capture_output=True, text=True).stdout.strip())
    assert prov["testbench_version"] == VERSION and prov["git_commit"] == commit and prov["git_dirty"] is dirty
    assert prov["python"] == platform.python_version() and prov["platform"] == platform.platform()
    assert prov["seed"] == PI["seed"]
    assert prov["fmu"] == {"file": "BARC.fmu", "sha256": sha256(default_fmu_path()), "model_identifier": "BARC",
                           "fmi_version": "2.0"}
    assert prov["model"] == {"file": "barc_ts.json", "sha256": sha256(shipped_model_path())}
    # effective settings: the scenario's values over every default of the block's settings dataclass
    assert prov["settings"]["controller"] == {"type": "ts-mpc",
                                              **json.loads(json.dumps(dataclasses.asdict(MPCSettings(horizon=8))))}
    assert prov["settings"]["estimator"]["type"] == "ts-mhe" and "horizon" in prov["settings"]["estimator"]
    assert prov["settings"]["reference"] == {"type": "signals", **{k: v for k, v in PI["reference"].items()
                                                                   if k != "type"}}


def test_no_git_checkout_means_null_commit(barc_fmu, monkeypatch):
    """The package's folder outside a git work tree (an installed wheel): commit and dirtiness are null."""
    import testbench.provenance as provenance

    assert process_provenance()["git_commit"] is not None  # this checkout's
    monkeypatch.setattr(provenance, "__file__", "/nonexistent/site-packages/testbench/provenance.py")
    assert provenance._checkout() == (None, None)
    assert process_provenance()["git_commit"] is None


def test_input_hash_covers_the_files_blocks_read(barc_fmu, tmp_path):
    """A table CSV is part of the hash: --resume reruns a run whose table changed, and keeps the others."""
    (tmp_path / "speed.csv").write_text("t,v\n0,1.0\n2,1.4\n")
    (tmp_path / "t.yaml").write_text(json.dumps(TABLE))
    (tmp_path / "pi.yaml").write_text(json.dumps(PI))
    before = input_hash(load_scenario(tmp_path / "t.yaml"))
    out = tmp_path / "out"
    run_suite(load_suite([tmp_path / "t.yaml", tmp_path / "pi.yaml"]), out, executor="inline")
    saved = json.loads((out / "table_run" / "metrics.json").read_text())
    assert saved["input_hash"] == before
    assert saved["provenance"]["files"] == [{"file": "speed.csv", "sha256": sha256(tmp_path / "speed.csv")}]
    assert saved["provenance"]["model"] is None  # a PI run reads no TS model
    (tmp_path / "speed.csv").write_text("t,v\n0,1.0\n2,1.5\n")
    assert input_hash(load_scenario(tmp_path / "t.yaml")) != before
    log = tmp_path / "log.txt"
    with log.open("w") as fh:
        run_suite(load_suite([tmp_path / "t.yaml", tmp_path / "pi.yaml"]), out, executor="inline", resume=True, log=fh)
    text = log.read_text()
    assert "[pi_short] kept (passed, same inputs)" in text and "[table_run] kept" not in text
    assert json.loads((out / "table_run" / "metrics.json").read_text())["input_hash"] != before


def test_track_files_are_read_through_the_context(barc_fmu, tmp_path):
    from testbench.blocks import BlockContext
    from testbench.reference.racing import racing_reference
    from testbench.reference.track import Track

    context = BlockContext()
    racing_reference({"type": "racing", "track": "oval"}, context)
    assert context.files == [Track.find("oval").resolve()]


def test_a_run_records_its_run_contexts_provenance(barc_fmu):
    """The provenance a run records is its run context's (a worker's is the suite's, given when it starts), not
    found again by the run."""
    from testbench.context import RunContext

    given = {**process_provenance(), "git_commit": "0" * 40, "git_dirty": False}
    with RunContext(provenance=given) as context:
        prov = run_scenario({**PI, "duration": 0.2}, context=context).meta["provenance"]
    assert {k: prov[k] for k in given} == given


def test_the_input_hash_uses_the_files_noted_while_validating(barc_fmu, tmp_path, monkeypatch):
    """`load_suite` notes in its run context the files each loop's blocks read; with that context a run's input
    hash (`--resume`) builds no loop again, and equals the hash its run records; without it the loop is built."""
    import testbench.loop as loop
    from testbench.context import RunContext
    from testbench.loop import build_spec

    (tmp_path / "speed.csv").write_text("t,v\n0,1.0\n2,1.4\n")
    (tmp_path / "t.yaml").write_text(json.dumps(TABLE))
    with RunContext() as context:
        [sc] = load_suite([tmp_path / "t.yaml"], context=context)
        assert context.files(build_spec(sc)) == ((tmp_path / "speed.csv").resolve(),)
        recorded = run_scenario(tmp_path / "t.yaml").meta["input_hash"]

        def no_second_loop(*args, **kwargs):
            raise AssertionError("a loop was built to learn the files read")

        monkeypatch.setattr(loop, "build_loop", no_second_loop)
        assert input_hash(sc, context) == recorded
        with pytest.raises(AssertionError, match="a loop was built"):
            input_hash(sc, RunContext())
