"""HTML reports: generic building blocks (`html`) and the suite report of a results folder (`suite`)."""
from testbench.report.suite import write_report

__all__ = ["write_report"]
