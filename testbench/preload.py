"""What the worker processes' fork server imports once, before it forks any worker (`testbench.executor`): the
suite's worker side and the built-in blocks, so no worker pays for these imports again; except `LAZY`, which
a worker imports when one of its runs needs it.

Imported by the fork server, it also makes the server's own end immediate: once its suite process is gone the
server would tear down everything it imported, holding the suite's stdout and stderr open all
the while, so a caller that reads them (a pipe, `subprocess.run(..., capture_output=True)`) waited for it."""
from __future__ import annotations

import atexit
import importlib
import multiprocessing.forkserver
import os
import sys
from types import FrameType

from testbench.blocks import BUILTINS

LAZY = {"testbench.estimator.kalman"}
"""EKF/UKF: filterpy imports scipy.stats, as long as the rest of the preload together; few suites need them."""

for _module in ("testbench.suite", "testbench.plant.fmuplant",
                *sorted({target.partition(":")[0] for kind in BUILTINS.values() for target in kind.values()} - LAZY)):
    try:
        importlib.import_module(_module)
    except ImportError:  # a block whose optional dependency is missing: its runs report it
        pass


def _imported_by_the_fork_server() -> bool:
    """True when the import of this module runs inside `multiprocessing.forkserver.main` (its preload)."""
    frame: FrameType | None = sys._getframe(1)
    while frame is not None:
        if frame.f_code is multiprocessing.forkserver.main.__code__:
            return True
        frame = frame.f_back
    return False


def _end_the_fork_server(pid: int = os.getpid()) -> None:
    """At the fork server's exit (registered last, so run first): flush, then end without tearing down. Only in
    the server itself: its workers inherit the registration, and keep their own exit."""
    if os.getpid() == pid:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


if _imported_by_the_fork_server():
    atexit.register(_end_the_fork_server)
