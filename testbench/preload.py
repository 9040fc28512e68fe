"""What the worker processes' fork server imports once, before it forks any worker (`testbench.executor`): the
suite's worker side and the built-in blocks, so no worker pays for these imports again; except `LAZY`, which
a worker imports when one of its runs needs it."""
from __future__ import annotations

import importlib

from testbench.blocks import BUILTINS

LAZY = {"testbench.estimator.kalman"}
"""EKF/UKF: filterpy imports scipy.stats, as long as the rest of the preload together; few suites need them."""

for _module in ("testbench.suite", "testbench.plant.fmuplant",
                *sorted({target.partition(":")[0] for kind in BUILTINS.values() for target in kind.values()} - LAZY)):
    try:
        importlib.import_module(_module)
    except ImportError:  # a block whose optional dependency is missing: its runs report it
        pass
