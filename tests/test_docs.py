"""The documentation's Python examples run as written (a code block starting `# NAME.py` is saved as that module
for the blocks after it), from a folder outside the repository."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
BLOCK = re.compile(r"```python\n(.*?)```", re.S)
PAGES = sorted(p.name for p in DOCS.glob("*.md") if BLOCK.search(p.read_text(encoding="utf-8")))


@pytest.mark.parametrize("page", PAGES)
def test_examples_run(page, tmp_path, barc_fmu):
    blocks = BLOCK.findall((DOCS / page).read_text(encoding="utf-8"))
    for i, code in enumerate(blocks):
        module = re.match(r"# (\w+)\.py\n", code)
        if module:
            (tmp_path / f"{module.group(1)}.py").write_text(code, encoding="utf-8")
            continue
        run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, f"{page}, example {i + 1}:\n{code}\n{run.stderr[-2000:]}"


def test_the_api_page_has_examples():
    assert "api.md" in PAGES


ROOT = DOCS.parent
YAML_BLOCK = re.compile(r"^([ \t]*)```ya?ml[^\n]*\n(.*?)^\1```", re.S | re.M)
YAML_SPAN = re.compile(r"(?<!`)`([A-Za-z_][\w.-]*: [^`\n]*\{[^`\n]*)`(?!`)")
"""An inline code span that is a key with a flow mapping (`plant: {fmu: BARC}`): YAML a reader may paste."""
YAML_PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


def _yaml_snippets(path: Path) -> list[tuple[int, str]]:
    """(line, text) of each ```yaml block (dedented) and each inline YAML span of a Markdown file or, for a
    Python file, of its docstrings' ```yaml blocks."""
    text = path.read_text(encoding="utf-8")
    found = []
    for m in YAML_BLOCK.finditer(text):
        indent = m.group(1)
        found.append((text.count("\n", 0, m.start()) + 1,
                      "\n".join(line.removeprefix(indent) for line in m.group(2).splitlines())))
    if path.suffix == ".md":
        prose = re.sub(r"```.*?```", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)  # lines kept
        found += [(prose.count("\n", 0, m.start()) + 1, m.group(1)) for m in YAML_SPAN.finditer(prose)]
    return found


@pytest.mark.parametrize("path", [*YAML_PAGES, *sorted((ROOT / "testbench").rglob("*.py"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_yaml_examples_parse(path):
    """Every YAML example a reader may copy is YAML (a flow mapping's `vx_ref[5]` key needs quotes)."""
    import yaml

    from testbench.yamlio import Loader

    bad = []
    for line, snippet in _yaml_snippets(path):
        try:
            list(yaml.load_all(snippet, Loader=Loader))
        except yaml.YAMLError as exc:
            bad.append(f"{path.name}:{line}: {str(exc).splitlines()[0]}\n{snippet}")
    assert not bad, "\n".join(bad)


def test_the_docs_have_yaml_examples():
    """The snippet finder finds the docs' examples (a changed fence style would make the test above vacuous)."""
    blocks = sum(1 for p in YAML_PAGES for _ in YAML_BLOCK.finditer(p.read_text(encoding="utf-8")))
    spans = sum(len(_yaml_snippets(p)) for p in YAML_PAGES) - blocks
    assert blocks >= 10 and spans >= 20, (blocks, spans)
    assert any("vx_ref[5]" in s for p in YAML_PAGES for _, s in _yaml_snippets(p))
