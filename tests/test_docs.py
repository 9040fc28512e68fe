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
