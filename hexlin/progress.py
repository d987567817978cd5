"""Progress of long runs on stderr: rate and ETA, one line redrawn on a terminal, plain
lines (every 10 % of the work or 30 s) when stderr is a file or a pipe; and the notice
that a first derivation of the equations is about to take a while."""

from __future__ import annotations

import contextlib
import math
import sys
import time


def clock(seconds: float) -> str:
    """``m:ss`` (or ``h:mm:ss``) for a duration; ``?`` when unknown.

    Parameters
    ----------
    seconds : float
        Duration (s).

    Returns
    -------
    str
    """
    if not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"


class Progress:
    """Counts finished items (weighted by their expected work) and shows rate and ETA.

    Parameters
    ----------
    label : str
        Start of every line, e.g. ``"hexlin.design"``.
    total : int
        Number of items expected.
    unit : str
        What an item is (``"designs"``, ``"points"``).
    work : float, optional
        Total expected work (same units as the ``work`` given to :meth:`update`);
        default one unit per item. The ETA follows the work, the rate the items.
    stream : file, optional
        Default ``sys.stderr``.
    enabled : bool
        False shows nothing.
    delay : float
        Show nothing before this many seconds have passed (a run shorter than that
        prints no line at all); default 0.
    """

    def __init__(self, label: str, total: int, unit: str, work: float | None = None,
                 stream=None, enabled: bool = True, delay: float = 0.0):
        self.delay = float(delay)
        self.label, self.total, self.unit, self.enabled = label, max(int(total), 1), unit, enabled
        self.work_total = float(work) if work is not None else float(self.total)
        self.stream = stream or sys.stderr
        try:
            self.terminal = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.terminal = False
        self.start = time.perf_counter()
        self.done = self.computed = 0
        self.work = 0.0
        self._shown = (0.0, 0.0)  # (work fraction, time) of the last plain line
        self._drawn = -1e9

    def update(self, count: int = 1, work: float | None = None, computed: bool = True) -> None:
        """Count ``count`` more finished items.

        Parameters
        ----------
        count : int
            Items finished.
        work : float, optional
            Their expected work (default ``count``).
        computed : bool
            False for items reused from an earlier run (not counted in the rate).
        """
        self.done += count
        self.computed += count if computed else 0
        self.work += float(count if work is None else work)
        self.show()

    def show(self, note: str = "") -> None:
        """Draw the current state (a final ``note`` such as ``(interrupted)`` ends it).

        Parameters
        ----------
        note : str
            Appended to the line; a non-empty note ends the line.
        """
        if not self.enabled:
            return
        now = time.perf_counter()
        elapsed = max(now - self.start, 1e-9)
        if elapsed < self.delay:
            return
        fraction = min(self.work / self.work_total, 1.0) if self.work_total else 1.0
        last = bool(note) or self.done >= self.total
        if self.terminal:
            if not last and now - self._drawn < 0.2:
                return
        else:
            step, when = self._shown
            if not (last or fraction >= step + 0.1 or elapsed >= when + 30.0):
                return
            self._shown = (fraction, elapsed)
        self._drawn = now
        rate = self.computed / elapsed
        eta = elapsed * (1 - fraction) / fraction if fraction > 0 else float("nan")
        line = (f"{self.label}: {self.done}/{self.total} {self.unit}, {rate:,.1f} "
                f"{self.unit}/s, elapsed {clock(elapsed)}, ETA {clock(eta)} {note}").rstrip()
        if self.terminal:
            self.stream.write("\r" + line + "\033[K" + ("\n" if last else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line on a terminal (plain lines need nothing)."""
        if self.enabled and self.terminal and self.done < self.total and self._drawn > -1e9:
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def derivation_notice(prog: str, stream=None):
    """Show, on a terminal, the one-line notice that a long first derivation starts.

    The derivation cache (:mod:`hexlin.symbolic.cache`) logs that notice on the
    ``hexlin.derivation`` logger, at INFO level, once per process, when an entry is
    missing and the equations are about to be derived (seconds, up to a minute). Inside this
    block it is printed as ``prog: deriving ...``, but only when ``stream`` is a
    terminal: a pipe or a file (scripts, tests) gets nothing.

    Parameters
    ----------
    prog : str
        Start of the line, e.g. ``"hexlin.bode"``.
    stream : file, optional
        Default ``sys.stderr`` (as it is when the block is entered).
    """
    stream = stream or sys.stderr
    try:
        terminal = bool(stream.isatty())
    except (AttributeError, ValueError):
        terminal = False
    if not terminal:
        yield
        return
    import logging

    log = logging.getLogger("hexlin.derivation")
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter(f"{prog}: %(message)s"))
    level = log.level
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)
