"""Where runs execute: in this process, in local worker processes (pebble), or on a Dask cluster.

Every executor runs the same `Task` and yields what its `finish` returns (default `Execute`: the `RunResult`;
the suite's task writes the run's files and makes its part of the report, returning the same record whichever
executor ran it): `task.run(scenario, context)` where the run executes, with the `RunContext` of that process
(the caller's for the inline executor, each worker's own otherwise), then `task.finish` in the same worker
(on Dask in the submitting process: results come back to it), and `task.failed` for a run that gave no result.
Scenarios are plain data (picklable).

Worker processes (`Workers`) are forked from a fork server that imported the bench and its blocks once
(`start_fork_server`: started early, it imports while the suite is loaded; forking this process instead would
copy whatever lock one of its threads holds at that moment, e.g. an import in progress, and deadlock the new
worker). Each worker keeps a run context for its life (its plants reset and reused between runs of the same
configuration, its TS models and racing lines; the suite's provenance) and is replaced after `RECYCLE_AFTER`
tasks, or when it crashed or was stopped; very short runs go several to a task (`Batches`). A run that crashes
its process (even a segfault inside an FMU) or exceeds the per-run timeout ends as `error`, its worker is
replaced and the others go on; on Dask the same (a timed-out run's worker is restarted by its nanny). Results
are the same whichever executor runs them: every random draw comes from the scenario.

Every executor honours a `Stop` (testbench.interrupt) the same way, without relying on one process per run:
once it is requested no new run starts (queued runs are cancelled), the runs in progress that finish before it
expires are yielded, then the rest are stopped and the iterator ends. With a `heartbeat`, the iterator yields
`None` whenever nothing finished for that long, so its caller can refresh progress and write files.
"""
from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import functools
import logging
import multiprocessing
import multiprocessing.forkserver
import os
import queue
import signal
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Protocol, Sequence

from testbench.context import RunContext
from testbench.interrupt import Stop, Stopped, ignore_in_worker

if TYPE_CHECKING:  # this module stays light to import: the fork server starts before the bench is imported
    from testbench.results import RunResult
    from testbench.scenario import Scenario

EXECUTORS = ("process", "inline", "dask")
DEFAULT_TIMEOUT_S = 900.0
RECYCLE_AFTER = 500
"""A worker process is replaced by a fresh fork after this many tasks (a run, or a batch of very short runs:
`BATCH_S`; bounds what leaks in FMUs or blocks)."""
Item = tuple[int, Any] | None


class Task(Protocol):
    """What every executor does with a scenario (picklable: it goes to the workers)."""

    def run(self, sc: Scenario, context: RunContext) -> Any:
        """Execute the run (in the worker, with its process's run context)."""

    def finish(self, sc: Scenario, result: Any) -> Any:
        """What the executor yields for a run `run` returned `result` for."""

    def failed(self, sc: Scenario, reason: str, context: RunContext) -> Any:
        """What the executor yields for a run that gave no result (its worker died, it timed out, ...)."""


class Execute:
    """The plain task: `execute_safely`, yielding its `RunResult` (with the trace)."""

    def run(self, sc: Scenario, context: RunContext) -> RunResult:
        from testbench.run import execute_safely

        return execute_safely(sc, context)

    def finish(self, sc: Scenario, result: Any) -> Any:
        return result

    def failed(self, sc: Scenario, reason: str, context: RunContext) -> RunResult:
        from testbench.run import failed

        return failed(sc, reason, context)


_worker = threading.local()


def worker_context() -> RunContext:
    """The run context of this worker process: the one `start_worker` made, else (a Dask worker) one per thread
    that keeps no idle plants (nothing closes them when a Dask worker exits)."""
    context = getattr(_worker, "context", None)
    if context is None or context.pid != os.getpid():
        context = _worker.context = RunContext(kept_plants=0)
    return context


