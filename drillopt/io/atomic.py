"""Writing a result without losing it: to a temporary file beside the target, then a rename.

A reader never sees a half-written file, and a write that fails (a full disk, a folder made
read-only meanwhile) leaves the old file as it was; :func:`write_result` then writes the result
to the system's temporary folder instead and says where it went.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["ResultNotWritten", "write_atomic", "write_result"]


class ResultNotWritten(OSError):
    """The result could not be written where asked; ``fallback`` is where it went (or None)."""

    def __init__(self, message: str, fallback: Path | None) -> None:
        super().__init__(message)
        self.fallback = fallback


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path`` (same suffix), then rename it to
    ``path``; the temporary file is removed if the write fails."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        write(tmp)
        # mkstemp makes the file private (0600): give it the mode a plain open() would have
        os.chmod(tmp, path.stat().st_mode & 0o777 if path.exists() else 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_result(path: str | os.PathLike[str], write: Callable[[Path], object], what: str) -> Path:
    """:func:`write_atomic`, and on failure the same result in the temporary folder.

    Raises
    ------
    ResultNotWritten
        When ``path`` could not be written; its message says where the result went.
    """
    path = Path(path)
    try:
        return write_atomic(path, write)
    except OSError as err:
        fallback: Path | None = Path(tempfile.mkdtemp(prefix="drillopt-")) / path.name
        try:
            write(fallback)
        except OSError:
            fallback = None
        where = f"it was written to {str(fallback)!r} instead" if fallback else "it is lost"
        raise ResultNotWritten(
            f"{what} could not be written to {str(path)!r} ({err.strerror or err}); {where}",
            fallback,
        ) from None
