"""Reference sources: manoeuvres built from time signals (`signals`) and the racing planner (`racing`)."""
from testbench.planner import racing  # noqa: F401
from testbench.reference import signals  # noqa: F401
