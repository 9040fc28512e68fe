"""Where runs execute: in this process, in local worker processes (pebble), or on a Dask cluster.

Tasks are plain data (a `Scenario`, picklable); each worker builds its own FMU instance. With worker processes a
run that crashes its process (even a segfault inside an FMU) or exceeds the per-run timeout ends as `error` and
the others go on. Results are the same whichever executor runs them: every random draw comes from the scenario.
"""
from __future__ import annotations

import concurrent.futures
import signal
from typing import Iterator, Sequence

from testbench.results import RunResult
from testbench.run import execute_safely, failed
from testbench.scenario import Scenario

EXECUTORS = ("process", "inline", "dask")
DEFAULT_TIMEOUT_S = 900.0


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def iter_results(scenarios: Sequence[Scenario], *, jobs: int = 1, executor: str = "process",
                 scheduler: str | None = None, timeout: float | None = DEFAULT_TIMEOUT_S
                 ) -> Iterator[tuple[int, RunResult]]:
    """Yield (index, result) for every scenario as runs finish (in completion order)."""
    if executor == "inline":
        for i, sc in enumerate(scenarios):
            yield i, execute_safely(sc)
    elif executor == "process":
        yield from _pebble(scenarios, jobs, timeout)
    elif executor == "dask":
        yield from _dask(scenarios, jobs, scheduler)
    else:
        raise ValueError(f"unknown executor {executor!r}")


def _longest_first(scenarios: Sequence[Scenario]) -> list[int]:
    """Submission order for workers: the longest simulated runs first, so no long run starts last (LPT)."""
    return sorted(range(len(scenarios)), key=lambda i: -scenarios[i].duration)


def _pebble(scenarios: Sequence[Scenario], jobs: int, timeout: float | None) -> Iterator[tuple[int, RunResult]]:
    from pebble import ProcessExpired, ProcessPool

    with ProcessPool(max_workers=max(1, jobs), max_tasks=0) as pool:
        futures = {pool.schedule(execute_safely, (scenarios[i],), timeout=timeout): i
                   for i in _longest_first(scenarios)}
        for future in concurrent.futures.as_completed(futures):
            i = futures[future]
            sc = scenarios[i]
            try:
                yield i, future.result()
            except concurrent.futures.TimeoutError:
                yield i, failed(sc, f"run exceeded the per-run timeout of {timeout:g} s; its worker was stopped")
            except ProcessExpired as exc:
                yield i, failed(sc, f"worker process died ({_exit_reason(exc.exitcode)}) while running this scenario")
            except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be sent back
                yield i, failed(sc, f"worker failed: {type(exc).__name__}: {exc}")


def _dask(scenarios: Sequence[Scenario], jobs: int, scheduler: str | None) -> Iterator[tuple[int, RunResult]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        from testbench.errors import InputError

        raise InputError("--executor dask needs dask.distributed: pip install -e '.[dask]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        order = _longest_first(scenarios)
        futures = client.map(execute_safely, [scenarios[i] for i in order],
                             key=[f"testbench-{i}-{scenarios[i].name}" for i in order], pure=False, retries=0)
        index = {f.key: i for i, f in zip(order, futures)}
        for future in as_completed(futures):
            i = index[future.key]
            try:
                yield i, future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker (a crashed worker) or a lost connection
                yield i, failed(scenarios[i], f"dask task failed: {type(exc).__name__}: {exc}")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