def run_in_worker(task: Task, sc: Scenario) -> Any:
    """In a worker: one run, finished there."""
    return task.finish(sc, task.run(sc, worker_context()))


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def iter_results(scenarios: Sequence[Scenario], *, jobs: int = 1, executor: str = "process",
                 scheduler: str | None = None, timeout: float | None = DEFAULT_TIMEOUT_S, stop: Stop | None = None,
                 heartbeat: float | None = None, task: Task | None = None, workers: Workers | None = None,
                 context: RunContext | None = None) -> Iterator[Item]:
    """Yield (index, what `task.finish` returned) for every scenario as runs finish (in completion order); a
    run that could not finish (crash, timeout, lost worker) gives `task.failed`. With `stop`, only the runs that
    finished (see the module docstring); with `heartbeat` [s], `None` when nothing finished for that long (the
    inline executor cannot: its runs execute in the caller's thread). `workers`: the process executor's worker
    processes, when the caller keeps them (else `jobs` new ones for this call). `context`: the caller's run
    context (the inline executor's runs share it; failed runs are described with it), else a fresh one."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}")
    if context is None:
        with RunContext() as fresh:
            yield from iter_results(scenarios, jobs=jobs, executor=executor, scheduler=scheduler, timeout=timeout,
                                    stop=stop, heartbeat=heartbeat, task=task, workers=workers, context=fresh)
        return
    stop = stop or Stop()
    task = task or Execute()
    if executor == "inline":
        yield from _inline(scenarios, stop, task, context)
    elif executor == "process":
        if workers is None:
            with Workers(jobs, context.provenance) as own:
                yield from _pebble(scenarios, own, timeout, stop, heartbeat, task, context)
        else:
            yield from _pebble(scenarios, workers, timeout, stop, heartbeat, task, context)
    else:
        yield from _dask(scenarios, jobs, scheduler, timeout, stop, heartbeat, task, context)


def _longest_first(scenarios: Sequence[Scenario]) -> list[int]:
    """Submission order for workers: the longest simulated runs first, so no long run starts last (LPT)."""
    return sorted(range(len(scenarios)), key=lambda i: -scenarios[i].duration)


POLL_S = 0.1
"""How often a waiting executor looks at the `Stop` [s]: an interrupt is acted on within this time."""


def _inline(scenarios: Sequence[Scenario], stop: Stop, task: Task, context: RunContext) -> Iterator[Item]:
    for i, sc in enumerate(scenarios):
        if stop.requested:
            return
        try:
            with stop.interruptible():
                result = task.finish(sc, task.run(sc, context))
        except Stopped:
            return
        yield i, result


def start_fork_server() -> multiprocessing.context.BaseContext:
    """The context whose worker processes fork from a server that imported the bench once (`testbench.preload`);
    its first call starts the server (it lives as long as this process and starts with this process's
    environment). Call it early: the server imports while this process goes on."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["testbench.preload"])
    with _sigint_ignored():  # the server and its workers inherit it: a terminal's Ctrl-C is for the suite
        multiprocessing.forkserver.ensure_running()
    return ctx


def start_worker(provenance: Mapping[str, Any]) -> None:
    """Initializer of a worker process: signals as `ignore_in_worker` says, and its run context for the
    worker's life with the suite process's provenance (its idle plants closed when the worker exits normally:
    recycled or at the end of the suite; a killed worker's extracted files are in its suite's scratch folder,
    removed by the suite)."""
    from multiprocessing.util import Finalize

    ignore_in_worker()
    context = _worker.context = RunContext(provenance=provenance)
    Finalize(context, context.close, exitpriority=10)


def use_scratch(folder: Path) -> None:
    """In a worker: temporary files (extracted FMUs) in `folder`, which its suite removes, also after a killed
    worker."""
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    tempfile.tempdir = str(folder)


class WorkerDied(RuntimeError):
    """A worker process died while computing `fn(item)` in `Workers.map` (`reason`: its exit)."""

    def __init__(self, item: Any, reason: str) -> None:
        super().__init__(f"a worker process died ({reason})")
        self.item, self.reason = item, reason


