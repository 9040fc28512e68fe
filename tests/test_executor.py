"""Parallel and distributed runs give the serial results; resume keeps what was computed; sweeps expand."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from scenarios_data import SWEEP

from testbench.context import RunContext
from testbench.executor import Execute, iter_results
from testbench.scenario import expand, load_scenario
from testbench.suite import run_suite
from testbench.trace import Trace


def runs():
    return expand(load_scenario(SWEEP))


def _by_name(results):
    return {r.scenario: r for _, r in results}


@pytest.mark.parametrize("executor, jobs", [("process", 2), ("process", 1)])
def test_workers_equal_inline(barc_fmu, executor, jobs):
    scs = runs()[:4]
    inline = _by_name(iter_results(scs, executor="inline"))
    other = _by_name(iter_results(scs, executor=executor, jobs=jobs))
    assert set(inline) == set(other)
    for name, r in inline.items():
        assert r.status == other[name].status == "passed"
        for col in ("vx", "vy", "omega", "X", "vx_meas", "delta", "a"):
            np.testing.assert_array_equal(r.trace[col], other[name].trace[col])


def test_dask_local_cluster_equals_inline(barc_fmu):
    pytest.importorskip("distributed")
    scs = runs()[:3]
    inline = _by_name(iter_results(scs, executor="inline"))
    dask = _by_name(iter_results(scs, executor="dask", jobs=2))
    for name, r in inline.items():
        np.testing.assert_array_equal(r.trace["vx"], dask[name].trace["vx"])
        assert r.metrics["rmse_vx"] == dask[name].metrics["rmse_vx"]


def test_resume_keeps_results_with_the_same_inputs(barc_fmu, tmp_path):
    scs = runs()[:3]
    first = run_suite(scs, tmp_path, executor="inline")
    (tmp_path / scs[2].name / "metrics.json").unlink()  # as if the suite was stopped before the last run
    stamp = {s.name: (tmp_path / s.name / "metrics.json").stat().st_mtime_ns for s in scs[:2]}
    again = run_suite(scs, tmp_path, executor="inline", resume=True)
    assert [r.status for r in again] == [r.status for r in first]
    assert {s.name: (tmp_path / s.name / "metrics.json").stat().st_mtime_ns for s in scs[:2]} == stamp
    assert (tmp_path / scs[2].name / "metrics.json").exists()
    # changed inputs are run again
    changed = [expand(load_scenario({**SWEEP, "duration": 1.0}))[0]]
    run_suite(changed, tmp_path, executor="inline", resume=True)
    assert json.loads((tmp_path / changed[0].name / "metrics.json").read_text())["metrics"]["steps"] == 30


DASK_MISSING = "dask.distributed is not installed (pip install -e '.[dask]'; the test extra has it)"


def test_dask_timeout_reports_the_hung_run_and_restarts_its_worker(tmp_path):
    """A hung FMU under Dask: its run is `error` after the timeout, its worker is restarted (the nanny starts
    a new one) and the other runs, also those queued behind it, finish."""
    pytest.importorskip("distributed", reason=DASK_MISSING)
    from fmus import FAULT_MODES, build_faulty_fmu

    fmu = build_faulty_fmu(tmp_path / "faulty")

    def run(name, mode):
        return load_scenario({"name": name, "duration": 2.0, "reference": {"type": "signals", "vx": 1.2},
                              "controller": {"type": "pi"},
                              "plant": {"fmu": str(fmu), "initial": {"vx": 1.0},
                                        "parameters": {"fault_mode": FAULT_MODES[mode], "fault_time": 0.5}}})

    scs = [run("hang", "hang"), *(run(f"ok{i}", "none") for i in range(4))]
    started = time.monotonic()
    results = _by_name(iter_results(scs, executor="dask", jobs=2, timeout=4.0))
    assert time.monotonic() - started < 120
    assert results["hang"].status == "error" and "per-run timeout of 4 s" in results["hang"].error
    assert "worker was restarted" in results["hang"].error
    assert [results[f"ok{i}"].status for i in range(4)] == ["passed"] * 4


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


CLUSTER_SUITE = """\
name: cluster
duration: 300.0
seed: 3
plant:
  initial: {vx: 1.0}
reference:
  type: signals
  vx: 1.3
  omega: {type: sine, amplitude: 0.5, frequency: 0.3}
controller: {type: pi}
sweep:
  grid:
    plant.parameters.mu: [0.06, 0.08, 0.10, 0.12]
  seeds: 2
