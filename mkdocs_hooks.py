"""mkdocs hooks: the site's home page is the README, one text in both places.

``docs/index.md`` holds one line, ``--8<-- "README.md"``; this hook puts the README there and makes
its links, written for the repository (``docs/paper.md``, ``CHANGELOG.md``), the site's
(``paper.md``, ``changelog.md``); ``docs/changelog.md`` includes ``CHANGELOG.md`` the same way.
"""

from __future__ import annotations

import re
from pathlib import Path

_INCLUDE = re.compile(r'^--8<-- "(?P<path>[^"]+)"\s*$', re.MULTILINE)
_REPOSITORY_LINK = re.compile(r"\]\(docs/")
_CHANGELOG_LINK = "](CHANGELOG.md"  # the root's changelog is the site's changelog.md (docs/changelog.md includes it)


def included(markdown: str, root: Path) -> str:
    """``markdown`` with each ``--8<-- "FILE"`` line replaced by FILE (relative to ``root``), its
    ``docs/`` links made relative to the docs folder."""

    def text(match: re.Match[str]) -> str:
        text = (root / match.group("path")).read_text(encoding="utf-8")
        return _REPOSITORY_LINK.sub("](", text).replace(_CHANGELOG_LINK, "](changelog.md")

    return _INCLUDE.sub(text, markdown)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001, ARG001 - mkdocs' hook signature
    return included(markdown, Path(config["config_file_path"]).parent)