class Workers:
    """The worker processes of a suite (pebble, forked from the fork server), kept from validating its scenarios
    to running them: what a worker imported and its run context serve both. Started on first use; `close()`
    ends them. `provenance`: the suite's, which the workers' results record (None: found when they start)."""

    def __init__(self, jobs: int, provenance: Mapping[str, Any] | None = None) -> None:
        self.jobs = max(1, jobs)
        self.provenance = provenance
        self._pool: Any = None

    @property
    def pool(self) -> Any:
        if self._pool is None:
            from pebble import ProcessPool

            if self.provenance is None:
                from testbench.provenance import process_provenance

                self.provenance = process_provenance()
            self._pool = ProcessPool(max_workers=self.jobs, max_tasks=RECYCLE_AFTER, initializer=start_worker,
                                     initargs=(dict(self.provenance),), context=start_fork_server())
        return self._pool

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """[fn(item) for item in items], computed in the workers; what `fn` raises is raised here, the first in
        item order (a worker that dies raises `WorkerDied`)."""
        from pebble import ProcessExpired

        futures = [self.pool.schedule(fn, (item,)) for item in items]
        try:
            out = []
            for item, future in zip(items, futures):
                try:
                    out.append(future.result())
                except ProcessExpired as exc:
                    raise WorkerDied(item, _exit_reason(exc.exitcode)) from None
            return out
        except BaseException:
            for future in futures:
                future.cancel()
            raise

    def close(self, now: bool = False) -> None:
        """End the workers: once they are idle, or (`now`) at once."""
        if self._pool is not None:
            self._pool.stop() if now else self._pool.close()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(now=kind is not None)


BATCH_S = 0.05
"""Very short runs go to a worker several at a time, about this much work per task [s]: one round trip (and one
scheduling and result message) per batch instead of per run. A run's cost is estimated from the finished runs
of its blocks (simulated steps x measured time per step, plus `RUN_OVERHEAD_S`); the first of each kind runs
alone."""
RUN_OVERHEAD_S = 0.005
"""A run's cost besides its simulation (building its blocks, metrics, writing its files) [s], for the estimate
(a rounded-up measurement: docs/performance.md)."""
AHEAD = 2
"""Tasks queued per worker beyond the one it runs (the rest wait here: they can still be batched or not sent)."""


def run_batch(task: Task, scenarios: Sequence[Scenario]) -> list[Any]:
    """In a worker: `run_in_worker` for each scenario of a batch, in order."""
    return [run_in_worker(task, sc) for sc in scenarios]


def _kind(sc: Scenario) -> str:
    """What a run's cost per step depends on: its plant and blocks' types."""
    return "|".join(map(str, (sc.fmu, sc.reference.get("type"), sc.estimator.get("type"),
                              sc.controller.get("type"), sc.step)))


