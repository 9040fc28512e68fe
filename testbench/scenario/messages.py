"""Schema errors as one line that names the exact field, its value and the reason.

jsonschema reports a bad value inside an alternative (`noise: {vx: {std: -1}}` against "a preset name or a
mapping") as "... is not valid under any of the given schemas" at the alternative. `schema_error` descends to
the failing field instead (jsonschema's `best_match`), words the reason for people (`-1 is less than 0`,
`'lots' is not a number`), points an unknown key at its own line with the closest valid name, and of several
errors reports the one written first in the file.
"""
from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

import jsonschema
from jsonschema.exceptions import best_match

from testbench.errors import suggestion

KeyPath = tuple[Any, ...]

_TYPES = {"number": "a number", "integer": "an integer", "string": "a string", "boolean": "true or false",
          "object": "a mapping", "array": "a list", "null": "null"}


def value_text(value: Any) -> str:
    """A value as the file wrote it: numbers plain, strings quoted, mappings and lists as JSON."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return f"{value:g}" if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return repr(value)
    if value is None:
        return "null"
    return json.dumps(value, default=str)


def _alternatives(schema: dict[str, Any], root: dict[str, Any]) -> list[str]:
    """What each branch of a oneOf/anyOf accepts, in words ("'paper'", "a mapping of preset, scale, ...")."""
    out = []
    for branch in schema.get("oneOf", schema.get("anyOf", [])):
        if "$ref" in branch:
            branch = root["$defs"][branch["$ref"].rsplit("/", 1)[1]]
        if "enum" in branch:
            out += [repr(v) for v in branch["enum"]]
        elif branch.get("type") == "object" and branch.get("properties"):
            out.append(f"a mapping of {', '.join(branch['properties'])}")
        elif "type" in branch:
            out.append(_TYPES.get(branch["type"], branch["type"]))
    return out


def _reason(err: jsonschema.ValidationError, root: dict[str, Any]) -> tuple[str, KeyPath]:
    """The message of one (leaf) error and the key path it belongs to."""
    path, value, rule, limit = tuple(err.absolute_path), err.instance, err.validator, err.validator_value
    if rule == "additionalProperties" and isinstance(value, dict):
        allowed = list(err.schema.get("properties", {}))
        extra = [k for k in value if k not in allowed]
        return f"unknown key {extra[0]!r}{suggestion(extra[0], allowed)}", path + (extra[0],)
    if rule == "required":
        missing = [k for k in limit if k not in value]
        return f"missing key {missing[0]!r}", path
    if rule == "type":
        types = limit if isinstance(limit, list) else [limit]
        return f"{value_text(value)} is not {' or '.join(str(_TYPES.get(t, t)) for t in types)}", path
    words = {"minimum": "is less than", "exclusiveMinimum": "is not greater than", "maximum": "is greater than",
             "exclusiveMaximum": "is not less than"}
    if rule in words:
        return f"{value_text(value)} {words[rule]} {value_text(limit)}", path
    if rule == "enum":
        return f"{value_text(value)} is not one of {', '.join(map(value_text, limit))}", path
    if rule in ("oneOf", "anyOf"):
        options = _alternatives(err.schema, root)
        return f"{value_text(value)} is not {', '.join(options[:-1])} or {options[-1]}", path
    if rule == "maxProperties" and isinstance(value, dict):
        keys = ", ".join(err.schema.get("properties", {}))
        return f"{value_text(value)} gives {len(value)} keys; give at most {limit} of {keys}", path
    if rule == "minProperties":
        names = list(err.schema.get("properties", {}))
        return f"{value_text(value)} is empty; give " + (f"one of {', '.join(names)}" if names else "a value"), path
    if rule == "minItems":
        return f"{value_text(value)} is empty; give at least {limit} item{'s' if limit > 1 else ''}", path
    if rule == "minLength":
        return f"{value_text(value)} is too short (at least {limit} character{'s' if limit > 1 else ''})", path
    if rule == "maxLength":
        return f"{value_text(value)[:40]}... is longer than {limit} characters", path
    if rule == "pattern":
        return f"{value_text(value)} does not match the pattern {limit}", path
    return err.message, path


def schema_error(errors: Sequence[jsonschema.ValidationError], root: dict[str, Any],
                 line_of: Callable[[KeyPath], int | None]) -> tuple[str, KeyPath] | None:
    """The error to report of a document's schema errors: each error's most specific cause (`best_match`
    descends into alternatives), the one written first in the file (by line, then by path); a missing key
    comes last (a misspelled key, reported with the right name, usually explains it). None: valid."""
    leaves = [best_match([e]) for e in errors]
    if not leaves:
        return None
    found = [(leaf.validator == "required", _reason(leaf, root)) for leaf in leaves]
    return min(found, key=lambda f: (f[0], line_of(f[1][1]) or 0, len(f[1][1])))[1]
