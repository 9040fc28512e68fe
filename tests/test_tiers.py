"""The fast tier's list of slow tests names real files and tests (a typo would silently leave a test unmarked)."""
from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("tests_conftest", Path(__file__).with_name("conftest.py"))
assert _spec is not None and _spec.loader is not None
_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_conftest)
SLOW, TESTS = _conftest.SLOW, _conftest.TESTS


def test_every_slow_entry_names_a_test_that_exists():
    assert SLOW
    for file, names in SLOW.items():
        path = TESTS / file
        assert path.is_file(), file
        defined = {node.name for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                   if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test_")}
        assert defined, file
        assert names is None or names <= defined, (file, names - defined)
