"""The `testbench` command line (docs/results.md): run, validate, compare, history, init, fmu build|check, identify,
estimate, export, bench."""
from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from testbench.errors import InputError
from testbench.executor import EXECUTORS
from testbench.interrupt import Aborted, abort_on_signals

if TYPE_CHECKING:
    from testbench.context import RunContext
    from testbench.identify import IdentifySettings
    from testbench.model.tsmodel import TSModel
    from testbench.executor import Workers
    from testbench.suite import Interrupted

DEFAULT_SCENARIOS = Path("scenarios")


INIT_HINT = "write a starter suite with `testbench init DIR`"


def scenario_paths(paths: Sequence[str]) -> list[str | Path]:
    """The scenario files and folders a command works on: those given, else `scenarios/` of the working folder
    (a folder without one is bad input that names `testbench init`)."""
    if paths:
        return list(paths)
    if not DEFAULT_SCENARIOS.is_dir():
        raise InputError(f"no {DEFAULT_SCENARIOS}/ folder in the working folder ({Path.cwd()}): give scenario files "
                         f"or folders, or {INIT_HINT}")
    return [DEFAULT_SCENARIOS]


def _run(args: argparse.Namespace) -> int:
    from testbench.executor import Workers, start_fork_server

    if args.jobs < 1:
        raise InputError("--jobs must be at least 1")
    if args.timeout is not None and not args.timeout > 0:
        raise InputError(f"--timeout must be a number of seconds > 0, got {args.timeout:g}")
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError("--out must be a folder, this is a file", file=args.out)
    if args.update_baseline and not args.baseline:
        raise InputError("--update-baseline needs --baseline DIR (where the accepted results are kept)")
    if args.resume and not args.out:
        raise InputError("--resume needs --out DIR (the folder of the run to resume)")
    if args.executor == "dask":  # before anything is validated, printed or created
        from testbench.executor import require_dask

        require_dask()
    from testbench.suite import suite_context

    if args.executor != "process":
        with suite_context(args.executor) as context:
            return _run_with(args, None, context)
    with abort_on_signals():
        start_fork_server()  # first: its workers' imports happen while the suite is loaded
    with suite_context(args.executor) as context, Workers(args.jobs, context.provenance) as workers:
        return _run_with(args, workers, context)  # the workers validate the suite, then run it


def _run_with(args: argparse.Namespace, workers: Workers | None, context: RunContext) -> int:
    with abort_on_signals():  # a signal now stops the command: nothing has run or been written yet
        from testbench.history import HISTORY_FILE
        from testbench.results import Status, counts
        from testbench.selection import select
        from testbench.suite import Interrupted, load_suite, prepare_out_dir, run_suite

        scenarios = load_suite(scenario_paths(args.paths), workers, context)
        selected_from = len(scenarios)
        if args.keyword is not None or args.tag:
            scenarios = select(scenarios, args.keyword, args.tag or ())
    out = Path(args.out) if args.resume else prepare_out_dir(args.out, args.overwrite)
    out.mkdir(parents=True, exist_ok=True)
    try:
        results = run_suite(scenarios, out, jobs=args.jobs, executor=args.executor, scheduler=args.scheduler,
                            timeout=args.timeout, resume=args.resume,
                            baseline=Path(args.baseline) if args.baseline else None,
                            update_baseline=args.update_baseline, history=out.parent / HISTORY_FILE,
                            workers=workers, selected_from=selected_from, context=context)
    except Interrupted as stopped:
        print(_interrupted(stopped, args, out), file=sys.stderr)
        return 130
    n = counts(results)
    print(f"{n[Status.PASSED]} passed, {n[Status.FAILED]} failed, {n[Status.ERROR]} error; "
          f"report: {out / 'index.html'}")
    return 0 if n[Status.PASSED] == len(results) else 1


KEPT_NAMES_SHOWN = 20
"""An interrupt message names the kept runs up to this many (all are in summary.json)."""


