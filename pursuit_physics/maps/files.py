"""Reading map files: regular files only, bounded in size, text as UTF-8."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .model import MAX_FILE_BYTES, MapError

__all__ = ["read_file", "read_text"]

_FILE_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a named pipe"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def read_file(path: Path, limit: int, what: str) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; anything else is a MapError.

    The type is checked before the file is opened (a named pipe would block the open, a
    device would never end) and again on the open file, and no more than ``limit + 1``
    bytes are ever read.
    """

    def check(info: os.stat_result) -> None:
        if not stat.S_ISREG(info.st_mode):
            kind = next((name for test, name in _FILE_KINDS if test(info.st_mode)), "not a regular file")
            raise MapError(f"{path}: is {kind}, not a {what}")
        if info.st_size > limit:
            raise MapError(f"{path}: {info.st_size} bytes, more than the {what} limit of {limit} bytes")

    try:
        check(path.stat())
        with open(path, "rb") as f:
            check(os.fstat(f.fileno()))
            raw = f.read(limit + 1)
    except OSError as exc:
        raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > limit:  # it grew while being read
        raise MapError(f"{path}: more than the {what} limit of {limit} bytes")
    return raw


def read_text(path: Path) -> str:
    """A map file's text: at most ``MAX_FILE_BYTES``, UTF-8, no NUL byte, not empty."""
    raw = read_file(path, MAX_FILE_BYTES, "map file")
    if b"\x00" in raw:
        raise MapError(f"{path}: binary content (a NUL byte), not a text map")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark is not content
    if not text.strip():
        raise MapError(f"{path}: empty map file")
    return text
