"""Errors that the command line reports as one line, without a traceback."""


def first_line(e: BaseException) -> str:
    """The first line of an exception's message (its type name if it has none)."""
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


class CobraDrakeError(Exception):
    """Base class of the errors a user can cause and fix."""


class ConfigError(CobraDrakeError, ValueError):
    """A scenario or model config has an unknown field or an impossible value."""


class SimulationDiverged(CobraDrakeError, RuntimeError):
    """A simulation blew up (NaN state, runaway penetration, solver failure).

    `time` is the simulated time (s) at which it stopped; logs up to then are kept.
    """

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time


class OutputError(CobraDrakeError):
    """An output location cannot be used (a file where a folder is wanted, not
    writable, an earlier run in it): checked before any simulation starts."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an interruption: the run stops as for Ctrl-C and keeps
    what it computed (the command exits 143)."""