def _interrupted(stopped: Interrupted, args: argparse.Namespace, out: Path) -> str:
    """What was kept, what was not, and the exact command that finishes the run."""
    from testbench.results import Status, counts

    kept, n = stopped.records, counts(stopped.records)
    files = "summary.json, junit.xml" + (", index.html" if stopped.report else "")
    names = ", ".join(r.scenario for r in kept[:KEPT_NAMES_SHOWN]) + (", ..." if len(kept) > KEPT_NAMES_SHOWN else "")
    tally = ", ".join(f"{n[s]} {s}" for s in (Status.PASSED, Status.FAILED, Status.ERROR))
    lines = [f"interrupted ({stopped.signal_name}): kept {len(kept)} finished run{'s' if len(kept) != 1 else ''} "
             f"({tally}) in {out} ({files})" + (f": {names}" if kept else ""),
             f"not finished: {len(stopped.stopped)} run{'s' if len(stopped.stopped) != 1 else ''} (stopped or "
             f"never started): skipped in summary.json and junit.xml"
             + (", named at the top of index.html" if stopped.report else ""),
             f"resume with: {resume_command(args, out)}"]
    return "\n".join(lines)


def resume_command(args: argparse.Namespace, out: Path) -> str:
    """The `testbench run` command that finishes an interrupted run in `out` (same paths and options)."""
    import shlex

    words = ["testbench", "run", *(args.paths or []), "--out", str(out), "--resume"]
    for flag, value in (("--jobs", args.jobs if args.jobs != 1 else None),
                        ("--executor", args.executor if args.executor != "process" else None),
                        ("--scheduler", args.scheduler), ("--timeout", args.timeout), ("--baseline", args.baseline),
                        ("-k", args.keyword)):
        if value is not None:
            words += [flag, str(value)]
    for tag in args.tag or ():
        words += ["--tag", tag]
    if args.update_baseline:
        words.append("--update-baseline")
    return shlex.join(words)


def _validate(args: argparse.Namespace) -> int:
    """Each file validated as `run` would (sweeps expanded, every variant built): `FILE: ok (N runs)`."""
    from testbench.scenario import schema
    from testbench.suite import check_names, collect, load_file

    if args.schema:
        print(json.dumps(schema(), indent=2))
        return 0
    paths = scenario_paths(args.paths)
    errors, runs = 0, []
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    files = collect(paths)
    if not files:
        raise InputError(f"no scenario files (*.yaml) in {', '.join(map(str, paths))}: add some, or {INIT_HINT}")
    with abort_on_signals():  # Ctrl-C: the one line that says nothing was written, not a traceback
        for file in files:
            try:
                made = load_file(file, skip_abstract=file.resolve() not in explicit)
            except InputError as exc:
                print(f"error: {exc}", file=sys.stderr)
                errors += 1
                continue
            runs.extend(made)
            print(f"{file}: ok ({len(made)} run{'s' if len(made) != 1 else ''})" if made else
                  f"{file}: ok (abstract: a base for extends, no runs)")
    try:
        check_names(runs)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        errors += 1
    print(f"{len(files)} file{'s' if len(files) != 1 else ''}, {errors} invalid, {len(runs)} runs")
    return 2 if errors else 0


def _compare(args: argparse.Namespace) -> int:
    from testbench.compare import compare_main

    text, regressed = compare_main(Path(args.old), Path(args.new), Path(args.out) if args.out else None,
                                   args.rtol, args.atol, args.allow_missing)
    print(text)
    return 1 if regressed else 0


def _history(args: argparse.Namespace) -> int:
    from testbench.history import HISTORY_FILE, history_text

    if args.last < 1:
        raise InputError("--last must be at least 1")
    print(history_text(Path(args.root) / HISTORY_FILE, args.scenario, args.metric or (), args.last))
    return 0