class Batches:
    """The order runs are sent to the workers in: longest first, very short runs several per task (`BATCH_S`),
    estimated from the finished runs of the same kind (`learn`); runs of a batch that failed (`split`) go again
    one per task."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.scenarios = scenarios
        self.order = collections.deque(_longest_first(scenarios))
        self.alone: set[int] = set()
        self.per_step: dict[str, float] = {}

    def __bool__(self) -> bool:
        return bool(self.order)

    def cost(self, i: int) -> float | None:
        """The estimated cost of run i [s] (None: nothing of its kind has finished yet, or it must run alone)."""
        per_step = self.per_step.get(_kind(self.scenarios[i]))
        if per_step is None or i in self.alone:
            return None
        return self.scenarios[i].steps * per_step + RUN_OVERHEAD_S

    def next(self) -> list[int]:
        """The runs of the next task."""
        first = self.order.popleft()
        batch, work = [first], self.cost(first)
        kind = _kind(self.scenarios[first])
        while work is not None and self.order and _kind(self.scenarios[self.order[0]]) == kind:
            more = self.cost(self.order[0])
            if more is None or work + more > BATCH_S:
                break
            work += more
            batch.append(self.order.popleft())
        return batch

    def learn(self, i: int, result: Any) -> None:
        """A run finished: its simulation's wall time per step estimates its kind's."""
        record = getattr(result, "record", result)
        wall = getattr(record, "metrics", {}).get("wall_time_s")
        if isinstance(wall, (int, float)) and self.scenarios[i].steps:
            self.per_step[_kind(self.scenarios[i])] = wall / self.scenarios[i].steps

    def split(self, batch: list[int]) -> None:
        """A batch gave no results (its worker died, it timed out): its runs go next, one per task."""
        self.alone.update(batch)
        self.order.extendleft(reversed(batch))

    def clear(self) -> None:
        self.order.clear()


def _pebble(scenarios: Sequence[Scenario], workers: Workers, timeout: float | None, stop: Stop,
            heartbeat: float | None, task: Task, context: RunContext) -> Iterator[Item]:
    """Runs in worker processes: at most `AHEAD` tasks queued per worker, in the order of `Batches`. A batch
    whose worker died or that exceeded the timeout is run again one run per task, so the run that crashes or
    hangs is the only one reported as `error`."""
    from pebble import ProcessExpired

    order = Batches(scenarios)
    pool, jobs = workers.pool, workers.jobs
    finished: queue.SimpleQueue = queue.SimpleQueue()  # futures as they complete: O(1) per run, not O(N)
    pending: dict[Any, list[int]] = {}
    quiet_since = time.monotonic()
    cancelled = expired = False
    try:
        while order or pending:
            while order and not stop.requested and len(pending) < max(1, jobs) * (1 + AHEAD):
                batch = order.next()
                future = pool.schedule(run_batch, (task, [scenarios[i] for i in batch]), timeout=timeout)
                pending[future] = batch
                future.add_done_callback(finished.put)
            if stop.requested:
                order.clear()
                if not cancelled:  # queued runs never start
                    cancelled = True
                    for f in pending:
                        if not f.running():
                            f.cancel()
            if stop.expired and not expired:  # the runs in progress are stopped
                expired = True
                for f in pending:
                    f.cancel()
            done = _drain(finished, POLL_S)
            for future in done:
                batch = pending.pop(future)
                if future.cancelled():
                    continue
                try:
                    results = future.result()
                except Exception as exc:  # noqa: BLE001 - the worker died, timed out or failed
                    if len(batch) > 1 and not stop.requested:
                        order.split(batch)  # again, one run per task: only the faulty run fails
                        continue
                    if isinstance(exc, ProcessExpired) and stop.requested:
                        continue
                    yield batch[0], task.failed(scenarios[batch[0]], _failure(exc, timeout), context)
                    continue
                for i, result in zip(batch, results):
                    order.learn(i, result)
                    yield i, result
            if done:
                quiet_since = time.monotonic()
            elif heartbeat is not None and time.monotonic() - quiet_since >= heartbeat:
                quiet_since = time.monotonic()
                yield None
    finally:
        if pending:  # interrupted: stop the runs in progress
            workers.close(now=True)


def _failure(exc: BaseException, timeout: float | None) -> str:
    """Why a run's task gave no result."""
    from pebble import ProcessExpired

    if isinstance(exc, concurrent.futures.TimeoutError):
        return f"run exceeded the per-run timeout of {timeout:g} s; its worker was stopped"
    if isinstance(exc, ProcessExpired):
        return f"worker process died ({_exit_reason(exc.exitcode)}) while running this scenario"
    return f"worker failed: {type(exc).__name__}: {exc}"  # e.g. a result that cannot be sent back


def _drain(finished: queue.SimpleQueue, timeout: float) -> list[Any]:
    """What completed: waits up to `timeout` for the first, then takes whatever else is there."""
    try:
        done = [finished.get(timeout=timeout)]
    except queue.Empty:
        return []
    while True:
        try:
            done.append(finished.get_nowait())
        except queue.Empty:
            return done


ALLOWED_FAILURES = 1
"""On a local Dask cluster, a run whose worker died is retried this many times, then reported as `error`."""
TIMEOUT_POLL_S = 1.0
"""How often the Dask executor asks the workers how long their runs have been executing [s]."""


def require_dask() -> None:
    """Refuse `--executor dask` where dask.distributed is not installed (an InputError with the install command
    that fits this installation)."""
    import importlib.util

    from testbench.errors import InputError
    from testbench.resources import install_command

    try:
        found = importlib.util.find_spec("distributed") is not None
    except (ImportError, ValueError):  # a broken or blocked install
        found = False
    if not found:
        raise InputError(f"--executor dask needs dask.distributed, which is not installed: {install_command('dask')}")



