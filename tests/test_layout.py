"""The package's shape: imports inside testbench/ form no cycle, and no file points outside the repository."""
from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "testbench"


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the testbench modules it imports (every import statement, at module level or in a function)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        edges = graph.setdefault(name, set())
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # `from pkg import name`: the submodule pkg.name if there is one, else pkg itself
                targets = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module
                           for a in node.names]
            else:
                continue
            edges.update(t for t in targets if t in modules and t != name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_inside_the_package():
    graph = import_graph()
    assert len(graph) > 40 and "testbench.run" in graph["testbench.suite"]  # the graph is really read
    assert cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_lower_layers_do_not_import_upper_ones():
    graph = import_graph()
    upper = {"testbench.cli", "testbench.suite", "testbench.executor", "testbench.report.suite"}

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for w in graph[todo.pop()] - seen:
                seen.add(w)
                todo.append(w)
        return seen

    for lower in ("testbench.model.tsmodel", "testbench.identify.learn", "testbench.plant.fmuplant",
                  "testbench.controller.mpc", "testbench.estimator.mhe", "testbench.reference.racing",
                  "testbench.run", "testbench.loop", "testbench.provenance", "testbench.context",
                  "testbench.blocks"):
        assert not reach(lower) & upper, lower
    assert not reach("testbench.identify.learn") & {"testbench.controller.terminal", "testbench.report.identification"}


def _tracked_text_files() -> list[Path]:
    try:
        listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                                capture_output=True, text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    files = [REPO / f for f in listed if f]
    return [f for f in files if f.is_file() and f.suffix in {".py", ".md", ".yaml", ".yml", ".toml", ".c", ".h",
                                                              ".xml", ".json", ".txt", ".cfg", ""}]


OUTSIDE = re.compile(r"SPEC\.md|CONTRACTS\.md|\.\./shared|/work/|shared/paper")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_no_file_points_outside_the_repository():
    files = _tracked_text_files()
    assert any(f.name == "README.md" for f in files)
    offenders = []
    for f in files:
        text = f.read_text(encoding="utf-8", errors="replace")
        if f == Path(__file__):
            continue
        for m in OUTSIDE.finditer(text):
            offenders.append(f"{f.relative_to(REPO)}: {m.group(0)}")
        if f.suffix == ".md":
            prose = re.sub(r"`[^`\n]*`", "", re.sub(r"```.*?```", "", text, flags=re.S))  # links, not code
            for target in LINK.findall(prose):
                if re.match(r"[a-z]+:", target):  # https:, mailto:
                    continue
                resolved = (f.parent / target).resolve()
                if REPO not in resolved.parents and resolved != REPO:
                    offenders.append(f"{f.relative_to(REPO)}: link {target} leaves the repository")
                elif not resolved.exists():
                    offenders.append(f"{f.relative_to(REPO)}: link {target} does not exist")
    assert offenders == []


def test_ci_runs_the_readme_test_command():
    """`.ci/run` runs exactly the test command the README's quick start shows."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    commands = re.findall(r"```\n(pip install -e '\.\[test\]'[^\n]*)\n```", readme)
    assert len(commands) == 1, commands
    ci_lines = [line.strip() for line in (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()]
    assert commands[0] in ci_lines


def test_the_package_is_marked_typed():
    """PEP 561: editors and type checkers use the package's own hints (`run_scenario`, `TSModel`)."""
    import tomllib

    assert (PACKAGE / "py.typed").is_file()
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert "py.typed" in config["tool"]["setuptools"]["package-data"]["testbench"]
