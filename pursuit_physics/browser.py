"""A replay page in a real browser: headless Chromium driven by Playwright, as a user would drive it.

The suite's browser test and the docs' screenshots both go through :class:`ReplayPage`, so a
screenshot in the docs shows what the test checked. It needs the ``[test]`` extra (Playwright for
Python) and a Chromium: Debian's ``chromium`` package (``/usr/bin/chromium``) or the path in
``PURSUIT_PHYSICS_CHROMIUM``; Playwright downloads no browser of its own here.

``python -m pursuit_physics.browser PAGE --step 10 --out shot.png`` takes a screenshot of a replay
page at a step.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path
from typing import Any

__all__ = ["BrowserError", "ReplayPage", "chromium_path", "main"]

CHROMIUM_FLAGS = (
    "--no-sandbox",  # root in a container has no user namespace for the sandbox
    "--disable-gpu",
    "--disable-background-networking",  # no network here: nothing to fetch
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)


class BrowserError(RuntimeError):
    """No browser to drive (a one-line reason that says what to install)."""


def chromium_path() -> str | None:
    """The Chromium to drive: ``PURSUIT_PHYSICS_CHROMIUM``, else ``chromium`` on the PATH."""
    given = os.environ.get("PURSUIT_PHYSICS_CHROMIUM")
    if given:
        return given if Path(given).is_file() else None
    return shutil.which("chromium") or shutil.which("chromium-browser")


class ReplayPage:
    """A replay page open in headless Chromium; collects every console error and page error.

    Use as a context manager: ``with ReplayPage(path) as page: page.press("ArrowRight")``.
    """

    def __init__(self, path: str | Path, width: int = 1280, height: int = 900) -> None:
        self.path = Path(path).resolve()
        self.size = {"width": width, "height": height}
        self.errors: list[str] = []
        self._playwright: Any = None
        self._browser: Any = None
        self.page: Any = None

    def __enter__(self) -> ReplayPage:
        try:
            from playwright.sync_api import sync_playwright
        except ImportError:
            raise BrowserError("driving a browser needs Playwright: pip install 'pursuit_physics[test]'") from None
        executable = chromium_path()
        if executable is None:
            raise BrowserError("no Chromium found: install Debian's chromium (apt-get install chromium)")
        self._playwright = sync_playwright().start()
        try:
            self._browser = self._playwright.chromium.launch(executable_path=executable, args=list(CHROMIUM_FLAGS))
            self.page = self._browser.new_page(viewport=self.size)
            self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
            self.page.on("pageerror", lambda e: self.errors.append(str(e)))
            self.page.goto(self.path.as_uri())
            self.page.wait_for_selector("body[data-ready='1'], #error", timeout=20_000)
            if self.page.query_selector("#error") is not None:
                raise BrowserError(f"{self.path}: {self.page.text_content('#error')}")
        except Exception:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self._browser is not None:
            self._browser.close()
        if self._playwright is not None:
            self._playwright.stop()
        self._browser = self._playwright = None

    def press(self, key: str, times: int = 1) -> None:
        for _ in range(times):
            self.page.keyboard.press(key)

    def step(self) -> int:
        """The step the page's counter shows."""
        return int(self.page.text_content("#step"))

    def scrub_to(self, step: int) -> None:
        """Drag the timeline to ``step`` (sets the scrubber and fires its input event)."""
        self.page.eval_on_selector(
            "#scrubber", "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input')); }", step
        )

    def choose_episode(self, index: int) -> None:
        self.page.select_option("#episode", str(index))

    def shown_state(self, agent: int) -> tuple[int, ...]:
        """The discrete state agent ``agent``'s panel shows."""
        return tuple(int(v) for v in self.page.get_attribute(f"#agent-{agent}", "data-state").split(","))

    def shown_values(self, agent: int) -> list[float]:
        """The action values agent ``agent``'s panel shows (empty where it shows none)."""
        texts = self.page.eval_on_selector_all(f"#agent-{agent} .bar", "els => els.map(e => e.dataset.value)")
        return [float(v) for v in texts]

    def text(self, selector: str) -> str:
        return self.page.text_content(selector) or ""

    def screenshot(self, out: str | Path) -> Path:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        self.page.screenshot(path=str(out), full_page=True)
        return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pursuit_physics.browser", description=__doc__.split("\n\n")[0])
    parser.add_argument("page", help="a replay page (pursuit-physics replay RUN)")
    parser.add_argument("--out", required=True, help="the PNG to write")
    parser.add_argument("--step", type=int, default=10, help="the step to show (pressing the right arrow)")
    parser.add_argument("--episode", type=int, default=0, help="the episode of the page's picker")
    parser.add_argument("--belief-of", type=int, default=None, help="the agent whose belief is shown")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=900)
    args = parser.parse_args(argv)
    if not Path(args.page).is_file():
        print(f"{args.page}: no such replay page", file=sys.stderr)
        return 2
    try:
        with ReplayPage(args.page, args.width, args.height) as page:
            if args.episode:
                page.choose_episode(args.episode)
            if args.belief_of is not None:
                page.page.select_option("#belief-of", str(args.belief_of))
            page.page.evaluate("document.activeElement && document.activeElement.blur()")
            page.press("ArrowRight", args.step)
            out = page.screenshot(args.out)
            if page.errors:
                print(f"{args.page}: the page logged errors: {page.errors[0]}", file=sys.stderr)
                return 1
    except BrowserError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"wrote {out} (step {args.step})")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
