"""Atomic file writes: a reader (or a crash) never sees a half-written result file."""
from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

_UMASK = os.umask(0)
os.umask(_UMASK)


def write_text(path: Path, text: str, durable: bool = True) -> None:
    """Write to a temporary file in the same folder, flush it to disk (`durable`: also through a power cut;
    the rename alone already keeps a crashed process from leaving a partial file), then rename over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes owner-only files; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_file(path: Path, write: Callable[[Path], None]) -> None:
    """`write(tmp)` makes the file at a temporary path beside `path` (a library that writes files itself, e.g.
    an MDF4 or Parquet writer), then it is renamed over `path`. The temporary name keeps `path`'s suffix (a
    writer may otherwise pick another name)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: Path, data: Any, durable: bool = True) -> str:
    """JSON with NaN and infinities written as null (valid JSON for any reader); returns the text written."""
    text = json_text(data)
    write_text(path, text, durable)
    return text


def json_text(data: Any) -> str:
    """The text `write_json` writes."""
    return json.dumps(_finite(data), indent=2) + "\n"


def _finite(value: Any) -> Any:
    if isinstance(value, float) and (value != value or value in (float("inf"), float("-inf"))):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value
