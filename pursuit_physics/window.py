"""A window that shows an env's frames, for ``render_mode="human"``.

opencv-python-headless has no GUI, so the window is matplotlib's (its Tk backend where the
current backend draws only to files). On a machine without a display the env refuses
``render_mode="human"`` in one line at construction.
"""

from __future__ import annotations

import os
import sys

import numpy as np

__all__ = ["HumanWindow", "check_display"]

_FILE_BACKENDS = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}


def check_display() -> None:
    """Raise ValueError (one line) when no window can be opened here."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError(
            "render_mode='human' needs a display and none is set (DISPLAY, WAYLAND_DISPLAY); "
            "use render_mode='rgb_array' on a headless machine"
        )


class HumanWindow:
    """One matplotlib window showing RGB frames at ``fps`` frames per second."""

    def __init__(self, title: str, fps: float) -> None:
        check_display()
        import matplotlib
        import matplotlib.pyplot as plt

        if matplotlib.get_backend().lower() in _FILE_BACKENDS:
            try:
                plt.switch_backend("TkAgg")
            except ImportError as exc:
                raise ValueError(f"render_mode='human' needs an interactive matplotlib backend (Tk): {exc}") from None
        self._plt = plt
        self.figure, self.axes = plt.subplots(num=title)
        self.figure.subplots_adjust(0, 0, 1, 1)
        self.axes.set_axis_off()
        self._image = None
        self._pause = 1.0 / fps

    def show(self, frame: np.ndarray) -> None:
        """Draw ``frame`` (RGB ``uint8``) and let the window process its events for one frame's time."""
        if self._image is None:
            self._image = self.axes.imshow(frame, interpolation="nearest")
            height, width = frame.shape[:2]
            self.figure.set_size_inches(width / self.figure.dpi, height / self.figure.dpi)
            self._plt.show(block=False)
        else:
            self._image.set_data(frame)
        self.figure.canvas.draw_idle()
        self._plt.pause(self._pause)

    @property
    def is_open(self) -> bool:
        return self._plt.fignum_exists(self.figure.number)

    def close(self) -> None:
        self._plt.close(self.figure)
