"""Keep numba's on-disk cache of the package's kernels from outliving the sources they came from.

numba stamps a cached function with its own file's modification time and size, not with the files
of the functions it calls. A kernel whose callee lives in another file and changed (a ``git pull``
or an edit of a checkout) would load its old machine code, callee and all, with arguments laid
out anew: a wrong result or a crash. So at import the package hashes its own sources and, where
the hash differs from the one its cache was made from, removes the cache (numba compiles again on
first use, as after an install). It costs a few milliseconds; any error is ignored, since numba then
still works, as it did before this check.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

__all__ = ["check_kernel_cache"]

_PACKAGE = Path(__file__).resolve().parent
_STAMP = "pursuit_physics_sources.sha256"


def _sources_digest() -> str:
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _cache_dirs() -> list[Path]:
    """Where numba keeps this package's cache: the ``__pycache__`` folders beside the sources, and
    their mirror under ``NUMBA_CACHE_DIR`` when it is set."""
    dirs = [p for p in _PACKAGE.rglob("__pycache__") if p.is_dir()]
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        mirror = Path(root) / _PACKAGE.relative_to(_PACKAGE.anchor)
        if mirror.is_dir():
            dirs += [mirror, *(p for p in mirror.rglob("*") if p.is_dir())]
    return dirs


def check_kernel_cache() -> None:
    """Remove the package's numba cache if its sources changed since it was made (see the module)."""
    with contextlib.suppress(OSError, ValueError, ImportError):
        import fcntl

        stamp_dir = _PACKAGE / "__pycache__"
        stamp_dir.mkdir(exist_ok=True)
        digest = _sources_digest()
        stamp = stamp_dir / _STAMP
        if stamp.is_file() and stamp.read_text() == digest:
            return
        with open(stamp_dir / (_STAMP + ".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # test processes start at once: one clears, once
            if stamp.is_file() and stamp.read_text() == digest:
                return
            for folder in _cache_dirs():
                for entry in [*folder.glob("*.nbi"), *folder.glob("*.nbc")]:
                    entry.unlink(missing_ok=True)
            partial = stamp.with_suffix(f".{os.getpid()}.tmp")
            partial.write_text(digest)
            partial.replace(stamp)
