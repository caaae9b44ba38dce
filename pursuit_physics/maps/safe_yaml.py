"""YAML for map files, hardened: plain data only, bounded in nesting and in nodes after aliases."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .model import MapError

__all__ = ["load_yaml"]

_YAML_MAX_DEPTH = 16
"""Nesting of YAML collections, aliases expanded (a map file needs 3)."""
_YAML_MAX_NODES = 2_000_000
"""YAML nodes after alias expansion (a billion-laughs document expands far past this)."""


def load_yaml(path: Path, text: str) -> Any:
    """Parse YAML into plain data, refusing what a map never needs and a hostile file uses.

    A first pass over the parser's events (iterative, so any nesting is safe to scan)
    refuses tags (``!!int``, ``!!timestamp``, ``!custom``) and collections nested deeper
    than ``_YAML_MAX_DEPTH``; the composed node graph is then measured with its aliases
    expanded, so an alias bomb is refused before anything is built from it.
    """
    import yaml

    loader_class = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

    def at(mark: Any) -> str:
        return f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)

    try:
        depth = events = 0
        for event in yaml.parse(text, Loader=loader_class):
            events += 1
            if events > _YAML_MAX_NODES:
                raise MapError(f"{at(event.start_mark)}: more than {_YAML_MAX_NODES} YAML nodes")
            if getattr(event, "tag", None) is not None:
                raise MapError(f"{at(event.start_mark)}: YAML tags such as {event.tag!r} are not allowed in maps")
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > _YAML_MAX_DEPTH:
                    raise MapError(f"{at(event.start_mark)}: YAML nested deeper than {_YAML_MAX_DEPTH} levels")
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        loader = loader_class(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _check_yaml_size(path, node)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise MapError(f"{at(mark)}: YAML syntax error: {problem}") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as exc:
        if isinstance(exc, MapError):
            raise
        # a value PyYAML accepted but cannot build (a 5,000-digit integer, a 13th month)
        detail = str(exc).split(";")[0][:100]
        raise MapError(f"{path}: unreadable YAML value ({detail})") from None


def _check_yaml_size(path: Path, root: Any) -> None:
    """Refuse a node graph that expands (aliases followed) past the node or depth limit, or loops."""
    import yaml

    def children(node: Any) -> list[Any]:
        if isinstance(node, yaml.SequenceNode):
            return list(node.value)
        if isinstance(node, yaml.MappingNode):
            return [part for pair in node.value for part in pair]
        return []

    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:  # iterative post-order walk: memoized, so shared (aliased) nodes cost once
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            kids = children(node)
            size[key] = 1 + sum(size[id(c)] for c in kids)
            depth[key] = 1 + max((depth[id(c)] for c in kids), default=0)
            if size[key] > _YAML_MAX_NODES:
                raise MapError(f"{path}: YAML aliases expand to more than {_YAML_MAX_NODES} nodes")
            if depth[key] > _YAML_MAX_DEPTH + 1:
                raise MapError(f"{path}: YAML aliases nest deeper than {_YAML_MAX_DEPTH} levels")
            continue
        if key in size:
            continue
        if key in on_path:
            raise MapError(f"{path}: a YAML alias refers to a collection that contains it")
        on_path.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children(node) if id(c) not in size)
