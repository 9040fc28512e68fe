"""The package version, from the installed distribution's metadata (`pyproject.toml` is the one source)."""
from importlib.metadata import PackageNotFoundError, version

try:
    VERSION = version("testbench")
except PackageNotFoundError:  # a source tree on sys.path that was never installed
    VERSION = "0+unknown"
