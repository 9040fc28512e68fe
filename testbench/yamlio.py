"""Safe YAML loading that remembers where every key came from (file and line), for error messages."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from testbench.errors import InputError

class Loader(yaml.SafeLoader):
    """The safe loader, reading `1e-6` as a number as YAML 1.2 does (PyYAML's YAML 1.1 reads it as a string)."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)

KeyPath = tuple[Any, ...]
Origins = dict[KeyPath, tuple[str, int]]
"""For each key path in the loaded data, the (file, 1-based line) it was written at."""


def format_path(path: KeyPath) -> str:
    """('plant', 'parameters', 'm') -> 'plant.parameters.m'; list indices as [i]."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def load_yaml(path: Path) -> tuple[Any, Origins]:
    """Load one YAML document with the safe loader; returns the data and the origin of every key path."""
    text = read_text(path)
    try:
        node = yaml.compose(text, Loader=Loader)
        if node is None:
            return {}, {}
        data = Loader(text).construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        raise InputError(f"YAML syntax error: {exc.problem or exc.context}", file=str(path), line=line) from None
    except yaml.YAMLError as exc:
        raise InputError(f"YAML error: {exc}", file=str(path)) from None
    origins: Origins = {(): (str(path), node.start_mark.line + 1)}
    _walk(node, (), str(path), origins)
    return data, origins


def read_text(path: Path) -> str:
    """A user's text file (scenario, settings, table) decoded as UTF-8; an InputError naming the file when it
    is missing or unreadable, and the line and column of the first byte that is not UTF-8."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", file=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror or exc}", file=str(path)) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise not_utf8(raw, exc, str(path)) from None


def not_utf8(raw: bytes, exc: UnicodeDecodeError, file: str) -> InputError:
    """A file that is not UTF-8, located at the line and column (in characters) of its first bad byte, with
    the byte and the text before it."""
    before = raw[:exc.start]
    line = before.count(b"\n") + 1
    start = before.rfind(b"\n") + 1
    shown = before[start:].decode("utf-8", errors="replace")
    column = len(shown) + 1
    return InputError(f"byte 0x{raw[exc.start]:02x} at line {line}, column {column} is not valid UTF-8 (after "
                      f"{shown[-30:]!r}); save the file as UTF-8", file=file, line=line, column=column)


def _walk(node: yaml.Node, path: KeyPath, file: str, origins: Origins) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: set[Any] = set()
        for key_node, value_node in node.value:
            key = key_node.value
            if key in seen:
                raise InputError("duplicate key", file=file, key=format_path(path + (key,)),
                                 line=key_node.start_mark.line + 1)
            seen.add(key)
            origins[path + (key,)] = (file, key_node.start_mark.line + 1)
            _walk(value_node, path + (key,), file, origins)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            origins[path + (i,)] = (file, item.start_mark.line + 1)
            _walk(item, path + (i,), file, origins)


def locate(origins: Origins, path: KeyPath) -> tuple[str | None, int | None]:
    """File and line of the deepest known prefix of `path` (a missing key points at its parent)."""
    for n in range(len(path), -1, -1):
        if path[:n] in origins:
            return origins[path[:n]]
    return None, None
