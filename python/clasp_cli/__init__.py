"""CLASP toolkit: software of a cluster-level selective blueberry-picking robot."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("clasp")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