"""


def test_external_dask_scheduler_and_workers_survive_a_lost_worker(barc_fmu, tmp_path):
    """`dask scheduler` and two `dask worker` processes on the loopback address, started as a cluster starts
    them; `testbench run --executor dask --scheduler ...` runs a sweep there; one worker (nanny and process) is
    killed in the middle: the run it held is retried on the other worker (or reported as error), none is
    lost, and the traces equal those of a run in one process."""
    pytest.importorskip("distributed", reason=DASK_MISSING)
    from distributed import Client

    (tmp_path / "cluster.yaml").write_text(CLUSTER_SUITE)  # ~0.5 s per run, 8 runs
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    quiet = {"cwd": tmp_path, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              **quiet)]
    try:
        with Client(address, timeout=60) as client:  # the scheduler is up
            procs += [subprocess.Popen([*dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--name",
                                        f"w{k}"], **quiet) for k in (1, 2)]
            client.wait_for_workers(2, timeout=60)
            w1 = next(a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w1")
            run = subprocess.Popen([sys.executable, "-m", "testbench", "run", "cluster.yaml", "--out", "out",
                                    "--executor", "dask", "--scheduler", address], cwd=tmp_path, text=True,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            lines, held = [], []
            for line in run.stderr:
                lines.append(line)
                if sum(1 for s in lines if s.startswith("[")) == 2:  # two runs done, more in progress
                    held = [key.split("-", 2)[2] for key in client.processing([w1])[w1]]
                    os.killpg(procs[1].pid, signal.SIGKILL)  # worker w1 and its nanny: a node dies
                    break
            rest = run.communicate(timeout=300)[1]
        text = "".join(lines) + rest
        assert held, f"w1 held no run when it was killed\n{text}"
        assert procs[1].wait(10) == -signal.SIGKILL
        assert run.returncode in (0, 1), text
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
    names = [sc.name for sc in runs_of(tmp_path / "cluster.yaml")]
    summary = {s["scenario"]: s for s in json.loads((tmp_path / "out" / "summary.json").read_text())}
    assert sorted(summary) == sorted(names), text  # none lost
    lost = [n for n, s in summary.items() if s["status"] == "error"]
    assert all("KilledWorker" in summary[n]["error"] for n in lost), text
    assert set(lost) <= set(held), text  # only what the killed worker held, if its retry failed too
    local = _by_name(iter_results(runs_of(tmp_path / "cluster.yaml"), executor="inline"))
    for name in set(names) - set(lost):
        remote = Trace.from_csv(tmp_path / "out" / name / "trace.csv")
        for col in ("vx", "vy", "omega", "X", "vx_meas", "delta", "a"):
            np.testing.assert_array_equal(remote[col], local[name].trace[col], err_msg=name)


def runs_of(path):
    return expand(load_scenario(path))


class PidAndStatus(Execute):
    """A task for the worker processes: which process ran the run, and how it ended."""

    def run(self, sc, context):
        return os.getpid(), str(super().run(sc, context).status)


def test_workers_are_recycled_and_replaced_after_a_crash(tmp_path, monkeypatch):
    """A worker runs RECYCLE_AFTER runs, then a fresh one takes over; a segfault ends only its own run and the
    next worker runs the rest."""
    import faulthandler

    from fmus import FAULT_MODES, build_faulty_fmu

    import testbench.executor as executor

    monkeypatch.setattr(executor, "RECYCLE_AFTER", 2)
    fmu = build_faulty_fmu(tmp_path / "faulty")

    def run(name, mode):
        return load_scenario({"name": name, "duration": 1.0, "reference": {"type": "signals", "vx": 1.2},
                              "controller": {"type": "pi"},
                              "plant": {"fmu": str(fmu), "initial": {"vx": 1.0},
                                        "parameters": {"fault_mode": FAULT_MODES[mode], "fault_time": 0.5}}})

    scs = [run("a", "none"), run("b", "none"), run("crash", "segfault"), *(run(n, "none") for n in "cde")]
    faulthandler.disable()  # no stack dump of the crashing worker
    try:
        out = dict(iter_results(scs, jobs=1, task=PidAndStatus()))
    finally:
        faulthandler.enable()
    crashed = out.pop(2)
    assert crashed.status == "error" and "SIGSEGV" in crashed.error
    assert all(status == "passed" for _, status in out.values())
    pids = [out[i][0] for i in sorted(out)]
    assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4]  # 2 runs per worker; a new one after the crash
    assert os.getpid() not in pids


def test_plants_reused_in_a_run_context_give_the_traces_of_new_ones(barc_fmu):
    """Within one run context a plant of the same configuration is reset and reused (its FMU is not extracted
    and instantiated again); the traces are those of a new plant per run, in any order."""
    from testbench.run import execute

    scs = runs()  # two friction values x two noise scales x two seeds
    fresh = {sc.name: execute(sc).trace for sc in scs}
    with RunContext() as context:
        reused = {sc.name: execute(sc, context).trace for sc in scs[::-1] + scs}
        assert len(context._idle) == 2  # one idle plant per friction value
    assert not context._idle  # closed with its context
    for name, trace in fresh.items():
        for col in trace.columns:
            if not col.endswith("_time_s"):
                np.testing.assert_array_equal(reused[name][col], trace[col], err_msg=f"{name} {col}")


def test_a_model_file_is_loaded_once_per_run_context_while_it_is_unchanged(tmp_path, barc_fmu):
    """The runs of one run context that read the same TS model file share one model and give the traces of
    runs that load it afresh (no block writes into it); a model file whose content changed is loaded again;
    two contexts never share a model."""
    import shutil

    from testbench.blocks import BlockContext
    from testbench.resources import shipped_model_path
    from testbench.run import execute

    model = tmp_path / "model.json"
    shutil.copy(shipped_model_path(), model)
    scs = [load_scenario({"name": f"ts{seed}", "duration": 1.0, "seed": seed, "model": str(model),
                          "plant": {"initial": {"vx": 1.0}}, "reference": {"type": "signals", "vx": 1.2},
                          "estimator": {"type": "ts-mhe"}, "controller": {"type": "ts-mpc"}, "noise": "paper"})
           for seed in (1, 2)]
    fresh = [execute(sc).trace for sc in scs]
    with RunContext() as context, RunContext() as other:
        shared = [execute(sc, context).trace for sc in scs[::-1]][::-1]
        first = BlockContext(model_path=model, run_context=context).model()
        assert BlockContext(model_path=model, run_context=context).model() is first
        assert BlockContext(model_path=model, run_context=other).model() is not first
        stat = model.stat()
        text = model.read_text()
        assert "\n " in text
        model.write_text(text.replace("\n ", " \n", 1))  # the same size and modification time, another content
        os.utime(model, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        assert BlockContext(model_path=model, run_context=context).model() is not first
    for a, b in zip(fresh, shared):
        for col in a.columns:
            if not col.endswith("_time_s") and not col.endswith("_us"):
                np.testing.assert_array_equal(a[col], b[col], err_msg=col)
    assert BlockContext(model_path=model).model() is not first  # a fresh context (the default): loaded again


def test_a_fresh_run_context_reloads_a_changed_model(tmp_path, barc_fmu):
    """A model file rewritten between two `run_scenario` calls: each call's fresh context loads the file as it
    is then (the stale-model case), and a context given to both loads it again once its content changed."""
    import shutil

    from testbench.resources import shipped_model_path
    from testbench.run import run_scenario

    model = tmp_path / "model.json"
    shutil.copy(shipped_model_path(), model)
    spec = {"name": "ts", "duration": 0.5, "model": str(model), "plant": {"initial": {"vx": 1.0}},
            "reference": {"type": "signals", "vx": 1.2}, "estimator": {"type": "ts-mhe"},
            "controller": {"type": "ts-mpc"}}
    before = run_scenario(spec)
    doc = json.loads(model.read_text())
    doc["subsystems"][0]["C"] = [c + 0.05 for c in doc["subsystems"][0]["C"]]  # another speed prediction
    model.write_text(json.dumps(doc))
    after = run_scenario(spec)
    assert before.meta["provenance"]["model"]["sha256"] != after.meta["provenance"]["model"]["sha256"]
    assert not np.array_equal(before.trace["delta"], after.trace["delta"])
    reference = load_scenario(spec)
    with RunContext() as context:
        again = run_scenario(spec, context=context)
        np.testing.assert_array_equal(again.trace["delta"], after.trace["delta"])
        shutil.copy(shipped_model_path(), model)
        np.testing.assert_array_equal(run_scenario(reference.data, context=context).trace["delta"],
                                      before.trace["delta"])


def test_very_short_runs_are_batched_long_ones_are_not():
    """Runs estimated (from finished runs of their kind) under BATCH_S go several per task; long runs, the first
    of a kind and the runs of a failed batch go one per task."""
    from testbench.executor import BATCH_S, RUN_OVERHEAD_S, Batches
    from testbench.results import RunRecord, Status

    short = expand(load_scenario({**SWEEP, "duration": 1.0, "sweep": {"grid": {"plant.parameters.mu": [0.1]},
                                                                      "seeds": 12}}))
    long = load_scenario({k: v for k, v in SWEEP.items() if k != "sweep"} | {"name": "long", "duration": 60.0})
    order = Batches([long, *short])
    assert order.next() == [0] and order.next() == [1]  # longest first; nothing of either kind known yet
    per_step = 1e-4  # 30 steps: 3 ms + the run overhead each
    order.learn(1, RunRecord("x", Status.PASSED, metrics={"wall_time_s": 30 * per_step}))
    fit = int(BATCH_S // (30 * per_step + RUN_OVERHEAD_S))
    first = order.next()
    assert first == list(range(2, 2 + fit)) and fit >= 2
    order.split(first)  # its worker died: its runs again, one per task
    assert [order.next() for _ in first] == [[i] for i in first]
    rest = order.next()
    assert rest == list(range(2 + fit, min(13, 2 + 2 * fit)))


def test_a_crash_inside_a_batch_ends_only_its_run(tmp_path):
    """Short runs batched together with one that segfaults: that run is `error`, every other run passes."""
    import faulthandler

    from fmus import FAULT_MODES, build_faulty_fmu

    fmu = build_faulty_fmu(tmp_path / "faulty")

    def run(name, mode):
        return load_scenario({"name": name, "duration": 1.0, "reference": {"type": "signals", "vx": 1.2},
                              "controller": {"type": "pi"},
                              "plant": {"fmu": str(fmu), "initial": {"vx": 1.0},
                                        "parameters": {"fault_mode": FAULT_MODES[mode], "fault_time": 0.5}}})

    scs = [run(f"ok{i}", "none") for i in range(12)]
    scs.insert(9, run("crash", "segfault"))
    faulthandler.disable()
    try:
        results = _by_name(iter_results(scs, jobs=1))
    finally:
        faulthandler.enable()
    assert results.pop("crash").status == "error"
    assert sorted(results) == sorted(f"ok{i}" for i in range(12))
    assert all(r.status == "passed" for r in results.values())


def test_importing_the_preload_outside_the_fork_server_keeps_the_exit_status():
    """`testbench.preload` makes the fork server exit without tearing down its imports; imported anywhere else
    it leaves the process's end alone (its exit status included)."""
    done = subprocess.run([sys.executable, "-c", "import testbench.preload; raise SystemExit(3)"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr


TIMING = ("wall_time_s", "realtime_factor", "time_ms_median", "time_ms_p99")


def _untimed(record: dict) -> str:
    """A metrics.json record without what depends on the wall clock, as JSON text (NaN equals NaN there)."""
    return json.dumps({**record, "metrics": {k: v for k, v in record["metrics"].items() if not k.endswith(TIMING)}},
                      sort_keys=True)


def _summary(folder):
    return [_untimed(r) for r in json.loads((folder / "summary.json").read_text())]


def _untimed_trace(path):
    """A trace.csv's rows as written, without the wall-clock columns."""
    import csv

    with open(path) as f:
        return [{k: v for k, v in row.items() if not k.endswith(("_time_s", "_us"))} for row in csv.DictReader(f)]


def test_the_three_executors_give_the_suite_the_same_results_and_files(barc_fmu, tmp_path):
    """The suite's one task (`SuiteRun`) on each executor, a run that fails to build among the others: the same
    records, the same files in every run's folder, the same traces and summary.json (wall-clock figures aside)."""
    pytest.importorskip("distributed", reason=DASK_MISSING)
    broken = load_scenario({**{k: v for k, v in SWEEP.items() if k != "sweep"}, "name": "broken",
                            "reference": {"type": "signals", "vx": {"type": "table", "file": "missing.csv"}}})
    scs = [*runs()[:3], broken]
    out = {}
    for executor in ("inline", "process", "dask"):
        folder = tmp_path / executor
        records = run_suite(scs, folder, executor=executor, jobs=2)
        out[executor] = folder, [_untimed(r.to_json()) for r in records]
    inline_folder, inline = out["inline"]
    assert [json.loads(r)["status"] for r in inline] == ["passed"] * 3 + ["error"]
    assert "missing.csv" in json.loads(inline[3])["error"]
    for executor in ("process", "dask"):
        folder, records = out[executor]
        assert records == inline, executor
        assert _summary(folder) == _summary(inline_folder), executor
        for sc in scs:
            assert sorted(p.name for p in (folder / sc.name).iterdir()) == \
                sorted(p.name for p in (inline_folder / sc.name).iterdir()), (executor, sc.name)
            if (inline_folder / sc.name / "trace.csv").exists():
                assert _untimed_trace(folder / sc.name / "trace.csv") == \
                    _untimed_trace(inline_folder / sc.name / "trace.csv"), (executor, sc.name)
        assert not (folder / ".running").exists()