def _fmu_build(args: argparse.Namespace) -> int:
    from testbench.plant.build import (
        DEFAULT_PLANT,
        FMUBuildError,
        build_fmu,
        builtin_fmus,
        is_builtin,
    )

    source = args.source or DEFAULT_PLANT
    folder = builtin_fmus()[source] if is_builtin(source) else Path(source)
    try:  # a folder that is not an FMU source folder is an InputError: exit 2
        print(build_fmu(folder, out=Path(args.out) if args.out else None))
    except FMUBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


_NOT_AN_FMU = ("no such file", "not an FMU", "cannot read modelDescription.xml", "not an SSP",
               "cannot load the shared library")


def _fmu_file(spec: str) -> Path:
    """The FMU file for a `fmu check|info` argument (a builtin name, a source folder, an .ssp or an .fmu); a
    missing file or one that is no FMU is bad input (exit 2)."""
    from testbench.plant.build import plant_fmu
    from testbench.plant.check import inspect_fmu

    path = plant_fmu(spec)
    problems = inspect_fmu(path).problems
    if problems and problems[0].startswith(_NOT_AN_FMU):
        raise InputError(problems[0], file=spec)
    return path


def _mapping_beside(path: Path, spec: str) -> Path | None:
    """A bench mapping file next to an FMU (`mapping.yaml` or `<name>.mapping.yaml` in its folder, or in the
    source folder it was built from)."""
    folder = [Path(spec) / "mapping.yaml"] if Path(spec).is_dir() else []
    for candidate in (*folder, path.parent / "mapping.yaml", path.with_suffix(".mapping.yaml")):
        if candidate.is_file():
            return candidate
    return None


def _fmu_check(args: argparse.Namespace) -> int:
    from testbench.plant.build import builtin_mapping, is_builtin
    from testbench.plant.check import check_fmu

    path = _fmu_file(args.file)
    mapping = builtin_mapping(args.file) if is_builtin(args.file) else {}
    interface, sc = args.interface, None
    if args.scenario:  # what this scenario needs of the FMU: its mapping, interface, parameters, initial state
        from testbench.loop import plant_mapping
        from testbench.scenario import load_scenario

        sc = load_scenario(args.scenario)
        mapping = {**mapping, **plant_mapping(sc)}
        interface = interface or sc.interface
    check = check_fmu(path, mapping=mapping, interface=interface)
    if sc is not None and not check.problems:
        from dataclasses import replace

        from testbench.loop import build_plant

        try:
            build_plant(replace(sc, fmu=str(path), interface=check.interface)).close()
        except InputError as exc:
            check.problems.append(f"for {args.scenario}: {exc.message}")
    for p in check.problems:
        print(f"{args.file}: rejected: {p}")
    for w in check.warnings:
        print(f"{args.file}: warning: {w}")
    missing = any("is missing" in p for p in check.problems)
    if missing and not args.scenario:
        beside = _mapping_beside(path, args.file)
        found = f" ({beside} beside the FMU looks like one: put its entries under plant.mapping)" if beside else ""
        print(f"{args.file}: hint: map the bench's signals to the FMU's names in a scenario's plant.mapping{found} "
              f"and check again with --scenario SCENARIO")
    md = check.model_description
    kind = f"{md.fmiVersion} {check.interface}" if check.interface and md is not None else ""
    if check.problems:
        print(f"{args.file}: cannot be used as a plant ({len(check.problems)} problem(s))")
        return 1
    print(f"{args.file}: ok (FMI {kind}" + (f", {len(check.warnings)} warning(s)" if check.warnings else "") + ")")
    return 0


def _fmu_info(args: argparse.Namespace) -> int:
    from testbench.plant.check import inspect_fmu
    from testbench.plant.info import describe

    path = _fmu_file(args.file)
    md = inspect_fmu(path).model_description
    if md is None:
        raise InputError("cannot read the model description", file=args.file)
    print(describe(path, md), end="")
    if args.ssv:
        from testbench.plant.ssp import write_ssv

        n = write_ssv(md, Path(args.ssv))
        print(f"wrote {n} parameter(s) to {args.ssv}")
    return 0


