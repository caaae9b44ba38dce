"""Keep numba's on-disk cache of the package's kernels from outliving the sources they came from.

numba stamps a cached function with its own file's modification time and size, not with the files
of the functions it calls. A kernel whose callee lives in another file and changed (a ``git pull``
or an edit of a checkout) would load its old machine code, callee and all, with arguments laid
out anew: a wrong result or a crash. So at import the package hashes its own sources, and:

- its kernels' cache entries are stamped with that hash too (a cache locator placed before
  numba's own), so an entry made from other sources, even by a process that had imported them
  before they changed and saved its entry later, is never loaded: numba compiles again;
- where the hash differs from the one the cache was last cleaned for, the stale files are removed;
- a cache entry of a kernel is saved and loaded under a file lock: numba names a new entry's data
  file after the entries its index lists, so two processes that compile two signatures of one
  kernel at once (test processes, a sweep's pool) could both write ``f.1.nbc`` and leave an index
  that gives one signature the other's machine code (a crash).

It costs a few milliseconds; any error is ignored, since numba then still works, as it did before.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path
from typing import Any

__all__ = ["check_kernel_cache", "has_machine_code", "stamp_kernels"]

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


class _SourcesLocator:
    """numba's cache locator for a kernel of this package, as numba would pick it, whose source
    stamp also holds the digest of every source of the package at this process's import."""

    digest = ""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def get_source_stamp(self) -> Any:
        return (self._inner.get_source_stamp(), self.digest)

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> _SourcesLocator | None:
        if not _in_package(py_file):
            return None
        for locator_class in _numba_locators:
            inner = locator_class.from_function(py_func, py_file)
            if inner is not None:
                _package_cache_paths.add(inner.get_cache_path())
                return cls(inner)
        return None


_package_cache_paths: set[str] = set()
"""the folders that hold this package's kernels' cache entries"""


def _locked(method: Any, exclusive: bool) -> Any:
    """``method`` of numba's ``IndexDataCacheFile`` under a lock of its folder, for this package's
    folders (an exclusive one to save, a shared one to load)."""
    import fcntl

    def run(self: Any, *args: Any) -> Any:
        folder = getattr(self, "_cache_path", None)
        if folder not in _package_cache_paths:
            return method(self, *args)
        try:
            lock = open(os.path.join(folder, "pursuit_physics_kernels.lock"), "a")  # noqa: SIM115
        except OSError:
            return method(self, *args)
        with lock:
            fcntl.flock(lock, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
            return method(self, *args)

    return run


def _in_package(py_file: str) -> bool:
    """Whether ``py_file`` is one of this package's sources."""
    try:
        return Path(py_file).resolve().is_relative_to(_PACKAGE)
    except (OSError, ValueError):
        return False


_numba_locators: list[Any] = []


_imported_digest = ""
"""the digest of the package's sources when this process imported it"""


def stamp_kernels() -> None:
    """Put :class:`_SourcesLocator`, with the digest of the sources imported, before numba's own
    locators (once: the import's digest is the one this process's kernels come from)."""
    with contextlib.suppress(OSError, ImportError, AttributeError):  # a numba without these internals
        _stamp_kernels(_imported_digest or _sources_digest())


def _stamp_kernels(digest: str) -> None:
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # named so since numba 0.59
    classes = impl._locator_classes
    if _SourcesLocator not in classes:
        _SourcesLocator.digest = digest
        _numba_locators[:] = list(classes)
        classes.insert(0, _SourcesLocator)
        files = caching.IndexDataCacheFile
        files.save = _locked(files.save, exclusive=True)
        files.flush = _locked(files.flush, exclusive=True)
        files.load = _locked(files.load, exclusive=False)


def check_kernel_cache() -> None:
    """Note the digest of the package's sources (which :func:`stamp_kernels` gives the kernels),
    and remove its numba cache if the sources changed since it was last cleaned (see the module)."""
    global _imported_digest
    with contextlib.suppress(OSError, ValueError, ImportError):
        import fcntl

        digest = _sources_digest()
        if not _imported_digest:
            _imported_digest = digest
        stamp_dir = _PACKAGE / "__pycache__"
        stamp_dir.mkdir(exist_ok=True)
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


def has_machine_code(kernel: Any, args: tuple[Any, ...]) -> bool:
    """Whether calling ``kernel`` (a numba dispatcher) with ``args`` would run machine code numba
    has already, compiled in this process or in its on-disk cache, rather than compile it: what a
    caller that may choose another way to do the work asks first. False where that cannot be told
    (``NUMBA_DISABLE_JIT``, a numba without these internals, an index being written)."""
    try:
        signature = tuple(kernel.typeof_pyval(arg) for arg in args)
        if signature in kernel.overloads:
            return True
        cache = kernel._cache
        key = cache._index_key(signature, kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's internals, any of which may differ: not known
        return False
