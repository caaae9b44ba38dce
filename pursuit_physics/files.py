"""Atomic file writes: a temporary file in the same folder, fsync, rename. Never a half-written file.

A write that fails (a full disk, a read-only file system, a file where a folder should be)
raises :class:`StorageError`, an ``OSError`` whose one-line message names the path.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

__all__ = ["StorageError", "atomic_write", "current_umask", "safe_name", "storage_error"]


class StorageError(OSError):
    """A file or folder could not be written; the message names the path and the reason."""


def storage_error(path: Path, exc: OSError, what: str = "cannot write") -> StorageError:
    """A :class:`StorageError` for ``exc`` raised while writing ``path``."""
    if isinstance(exc, StorageError):
        return exc
    reason = exc.strerror or str(exc) or type(exc).__name__
    return StorageError(f"{path}: {what}: {reason}")  # the file meant, not a temporary one


def current_umask() -> int:
    """The process's file creation mask (reading it means setting it: set it back at once)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (readers see the old file or the new one, never a part)."""
    path = Path(path)
    try:
        if path.is_dir():
            raise IsADirectoryError(21, "is a folder, not a file", str(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise storage_error(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp makes 0600 files; give the usual permissions
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise storage_error(path, exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        dir_fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory file descriptors
        return
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dir_fd)


def safe_name(name: str) -> str:
    """A name made safe as a file or folder name (no separators, no leading dot)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).lstrip(".") or "map"