def _identify(args: argparse.Namespace) -> int:
    """Learn the complete model (`identify_model`), save it, write the identification report, print the main
    figures; exit 1 when the model fails the consistency check its blended form needs (it is saved anyway, for
    inspection). Onto an existing model file, or with --against, a retrain: the old and the new model are scored
    on the same held-out data and the better one is kept (`testbench.identify.retrain`)."""
    from testbench.atomic import write_json
    from testbench.errors import SimulationError
    from testbench.identify import IdentifySettings, generate_dataset, identify_model
    from testbench.plant.barc import PlantError
    from testbench.report.identification import write_identification_report

    from testbench.identify.settings import plant_settings_path

    settings = IdentifySettings.load(args.settings or (plant_settings_path() if args.plant else None))
    dataset, plant, plant_info = None, None, None
    if args.plant:
        if args.data:
            raise InputError("give either --plant (excitation runs on a scenario's plant) or --data (recorded logs)")
        from testbench.identify.plant import scenario_plant

        settings, plant, plant_info = scenario_plant(settings, args.plant)
    out = Path(args.out)
    against = Path(args.against) if args.against else out if out.is_file() else None
    old = _old_model(args, against, settings)
    record = None
    if args.data or settings.data is not None:
        from testbench.identify.logs import identification_logs

        dataset = identification_logs(settings, args.data, Path(args.settings).parent if args.settings else Path())
    try:
        if old is not None and dataset is None:  # the test split is scored again below: made here, once
            from testbench.identify.dataset import default_plant

            if plant is None:
                plant, plant_info = default_plant()
            dataset = generate_dataset(settings, plant, plant_info)
        model, report = identify_model(settings, plant, plant_info, dataset=dataset)
        if old is not None:
            from testbench.identify.retrain import compare_models, independent_dataset, retrain_text

            assert against is not None and dataset is not None
            independent = None if dataset.meta.get("source") == "logs" else \
                independent_dataset(settings, plant, plant_info)
            record = compare_models(old, against, model, dataset, independent, settings.horizon, args.keep_new)
            print(retrain_text(record, str(against)), file=sys.stderr)
    except (PlantError, SimulationError) as exc:
        print(f"identification failed: {exc}", file=sys.stderr)
        return 1
    written = out
    if record is not None:
        written = out if record["kept"] == "new" else out.with_suffix(".rejected.json")
        record["written"] = str(written)
        model.provenance["retrain"] = report["retrain"] = record
    model.save(written)
    report_dir = Path(args.report)
    write_json(report_dir / "identification.json", report)
    write_identification_report(report, report_dir / "identification.html")
    summary = {k: report[k] for k in ("one_step_pct", "open_loop_rmse", "spectral_radius", "consistency",
                                      "terminal", "timing")}
    summary["model"] = str(written)
    if record is not None:
        summary["retrain"] = {k: record[k] for k in ("verdict", "why", "kept", "written")}
    print(json.dumps(summary, indent=1))
    if record is not None:
        from testbench.identify.retrain import decision_text

        print(decision_text(record, str(against)), file=sys.stderr)
    if not report["consistency"]["passed"]:
        print(f"{written}: the blended matrices are not the model's own slopes (consistency check failed: "
              f"limits {report['consistency']['limits']}); TS-MPC and TS-MHE predict with them", file=sys.stderr)
        return 1
    return 0


def _old_model(args: argparse.Namespace, against: Path | None, settings: IdentifySettings) -> TSModel | None:
    """The model a retrain compares with (None: no comparison), checked for a fair comparison before any
    training; --keep-new without one, or with an empty reason, is bad input."""
    from testbench.identify.retrain import comparable
    from testbench.model.tsmodel import TSModel
    from testbench.vehicle import BARC

    if args.keep_new is not None and not args.keep_new.strip():
        raise InputError("--keep-new needs a reason (it is recorded in the model's provenance)")
    if against is None:
        if args.keep_new is not None:
            raise InputError("--keep-new needs a model to compare with: an existing --out file or --against OLD")
        return None
    if Path(args.out).with_suffix(".rejected.json").resolve() == against.resolve():
        raise InputError("--against names the file a rejected new model is written to: give another --out",
                         file=str(against))
    old = TSModel.load(against)
    comparable(old, str(against), settings.loop_step, settings.envelope() or BARC)
    return old


