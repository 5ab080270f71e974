"""Progress of long commands on stderr: a bar on a terminal, one-line updates otherwise.

:class:`Progress` counts named steps (``step``), a fraction of a span of steps
(``fraction``, for an integrator's progress) or an absolute count (``update``). On a terminal it
is a tqdm bar that disappears when closed; when stderr is not a terminal (a log file, a CI job)
it writes one line ``desc: k/N (p %) what`` per update, at most one every ``interval`` seconds
and the first ``interval`` seconds after the start (a short command stays quiet), so a long
run in a batch job shows that it is alive and where it is.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

#: seconds between the one-line updates when stderr is not a terminal
INTERVAL = 10.0


class Progress:
    """Progress over ``steps`` named steps (module docstring)."""

    def __init__(self, steps: int, desc: str, interval: float = INTERVAL,
                 stream: TextIO | None = None):
        self.stream = stream or sys.stderr
        self.desc, self.total, self.done, self.interval = desc, max(int(steps), 1), 0.0, interval
        self.bar = None
        self._last = time.monotonic()
        isatty = getattr(self.stream, "isatty", None)
        if isatty is not None and isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, desc=desc, file=self.stream, leave=False,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}")

    def step(self, what: str) -> None:
        """One step done, ``what`` the work that follows or was done."""
        self.update(self.done + 1, what)

    def update(self, done: float, what: str = "", total: int | None = None) -> None:
        """``done`` of ``total`` (default: the steps given) steps done."""
        if total is not None:
            self.total = max(int(total), 1)
        self.done = min(float(done), float(self.total))
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.n = self.done
            self.bar.set_postfix_str(what[:40], refresh=False)
            self.bar.refresh()
            return
        now = time.monotonic()
        if now - self._last < self.interval:
            return
        self._last = now
        count = f"{self.done:.0f}" if self.done == int(self.done) else f"{self.done:.1f}"
        text = f"{self.desc}: {count}/{self.total} ({100.0 * self.done / self.total:.0f} %)"
        self.stream.write(f"{text} {what}".rstrip() + "\n")
        self.stream.flush()

    def fraction(self, base: int, span: int) -> Callable[[float], None]:
        """A callback ``f(fraction)`` advancing from step ``base`` over ``span`` steps."""
        def update(frac: float) -> None:
            self.update(base + frac * span, f"{frac:.0%} of the time span")
        return update

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
