"""Progress display for long commands: a bar on a terminal, silence otherwise.

The bar is drawn on standard error only when it is a TTY (so logs, pipes and tests stay clean)
and can be forced off with ``quiet=True`` or the environment variable ``DDSCARA_NO_PROGRESS=1``.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Optional, TextIO


class Progress:
    """A step counter that draws ``[#####.....] 5/10 label`` on a terminal.

    Use as a context manager; call :meth:`step` after each unit of work.
    """

    def __init__(self, total: int, *, quiet: bool = False, stream: Optional[TextIO] = None, width: int = 30) -> None:
        self.total: int = max(int(total), 1)
        self.done: int = 0
        self.stream: TextIO = stream if stream is not None else sys.stderr
        self.width: int = width
        self._t0: float = time.monotonic()
        self.enabled: bool = (
            not quiet
            and os.environ.get("DDSCARA_NO_PROGRESS", "") in ("", "0")
            and hasattr(self.stream, "isatty")
            and self.stream.isatty()
        )
        self._label: str = ""

    def __enter__(self) -> "Progress":
        self._draw()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def label(self, text: str) -> None:
        """Shows ``text`` (what is being computed now) without advancing."""
        self._label = text
        self._draw()

    def step(self, label: Optional[str] = None, n: int = 1) -> None:
        """Advances by ``n`` units; ``label`` names the next piece of work."""
        self.done = min(self.done + n, self.total)
        if label is not None:
            self._label = label
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        frac = self.done / self.total
        filled = int(round(frac * self.width))
        elapsed = time.monotonic() - self._t0
        bar = "#" * filled + "." * (self.width - filled)
        line = f"\r[{bar}] {self.done}/{self.total} {elapsed:5.1f} s  {self._label}"
        cols = 100
        try:
            cols = os.get_terminal_size(self.stream.fileno()).columns or 100
        except (OSError, ValueError, AttributeError):
            pass
        self.stream.write(line[: max(cols - 1, 20)].ljust(max(cols - 1, 20)))
        self.stream.flush()

    def close(self) -> None:
        """Ends the bar line (no output when disabled)."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False