def _estimate(args: argparse.Namespace) -> int:
    from testbench.estimate import estimate_main
    from testbench.suite import prepare_out_dir

    out = prepare_out_dir(args.out, args.overwrite)
    out.mkdir(parents=True, exist_ok=True)
    results = estimate_main(args.logs, {"type": args.estimator}, args.settings, out, args.model, args.seed)
    for r in results:
        shown = {k: r.metrics.get(k) for k in ("rmse_vx_hat", "rmse_vy_hat", "rmse_omega_hat")}
        print(f"{r.scenario}: {r.status} " + ", ".join(f"{k} {v:.4g}" for k, v in shown.items() if v is not None)
              + (f" ({r.error})" if r.error else ""))
    print(f"report: {out / 'index.html'}")
    return 0 if all(r.status == "passed" for r in results) else 1


def _export(args: argparse.Namespace) -> int:
    from testbench.export import export_run

    print(export_run(Path(args.run_dir), args.format, Path(args.out) if args.out else None))
    return 0


def _init(args: argparse.Namespace) -> int:
    from testbench.starter import write_starter

    folder = write_starter(Path(args.dir))
    print(f"wrote a starter suite to {folder}: cd {folder} && testbench run")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from testbench.bench import against, markdown_text, run_bench, write_markdown

    if args.markdown and args.against:
        raise InputError("--markdown writes this code's figures: use it without --against")
    if args.markdown:
        markdown_text(Path(args.markdown))
    figures = against(args.against, args.figures, args.rounds) if args.against else run_bench(args.figures or None)
    text = json.dumps(figures, indent=2)
    print(text)
    if args.out:
        from testbench.atomic import write_text

        write_text(Path(args.out), text + "\n")
    if args.markdown:
        command = " ".join(["testbench bench", *args.figures, "--markdown", args.markdown])
        write_markdown(Path(args.markdown), figures, command)
    return 0


