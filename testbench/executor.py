"""Where runs execute: in this process, in local worker processes (pebble), or on a Dask cluster.

Tasks are plain data (a `Scenario`, picklable); each worker builds its own FMU instance. With worker processes a
run that crashes its process (even a segfault inside an FMU) or exceeds the per-run timeout ends as `error` and
the others go on. Results are the same whichever executor runs them: every random draw comes from the scenario.

Every executor honours a `Stop` (testbench.interrupt) the same way, without relying on one process per run:
once it is requested no new run starts (queued runs are cancelled), the runs in progress that finish before it
expires are yielded, then the rest are stopped and the iterator ends. With a `heartbeat`, the iterator yields
`None` whenever nothing finished for that long, so its caller can refresh progress and write files.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import os
import signal
import threading
import time
from typing import Iterator, Sequence

from testbench.interrupt import Stop, Stopped, ignore_in_worker
from testbench.results import RunResult
from testbench.run import execute_safely, failed
from testbench.scenario import Scenario

EXECUTORS = ("process", "inline", "dask")
DEFAULT_TIMEOUT_S = 900.0
Item = tuple[int, RunResult] | None


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def iter_results(scenarios: Sequence[Scenario], *, jobs: int = 1, executor: str = "process",
                 scheduler: str | None = None, timeout: float | None = DEFAULT_TIMEOUT_S, stop: Stop | None = None,
                 heartbeat: float | None = None) -> Iterator[Item]:
    """Yield (index, result) for every scenario as runs finish (in completion order); with `stop`, only the
    runs that finished (see the module docstring); with `heartbeat` [s], `None` when nothing finished for that
    long (the inline executor cannot: its runs execute in the caller's thread)."""
    stop = stop or Stop()
    if executor == "inline":
        yield from _inline(scenarios, stop)
    elif executor == "process":
        yield from _pebble(scenarios, jobs, timeout, stop, heartbeat)
    elif executor == "dask":
        yield from _dask(scenarios, jobs, scheduler, stop, heartbeat)
    else:
        raise ValueError(f"unknown executor {executor!r}")


def _longest_first(scenarios: Sequence[Scenario]) -> list[int]:
    """Submission order for workers: the longest simulated runs first, so no long run starts last (LPT)."""
    return sorted(range(len(scenarios)), key=lambda i: -scenarios[i].duration)


POLL_S = 0.1
"""How often a waiting executor looks at the `Stop` [s]: an interrupt is acted on within this time."""


def _inline(scenarios: Sequence[Scenario], stop: Stop) -> Iterator[Item]:
    for i, sc in enumerate(scenarios):
        if stop.requested:
            return
        try:
            with stop.interruptible():
                result = execute_safely(sc)
        except Stopped:
            return
        yield i, result


def _pebble(scenarios: Sequence[Scenario], jobs: int, timeout: float | None, stop: Stop,
            heartbeat: float | None) -> Iterator[Item]:
    from pebble import ProcessExpired, ProcessPool

    with ProcessPool(max_workers=max(1, jobs), max_tasks=0, initializer=ignore_in_worker) as pool:
        futures = {pool.schedule(execute_safely, (scenarios[i],), timeout=timeout): i
                   for i in _longest_first(scenarios)}
        pending = set(futures)
        quiet_since = time.monotonic()
        try:
            while pending:
                if stop.requested:
                    for f in pending:  # queued runs never start; running ones are stopped once the stop expires
                        if stop.expired or not f.running():
                            f.cancel()
                done, pending = concurrent.futures.wait(pending, timeout=POLL_S,
                                                        return_when=concurrent.futures.FIRST_COMPLETED)
                for future in done:
                    if future.cancelled():
                        continue
                    i = futures[future]
                    sc = scenarios[i]
                    try:
                        yield i, future.result()
                    except concurrent.futures.TimeoutError:
                        yield i, failed(sc, f"run exceeded the per-run timeout of {timeout:g} s; its worker was stopped")
                    except ProcessExpired as exc:
                        if not stop.requested:
                            yield i, failed(sc, f"worker process died ({_exit_reason(exc.exitcode)}) while running "
                                            "this scenario")
                    except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be sent back
                        yield i, failed(sc, f"worker failed: {type(exc).__name__}: {exc}")
                if done:
                    quiet_since = time.monotonic()
                elif heartbeat is not None and time.monotonic() - quiet_since >= heartbeat:
                    quiet_since = time.monotonic()
                    yield None
        finally:
            if pending:
                pool.stop()


def _dask(scenarios: Sequence[Scenario], jobs: int, scheduler: str | None, stop: Stop,
          heartbeat: float | None) -> Iterator[Item]:
    from testbench.errors import InputError

    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError("--executor dask needs dask.distributed: pip install -e '.[dask]'") from None
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, ValueError) as exc:  # no scheduler there, or not an address
            raise InputError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
    else:
        with _sigint_ignored():
            cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        client = Client(cluster)
    try:
        order = _longest_first(scenarios)
        futures = client.map(execute_safely, [scenarios[i] for i in order],
                             key=[f"testbench-{i}-{scenarios[i].name}" for i in order], pure=False, retries=0)
        index = {f.key: i for i, f in zip(order, futures)}
        pending = {f.key: f for f in futures}
        finished = as_completed(futures)
        quiet_since = time.monotonic()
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
            batch = finished.next_batch(block=False) if finished.has_ready() else []
            for future in batch:
                pending.pop(future.key, None)
                if future.cancelled():
                    continue
                i = index[future.key]
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker (a crashed worker) or a lost connection
                    if not stop.requested:
                        yield i, failed(scenarios[i], f"dask task failed: {type(exc).__name__}: {exc}")
                    continue
                finally:
                    future.release()  # the cluster may forget it
                yield i, result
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


def _kill_workers(cluster: object) -> None:
    """End the worker processes of a local Dask cluster at once (Dask would give a running task seconds)."""
    for nanny in getattr(cluster, "workers", {}).values():
        pid = getattr(nanny, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


class _sigint_ignored:
    """SIGINT ignored while the local cluster's worker processes start: they inherit that (a Ctrl-C in a terminal
    reaches the whole process group, and the suite, not a worker, decides what it does). A Ctrl-C in that
    second is lost; the previous handler comes back afterwards."""

    def __enter__(self) -> None:
        self._main = threading.current_thread() is threading.main_thread()
        if self._main:
            self._previous = signal.signal(signal.SIGINT, signal.SIG_IGN)

    def __exit__(self, *exc: object) -> None:
        if self._main:
            signal.signal(signal.SIGINT, self._previous)
