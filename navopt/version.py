"""navopt's version, in a module of its own so that every part can record it in what it writes
without importing the package's top level (which imports those parts)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("navopt")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
