"""Controller blocks: `open-loop`, `pi`, `ts-mpc` and `ltv-mpc` (registered by importing their modules)."""
from testbench.controller import mpc, openloop, pi  # noqa: F401