def parser() -> argparse.ArgumentParser:
    from testbench.compare import DEFAULT_ATOL, DEFAULT_RTOL
    from testbench.version import VERSION

    p = argparse.ArgumentParser(prog="testbench", description="Co-simulation test bench for vehicle controllers "
                                "and estimators.")
    p.add_argument("--version", action="version", version=f"testbench {VERSION}")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run scenario files or folders and write results and the HTML report")
    run.add_argument("paths", nargs="*", help="scenario files or folders (default: scenarios/)")
    run.add_argument("--out", help="output folder (default: a new reports/<timestamp>/, reports/latest links it)")
    run.add_argument("--overwrite", action="store_true", help="replace results already in --out")
    run.add_argument("--jobs", type=int, default=1, help="runs at once: worker processes or Dask workers (default 1)")
    run.add_argument("--executor", choices=EXECUTORS, default="process",
                     help="process: isolated local worker processes (default); inline: this process (debugging); "
                          "dask: a Dask cluster (--scheduler ADDRESS, or a local one)")
    run.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 (with --executor dask)")
    run.add_argument("--timeout", type=float, help="hard wall-time limit per run in seconds (default 900); a "
                     "run that exceeds it is stopped and reported as error")
    run.add_argument("--resume", action="store_true",
                     help="continue the run in --out DIR: keep the results made from the same inputs")
    run.add_argument("--baseline", help="folder of accepted results: compare each trace with its baseline")
    run.add_argument("--update-baseline", action="store_true",
                     help="accept this run's results as the new baselines in --baseline DIR")
    run.add_argument("-k", dest="keyword", metavar="EXPR",
                     help="only runs whose name (or swept values) matches: a substring, or words with and / or / "
                          "not, e.g. -k 'racing and not ekf'")
    run.add_argument("--tag", action="append", metavar="T", help="only runs with this tag (repeat: any of them)")
    run.set_defaults(func=_run)
    val = sub.add_parser("validate", help="check scenario files without running them")
    val.add_argument("paths", nargs="*", help="scenario files or folders (default: scenarios/)")
    val.add_argument("--schema", action="store_true", help="print the scenario JSON Schema (for editors)")
    val.set_defaults(func=_validate)
    cmp = sub.add_parser("compare", help="what changed between two results folders: status, metrics, traces")
    cmp.add_argument("old", help="the earlier results folder (e.g. the last accepted run)")
    cmp.add_argument("new", help="the results folder to judge")
    cmp.add_argument("--out", help="folder for compare.html (default: NEW)")
    cmp.add_argument("--rtol", type=float, default=DEFAULT_RTOL,
                     help="relative tolerance: a metric regresses when it gets worse by more than atol + rtol*|old| "
                          f"(default {DEFAULT_RTOL:g})")
    cmp.add_argument("--atol", type=float, default=DEFAULT_ATOL, help=f"absolute tolerance (default {DEFAULT_ATOL:g})")
    cmp.add_argument("--allow-missing", action="store_true", help="scenarios of OLD that NEW lacks are listed but "
                     "are no regression (default: a missing scenario is a regression, exit 1)")
    cmp.set_defaults(func=_compare)
    hist = sub.add_parser("history", help="the trend of metrics over earlier runs (the results root's history)")
    hist.add_argument("--scenario", help="one scenario: its status and metrics per run")
    hist.add_argument("--metric", action="append", help="a metric (repeat for more): with --scenario its column, "
                      "else its trend for every scenario")
    hist.add_argument("--root", default="reports", help="the results root holding history.sqlite (default reports)")
    hist.add_argument("--last", type=int, default=20, help="how many of the latest runs (default 20)")
    hist.set_defaults(func=_history)
    init = sub.add_parser("init", help="write a starter folder for your own suite (example scenarios, README)")
    init.add_argument("dir", help="the folder to create (must not exist or be empty)")
    init.set_defaults(func=_init)
    fmu = sub.add_parser("fmu", help="build, check or describe FMUs").add_subparsers(dest="fmu_command",
                                                                                      required=True)
    build = fmu.add_parser("build", help="build an FMU from its source folder (default: the BARC plant); exit 1 if "
                           "it does not compile, 2 if it is not an FMU source folder")
    build.add_argument("source", nargs="?", help="FMU source folder, or a builtin FMU's name (BARC, BARC_FMI3, "
                       "BARC_HiFi, PI_Controller)")
    build.add_argument("--out", help="FMU file (default: the per-user cache, printed)")
    build.set_defaults(func=_fmu_build)
    check = fmu.add_parser("check", help="check an FMU for use as a plant: rejections (exit 1) and warnings (the "
                           "FMU breaks a rule of the standard but runs); exit 2 if it is not an FMU")
    check.add_argument("file", help="an .fmu (FMI 2.0 or 3.0) or .ssp file, an FMU source folder or a builtin name")
    check.add_argument("--scenario", help="also check what this scenario needs (mapping, interface, parameters, "
                       "initial state)")
    check.add_argument("--interface", choices=("co-simulation", "model-exchange"),
                       help="the interface to check (default: the scenario's, else co-simulation where the FMU has it)")
    check.set_defaults(func=_fmu_check)
    info = fmu.add_parser("info", help="FMI version, interfaces, variables (causality, start, unit, description) "
                          "and parameters of an FMU")
    info.add_argument("file", help="an .fmu or .ssp file, an FMU source folder or a builtin FMU's name")
    info.add_argument("--ssv", metavar="OUT", help="also write the FMU's parameters as an SSP parameter set (.ssv)")
    info.set_defaults(func=_fmu_info)
    ident = sub.add_parser("identify", help="learn the TS model from identification runs on the plant FMU, or from "
                           "recorded logs (--data)")
    ident.add_argument("--out", default="models/barc_ts.json", help="model file (default models/barc_ts.json)")
    ident.add_argument("--settings", help="identification settings YAML (default: those of the shipped BARC model, "
                       "models/identify.yaml; with --plant models/plant_identify.yaml)")
    ident.add_argument("--plant", metavar="SCENARIO", help="learn on this scenario's plant (its FMU, mapping, "
                       "parameters, interface) inside its vehicle envelope at its step; the model file records them")
    ident.add_argument("--data", nargs="+", metavar="LOG", help="learn from recorded logs: each LOG one recording "
                       "(a folder of topic files, or one CSV/MDF4 file), read as the settings' data: block says")
    ident.add_argument("--against", metavar="OLD", help="score this model and the new one on the same held-out data "
                       "and keep the better (default: the --out file when it exists)")
    ident.add_argument("--keep-new", metavar="REASON", help="keep the new model even if the old one scores better; "
                       "the reason is recorded in its provenance")
    ident.add_argument("--report", default="reports/identification",
                       help="folder for identification.html and .json (default reports/identification)")
    ident.set_defaults(func=_identify)
    from testbench.export import FORMATS

    est = sub.add_parser("estimate", help="run an estimator over recorded logs (no plant): estimates against the "
                         "logs' measured states, as run folders")
    est.add_argument("logs", nargs="+", metavar="LOG", help="recordings: a folder of topic files, or one CSV/MDF4 "
                     "file each")
    est.add_argument("--estimator", default="ts-mhe", help="the estimator block (default ts-mhe)")
    est.add_argument("--settings", help="identification settings whose data: block says how to read the logs "
                     "(time, signals, scale)")
    est.add_argument("--model", help="the TS model file (default: the shipped model)")
    est.add_argument("--seed", type=int, default=0)
    est.add_argument("--out", help="output folder (default: a new reports/<timestamp>/)")
    est.add_argument("--overwrite", action="store_true", help="replace results already in --out")
    est.set_defaults(func=_estimate)

    export = sub.add_parser("export", help="write a run's trace for other tools: ASAM MDF4, Parquet or CSV, with units")
    export.add_argument("run_dir", metavar="RUN_DIR", help="a run's result folder (holding trace.csv)")
    export.add_argument("--format", choices=FORMATS, default="mf4", help="mf4 (ASAM MDF 4, asammdf), parquet or csv "
                        "(default mf4; mf4 and parquet need the export extra)")
    export.add_argument("--out", help="the file (default: trace.mf4 / trace.parquet / trace.export.csv in RUN_DIR)")
    export.set_defaults(func=_export)
    from testbench.bench import FIGURES

    width = max(map(len, FIGURES))
    bench = sub.add_parser("bench", help="measure the performance figures and print them as JSON",
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           epilog="figures:\n" + "\n".join(f"  {k:<{width}}  {v}" for k, v in FIGURES.items()))
    bench.add_argument("figures", nargs="*", help="only these figures (default all)")
    bench.add_argument("--out", help="also write the JSON to this file")
    bench.add_argument("--markdown", metavar="FILE", help="also write the figures as a table, with the date and the "
                       "machine, into the generated block of this Markdown file (docs/performance.md)")
    bench.add_argument("--against", metavar="REV", help="also measure git revision REV (of the repository in the "
                       "current folder, with this Python's packages) in alternating rounds and report both and "
                       "the ratio this/REV (default figures: closed_loop_realtime_factor, mpc_step_ms, "
                       "mhe_step_ms, fmu_step_us)")
    bench.add_argument("--rounds", type=int, default=3, help="rounds per side with --against (default 3)")
    bench.set_defaults(func=_bench)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = parser().parse_args(argv)
        status = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return status
    except BrokenPipeError:  # `testbench validate --schema | head`: the reader has gone, nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a program killed by the signal
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # FMUBuildError: the plant FMU could not be built (no compiler, bad source)
        from testbench.plant.build import FMUBuildError

        if not isinstance(exc, FMUBuildError):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except Aborted as exc:
        print(exc, file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
