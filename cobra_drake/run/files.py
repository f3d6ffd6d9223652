"""Files that are either complete or not there: written under a temporary name beside
the target, then renamed into place."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_path(path: Path):
    """A temporary path beside `path`; `commit(tmp, path)` renames it into place."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    return Path(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp makes files readable by their owner alone; a run's files are ordinary ones.
FILE_MODE = 0o666 & ~_umask()


def commit(tmp: Path, path: Path) -> Path:
    """Moves a finished temporary file into place (one rename: never half a file)."""
    os.chmod(tmp, FILE_MODE)
    os.replace(tmp, path)
    return path


def write_text(path: Path, text: str) -> Path:
    """Writes `text` to `path` atomically (a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = atomic_path(path)
    try:
        tmp.write_text(text)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return commit(tmp, path)