def _dask(scenarios: Sequence[Scenario], jobs: int, scheduler: str | None, timeout: float | None, stop: Stop,
          heartbeat: float | None, task: Task, context: RunContext) -> Iterator[Item]:
    require_dask()
    import dask
    from distributed import Client, LocalCluster, as_completed

    from testbench.errors import InputError

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, ValueError) as exc:  # no scheduler there, or not an address
            raise InputError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
    else:  # a run whose worker dies is tried once more (a remote cluster's scheduler decides for itself)
        with _sigint_ignored(), dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
            cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        client = Client(cluster)
    try:
        order = _longest_first(scenarios)
        futures = client.map(functools.partial(run_on_dask, task), [scenarios[i] for i in order],
                             key=[f"testbench-{i}-{scenarios[i].name}" for i in order], pure=False, retries=0)
        index = {f.key: i for i, f in zip(order, futures)}
        pending = {f.key: f for f in futures}
        finished = as_completed(futures)
        quiet_since = checked = time.monotonic()
        cancelled_queue = False
        while pending:
            if stop.expired:
                client.cancel(list(pending.values()))
                if cluster is not None:  # our own workers: stop them now (a remote cluster's finish their task)
                    logging.getLogger("distributed").setLevel(logging.CRITICAL)  # no "lost worker" warnings
                    _kill_workers(cluster)
                return
            if stop.requested and not cancelled_queue:
                busy = {key for keys in client.processing().values() for key in keys}
                client.cancel([f for key, f in pending.items() if key not in busy])
                cancelled_queue = True
            if timeout is not None and time.monotonic() - checked >= TIMEOUT_POLL_S:
                checked = time.monotonic()
                for key in _timed_out(client, pending, timeout):
                    future = pending.pop(key)
                    if not stop.requested:
                        yield index[key], task.failed(scenarios[index[key]], f"run exceeded the per-run timeout "
                                                      f"of {timeout:g} s; its Dask worker was restarted", context)
                    future.release()
            batch = finished.next_batch(block=False) if finished.has_ready() else []
            for future in batch:
                if pending.pop(future.key, None) is None or future.cancelled():
                    continue  # timed out (reported already) or cancelled by the interrupt
                i = index[future.key]
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker (a crashed worker) or a lost connection
                    if not stop.requested:
                        yield i, task.failed(scenarios[i], f"dask task failed: {type(exc).__name__}: {exc}", context)
                    continue
                finally:
                    future.release()  # the cluster may forget it
                yield i, task.finish(scenarios[i], result)
            if batch:
                quiet_since = time.monotonic()
                continue
            if cancelled_queue:
                for key in [k for k, f in pending.items() if f.cancelled()]:
                    del pending[key]
            if heartbeat is not None and time.monotonic() - quiet_since >= heartbeat:
                quiet_since = time.monotonic()
                yield None
            time.sleep(POLL_S)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_on_dask(task: Task, sc: Scenario) -> Any:
    """On a Dask worker: one run, finished by the submitting process (`task.finish`)."""
    return task.run(sc, worker_context())


def _executing(dask_worker: Any) -> dict[str, float]:
    """On a Dask worker (through `Client.run`): how long each of its executing tasks has been running [s]."""
    now = time.time()
    return {str(ts.key): now - ts.start_time for ts in dask_worker.state.executing if ts.start_time is not None}


def _timed_out(client: Any, pending: dict[Any, Any], timeout: float) -> list[Any]:
    """The pending runs that have executed for longer than `timeout`: cancelled, and their workers restarted
    (a hung FMU never returns: only a new worker process frees the worker; the nanny starts it, and the
    scheduler gives the other runs it held to the workers again, not counted as failures)."""
    try:
        running = client.run(_executing, on_error="return")
    except Exception:  # noqa: BLE001 - a worker that went away meanwhile: look again next time
        return []
    late = {key: worker for worker, tasks in running.items() if isinstance(tasks, dict)
            for key, elapsed in tasks.items() if elapsed > timeout and key in pending}
    if late:
        client.cancel([pending[key] for key in late], force=True)
        try:
            client.restart_workers(sorted(set(late.values())), raise_for_error=False)
        except Exception:  # noqa: BLE001 - a worker without a nanny cannot be restarted: it stays busy
            logging.getLogger(__name__).warning("could not restart Dask worker(s) %s", sorted(set(late.values())))
    return list(late)


def _kill_workers(cluster: object) -> None:
    """End the worker processes of a local Dask cluster at once (Dask would give a running task seconds)."""
    for nanny in getattr(cluster, "workers", {}).values():
        pid = getattr(nanny, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


class _sigint_ignored:
    """SIGINT ignored while worker processes (or their fork server) start: they inherit that (a Ctrl-C in a
    terminal reaches the whole process group, and the suite, not a worker, decides what it does). A Ctrl-C in
    that moment is lost; the previous handler comes back afterwards."""

    def __enter__(self) -> None:
        self._main = threading.current_thread() is threading.main_thread()
        if self._main:
            self._previous = signal.signal(signal.SIGINT, signal.SIG_IGN)

    def __exit__(self, *exc: object) -> None:
        if self._main:
            signal.signal(signal.SIGINT, self._previous)
