"""HTML reports: generic building blocks (`html`), the figures of a run (`figures`), the numbers of the aggregate
views (`aggregate`), the suite report of a results folder (`suite`) and the identification report."""
from testbench.report.identification import write_identification_report
from testbench.report.suite import write_report

__all__ = ["write_identification_report", "write_report"]
