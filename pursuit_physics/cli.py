"""The ``pursuit-physics`` command line.

Errors in user input print one line and exit non-zero, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .maps import MapError, MapWarning, load_map

log = logging.getLogger("pursuit_physics")


class UsageError(Exception):
    """A bad flag value; exits with status 2."""


def _fail(message: str, status: int) -> int:
    print(f"pursuit-physics: error: {message}", file=sys.stderr)
    return status


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    print(f"pursuit-physics: warning: {message}", file=sys.stderr)


# --------------------------------------------------------------------------- map


def cmd_map_check(args: argparse.Namespace) -> int:
    try:
        game_map = load_map(args.file)
    except MapError as exc:
        return _fail(str(exc), 1)
    print(game_map.summary())
    return 0


def cmd_map_show(args: argparse.Namespace) -> int:
    from .render import map_image, write_png

    try:
        game_map = load_map(args.file)
    except MapError as exc:
        return _fail(str(exc), 1)
    if args.size < 64:
        raise UsageError(f"--size must be at least 64, got {args.size}")
    out = Path(args.out) if args.out else Path(f"{game_map.name}.png")
    write_png(out, map_image(game_map, size=args.size))
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pursuit-physics", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"pursuit-physics {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    map_parser = sub.add_parser("map", help="check or draw map files")
    map_sub = map_parser.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
    check = map_sub.add_parser("check", help="validate a map and print a one-line summary")
    check.add_argument("file", help="map file (.txt, .yaml, .yml) or bundled map name")
    check.set_defaults(func=cmd_map_check)
    show = map_sub.add_parser("show", help="draw a map with its spawn cells to a PNG")
    show.add_argument("file", help="map file or bundled map name")
    show.add_argument("--out", help="PNG to write (default: NAME.png)")
    show.add_argument("--size", type=int, default=640, help="pixels along the longer side (default 640)")
    show.set_defaults(func=cmd_map_show)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    warnings.simplefilter("always", MapWarning)
    warnings.showwarning = _show_warning
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        return _fail(str(exc), 2)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
