"""cobra_drake: a Drake model-and-control workbench for COBRA, the tumbling snake robot."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("cobra_drake")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.1.0"
