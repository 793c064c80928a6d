"""Telling the user that numba is compiling, and how far it has got.

The step's kernels are compiled by numba the first time a run calls them and cached on
disk (``__pycache__`` or ``NUMBA_CACHE_DIR``), so a new machine (or a new version)
spends its first run's start compiling. Without a word that looks like a hang.
:class:`CompileNotice` listens to numba's ``numba:compile`` event, which numba fires
only for a real compilation (not for a cache load), and reports each top-level kernel
as it is compiled: on a terminal one line updated in place, elsewhere a line every few
seconds, then one closing line with the count and time. One kernel can take half a
minute on a slow machine, so a background thread keeps the report going while it
compiles (the terminal line's seconds, or a "still compiling" line every 5 s). A run
whose kernels are all cached prints nothing.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, TextIO

from numba.core import event

__all__ = ["CompileNotice"]

HEADER = "compiling kernels, once per machine (numba caches them for later runs)"
EVERY = 5.0  # seconds between lines in a log


class CompileNotice(event.Listener):
    """Context manager reporting numba compilations on ``stream`` (default stderr).

    Args:
        stream: where to write.
        quiet: report nothing (the listener is still a no-op context manager).
    """

    def __init__(self, stream: TextIO | None = None, quiet: bool = False) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.depth = 0
        self.count = 0  # top-level kernels compiled
        self.seconds = 0.0  # time spent compiling them
        self.total = 0.0  # every second spent compiling since this notice began, late ones too
        self._t_start = 0.0
        self._last_line = 0.0
        self._open = False  # a tty line is being updated
        self._late = False  # the report is closed: later kernels get a line each
        self._name = ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None

    # numba's listener interface: every compilation, nested ones included
    def on_start(self, ev: Any) -> None:
        if self.depth == 0 and self._late:
            self._t_start = time.perf_counter()
            self._name = _name(ev)
        elif self.depth == 0:
            self._t_start = time.perf_counter()
            if self.count == 0 and not self.quiet:
                self._write(f"{HEADER} ...", final=False)
                self._last_line = self._t_start
            self._name = _name(ev)
            if self.tty and not self.quiet:
                self._write(f"{HEADER}: {self.count} done, now {self._name}", final=False)
            if self._beat is None and not self.quiet:
                self._beat = threading.Thread(target=self._beating, daemon=True)
                self._beat.start()
        self.depth += 1

    def tick(self, now: float) -> None:
        """The heartbeat: while a kernel compiles, say so (on a terminal, its seconds on
        the line; in a log, a line once ``EVERY`` seconds have passed since the last)."""
        if self.quiet or self._late or self.depth == 0:
            return
        spent = now - self._t_start
        if self.tty:
            self._write(
                f"{HEADER}: {self.count} done, now {self._name} ({spent:.0f} s)", final=False
            )
        elif now - self._last_line >= EVERY:
            self._last_line = now
            on_it = f"{spent:.0f} s on it" if spent >= 1.0 else "just started"
            self._write(
                f"  still compiling {self._name} ({on_it}; "
                f"{self.count} kernel{'' if self.count == 1 else 's'} done before it, "
                f"in {self.seconds:.0f} s)"
            )

    def _beating(self) -> None:
        while not self._stop.wait(1.0):
            self.tick(time.perf_counter())

    def on_end(self, ev: Any) -> None:
        self.depth -= 1
        if self.depth:
            return
        now = time.perf_counter()
        self.total += now - self._t_start
        if self._late:  # after the report: one line per kernel, e.g. the CSV formatter
            if not self.quiet:
                self._write(f"{HEADER}: {self._name} in {now - self._t_start:.1f} s")
            return
        self.count += 1
        self.seconds += now - self._t_start
        if self.quiet:
            return
        if self.tty:
            self._write(f"{HEADER}: {self.count} done ({self.seconds:.0f} s)", final=False)
        elif now - self._last_line >= 5.0:
            self._last_line = now
            self._write(
                f"  {self.count} kernels compiled ({self.seconds:.0f} s), last {self._name}"
            )

    def finish(self) -> None:
        """Close the report with a summary line (if anything was compiled); a kernel
        compiled later gets a line of its own."""
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
        if self.count and not self.quiet:
            self._write(
                f"compiled {self.count} kernel{'s' if self.count > 1 else ''} in "
                f"{self.seconds:.1f} s (cached from now on)"
            )
        if self.count:
            self._late = True
        self.count, self.seconds = 0, 0.0

    def _write(self, text: str, final: bool = True) -> None:
        with self._lock:
            if self.tty:
                self.stream.write("\r" + text + "\033[K" + ("\n" if final else ""))
                self._open = not final
            else:
                self.stream.write(text + "\n")
            self.stream.flush()

    def __enter__(self) -> CompileNotice:
        event.register("numba:compile", self)
        return self

    def __exit__(self, *exc: object) -> None:
        event.unregister("numba:compile", self)
        self.finish()


def _name(ev: Any) -> str:
    d = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
    f = getattr(d, "py_func", None)
    return f"{f.__module__.rsplit('.', 1)[-1]}.{f.__name__}" if f is not None else "a kernel"
