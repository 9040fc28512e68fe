"""The outcome of a run as types, and the result files' JSON in and out (docs/results.md).

`Check` is one pass criterion (or one baseline comparison); `RunRecord` is what `metrics.json` holds; a
`RunResult` adds the trace and extra files of a run that just finished. The status of a run is decided in one
place, `Status.of`: `error` if the run did not finish, else `failed` if any check failed, else `passed`.
The suite, the baseline comparison and the report all read and write records through this module.
"""
from __future__ import annotations

import enum
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from testbench.trace import Trace


class Status(enum.StrEnum):
    """How a run ended (a `str`, so it compares and serializes as its value). `skipped`: a run of an
    interrupted suite that never finished; it appears only in the suite files (summary.json, junit.xml, the
    report), never as a run's metrics.json."""

    PASSED = "passed"
    FAILED = "failed"
    ERROR = "error"
    SKIPPED = "skipped"

    @classmethod
    def of(cls, error: str | None, checks: Iterable[Check]) -> Status:
        if error:
            return cls.ERROR
        return cls.PASSED if all(c.passed for c in checks) else cls.FAILED


@dataclass
class Check:
    """One criterion on a metric: `value op limit` (op `<=` for max, `>=` for min; baseline checks add the
    time of their worst deviation)."""

    metric: str
    op: str
    limit: Any
    value: Any
    passed: bool
    at_time: float | None = None

    def to_json(self) -> dict[str, Any]:
        out = {"metric": self.metric, "op": self.op, "limit": self.limit, "value": self.value, "passed": self.passed}
        if self.at_time is not None:
            out["at_time"] = self.at_time
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Check:
        at = data.get("at_time")
        return cls(str(data.get("metric", "")), str(data.get("op", "")), data.get("limit"), data.get("value"),
                   bool(data.get("passed")), float(at) if isinstance(at, (int, float)) else None)

    def describe(self) -> str:
        """'rmse_vx = 0.13 (limit <= 0.12)'."""
        return f"{self.metric} = {self.value} (limit {self.op} {self.limit})"


RECORD_KEYS = ("scenario", "status", "error", "metrics", "checks")
"""The keys of metrics.json every record has; the scenario's description, blocks, seed, sweep point, input hash
and provenance follow them (`RunRecord.meta`)."""


@dataclass
class RunRecord:
    """The content of one run's `metrics.json`."""

    scenario: str
    status: Status
    error: str | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    checks: list[Check] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    """description, tags, group, blocks, duration, step, seed, criteria, sweep, input_hash, ..."""

    def decide(self) -> None:
        """Set `status` from the error and the checks (after checks were added)."""
        self.status = Status.of(self.error, self.checks)

    @property
    def failed_checks(self) -> list[Check]:
        return [c for c in self.checks if not c.passed]

    @property
    def wall_time_s(self) -> float:
        value = self.metrics.get("wall_time_s")
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else 0.0

    def to_json(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "status": str(self.status), "error": self.error, "metrics": self.metrics,
                "checks": [c.to_json() for c in self.checks], **self.meta}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RunRecord:
        """A record from parsed metrics.json; ValueError if it is not one (no scenario name, unknown status)."""
        if not isinstance(data, Mapping) or not isinstance(data.get("scenario"), str):
            raise ValueError("not a run record: no scenario name")
        given = data.get("status")
        if not isinstance(given, str) or given not in {s.value for s in Status}:
            raise ValueError(f"not a run record: status {given!r}")
        status = Status(given)
        metrics = data.get("metrics")
        checks = data.get("checks")
        return cls(data["scenario"], status, data.get("error"), dict(metrics) if isinstance(metrics, Mapping) else {},
                   [Check.from_json(c) for c in checks if isinstance(c, Mapping)] if isinstance(checks, list) else [],
                   {k: v for k, v in data.items() if k not in RECORD_KEYS})


@dataclass
class RunResult(RunRecord):
    """A record with what the run computed: its trace and extra result files (e.g. `track.csv`)."""

    trace: Trace | None = field(default=None, repr=False)
    files: dict[str, str] = field(default_factory=dict, repr=False)
    """Extra result files by name -> text."""


def not_run(name: str, reason: str, meta: Mapping[str, Any] | None = None) -> RunRecord:
    """The record of a run the suite did not finish (`skipped`, with why in `error`)."""
    return RunRecord(name, Status.SKIPPED, reason, meta=dict(meta or {}))


def counts(records: Iterable[RunRecord]) -> dict[Status, int]:
    """How many records ended in each status."""
    out = dict.fromkeys(Status, 0)
    for r in records:
        out[r.status] += 1
    return out


def junit_xml(records: Sequence[RunRecord], cases: Sequence[str] | None = None) -> str:
    """JUnit XML: one testcase per run; failed checks are failures, run errors are errors. A sweep run's name
    carries its swept values (`sweep--004 [mu=0.05 seed=1]`) and its properties the values by full key.
    `cases`: the records' `junit_case` texts when the caller keeps them (a suite rewrites the file as runs
    finish: each case is serialized once)."""
    n = counts(records)
    suite = ET.Element("testsuite", name="testbench", tests=str(len(records)), failures=str(n[Status.FAILED]),
                       errors=str(n[Status.ERROR]), skipped=str(n[Status.SKIPPED]),
                       time=f"{sum(r.wall_time_s for r in records):.3f}")
    head = ET.tostring(suite, encoding="unicode", xml_declaration=True).removesuffix(" />") + ">"
    body = "".join(cases if cases is not None else map(junit_case, records))
    return f"{head}{body}</testsuite>\n"


def junit_case(r: RunRecord) -> str:
    """The `<testcase>` element of one run (see `junit_xml`)."""
    sweep: Mapping[str, Any] = r.meta["sweep"] if isinstance(r.meta.get("sweep"), Mapping) else {}
    label = sweep.get("label")
    case = ET.Element("testcase", classname="testbench.scenario",
                      name=f"{r.scenario} [{label}]" if label else r.scenario, time=f"{r.wall_time_s:.3f}")
    if sweep.get("point"):  # a sweep run: the values it set, by their full key
        props = ET.SubElement(case, "properties")
        for key, value in {**sweep["point"], "repetition": sweep.get("repetition")}.items():
            ET.SubElement(props, "property", name=str(key), value=str(value))
    if r.status == Status.SKIPPED:
        ET.SubElement(case, "skipped", message=r.error or "not run")
    elif r.status == Status.ERROR:
        ET.SubElement(case, "error", message=r.error or "error").text = r.error
    elif r.failed_checks:
        text = "; ".join(c.describe() for c in r.failed_checks)
        ET.SubElement(case, "failure", message=text).text = text
    return ET.tostring(case, encoding="unicode")
