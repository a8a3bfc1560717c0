"""What the commands print: JSON (numpy arrays as lists, no NaN) and the progress line."""

from __future__ import annotations

import json
import shutil
import sys
import time
from typing import Any, Callable, TextIO

import numpy as np


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    raise TypeError(f'not JSON serializable: {type(obj).__name__}')


def dump_json(obj: Any) -> str:
    """``obj`` as indented JSON; numpy values as Python ones; a NaN is an error, not output."""
    return json.dumps(obj, default=_json_default, indent=2, allow_nan=False)


def validation_dict(result) -> dict[str, Any]:
    """Return a validation result as the JSON ``planar_arm validate --json`` prints."""
    out = result.to_dict()
    for key in ('equilibria', 'equilibria_search'):
        if out.get(key) is None:
            out.pop(key, None)
    return out


# Progress of the long commands (reproduce, sweep, bench): one line on stderr, redrawn in place,
# only where stderr is a terminal. Elsewhere (a pipe, a file, CI's log) nothing: the output a
# script reads is stdout's, and a log is not filled with redrawn lines. tqdm formats the line
# (bar, counts, elapsed, remaining); the clock and the stream are this class's, so a test can
# give its own.
BAR_FORMAT = ('{desc}: {percentage:3.0f}%|{bar}| {completed}/{total_fmt} {unit} '
              '[{elapsed}, ETA {remaining}]{postfix}')
REDRAW_S = 0.1  # at most ten redraws a second: a display rate, nothing is computed from it


def is_terminal(stream: Any) -> bool:
    """Return whether ``stream`` is a terminal (what a progress line needs)."""
    isatty = getattr(stream, 'isatty', None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


class Progress:
    """Done/total of a long command, with elapsed time and ETA, on one line of stderr.

    ``set(done)`` or ``advance(n)`` as work completes (``done`` may be fractional: a sweep's
    grid points part-way through); ``note(text)`` names what runs now. The ETA is the remaining
    work at the average rate so far (work done / time elapsed), '?' before any is done. Shown
    only when ``stream`` is a terminal and not ``quiet``; otherwise every call does nothing.
    Closing (or leaving the ``with`` block) clears the line.
    """

    def __init__(self, desc: str, total: float, unit: str, quiet: bool = False,
                 stream: TextIO | None = None, clock: Callable[[], float] = time.monotonic,
                 columns: int | None = None) -> None:
        self.desc, self.total, self.unit = desc, total, unit
        self.stream = sys.stderr if stream is None else stream
        self.shown = not quiet and is_terminal(self.stream)
        self.clock, self.columns = clock, columns
        self.done, self.text = 0.0, ''
        self.start = clock()
        self._drawn_at: float | None = None
        self._width = 0  # of the line on screen: a shorter one is padded over it

    def __enter__(self) -> 'Progress':
        self._draw(force=True)
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()

    def set(self, done: float) -> None:
        """``done`` units of the total are complete."""
        self.done = min(float(done), float(self.total))
        self._draw(force=self.done >= self.total)

    def advance(self, n: float = 1.0) -> None:
        """``n`` more units are complete."""
        self.set(self.done + n)

    def note(self, text: str) -> None:
        """Show what runs now after the counts."""
        self.text = text
        self._draw(force=True)

    def eta_s(self) -> float | None:
        """Seconds left at the average rate so far; None before any work is done."""
        if self.done <= 0:
            return None
        return (self.clock() - self.start) * (self.total - self.done) / self.done

    def line(self) -> str:
        """Return the progress line as drawn now (without the carriage return)."""
        from tqdm import tqdm  # here: `planar_arm --help` does not load it
        columns = self.columns or shutil.get_terminal_size().columns
        # columns - 1: a line that fills the terminal would wrap in some of them
        return tqdm.format_meter(
            self.done, self.total, self.clock() - self.start, ncols=columns - 1,
            prefix=self.desc, unit=self.unit, bar_format=BAR_FORMAT, ascii=not self._unicode(),
            postfix=self.text or None, completed=int(self.done))

    def _unicode(self) -> bool:
        # the bar's block characters need a terminal that takes UTF-8
        return 'utf' in (getattr(self.stream, 'encoding', None) or '').lower()

    def close(self) -> None:
        """Clear the line (the command's own output follows on a clean one)."""
        if self.shown and self._drawn_at is not None:
            self.stream.write('\r' + ' ' * self._width + '\r')
            self.stream.flush()
        self.shown = False

    def _draw(self, force: bool = False) -> None:
        if not self.shown:
            return
        now = self.clock()
        if not force and self._drawn_at is not None and now - self._drawn_at < REDRAW_S:
            return
        text = self.line()
        self.stream.write('\r' + text.ljust(self._width))
        self.stream.flush()
        self._width, self._drawn_at = len(text), now
