"""Reference sources: manoeuvres built from time signals (`signals`) and planners."""
from testbench.reference import signals  # noqa: F401
