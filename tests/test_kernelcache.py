"""The first import of a kernel module with a cold numba cache says once that it compiles; a warm one is silent."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import testbench.linalg
from testbench.kernelcache import KERNEL_MODULES, cache_folder, is_cached

PACKAGE = Path(testbench.linalg.__file__).resolve().parent


def _python(code: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def test_a_cold_cache_is_said_once_per_process_then_stays_quiet(tmp_path):
    """Two kernel modules, cold, in a fresh NUMBA_CACHE_DIR: one line naming the cache folder; the same
    imports again load the cache and print nothing."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = "import testbench.linalg, testbench.model.kernels"
    first = _python(code, tmp_path, env)
    assert first.returncode == 0, first.stderr
    lines = first.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("testbench: compiling the closed loop's numba kernels into "
                                                   f"{tmp_path / 'numba'}"), first.stderr
    assert "once" in lines[0]
    second = _python(code, tmp_path, env)
    assert second.returncode == 0 and second.stderr == ""
    check = _python("from pathlib import Path; import testbench.linalg as m; from testbench.kernelcache import "
                    "is_cached; print(is_cached(Path(m.__file__)))", tmp_path, env)
    assert check.stdout.strip() == "True"


def test_a_changed_kernel_source_is_cold_again(tmp_path):
    """numba's own staleness rule: a kernel module beside a writable __pycache__ is cached there; once its source
    changes, its cache no longer counts and the note comes back."""
    module = tmp_path / "mykernels.py"
    module.write_text((PACKAGE / "linalg.py").read_text(encoding="utf-8"), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = "import mykernels"
    assert "compiling" in _python(code, tmp_path, env).stderr
    assert is_cached(module) and cache_folder(module) == tmp_path / "__pycache__"
    assert _python(code, tmp_path, env).stderr == ""
    module.write_text(module.read_text(encoding="utf-8") + "\n# changed\n", encoding="utf-8")
    assert not is_cached(module)
    assert "compiling" in _python(code, tmp_path, env).stderr


def test_every_cached_kernel_module_says_so():
    """Each module with `cache=True` kernels calls `note_compiling(__file__)` before them, and is listed."""
    with_kernels = sorted(p for p in PACKAGE.rglob("*.py") if "@numba.njit" in p.read_text(encoding="utf-8"))
    listed = sorted(PACKAGE.parent.joinpath(*m.split(".")).with_suffix(".py") for m in KERNEL_MODULES)
    assert with_kernels == listed
    for path in with_kernels:
        text = path.read_text(encoding="utf-8")
        assert text.index("note_compiling(__file__)") < text.index("@numba.njit"), path
