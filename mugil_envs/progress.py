"""Progress bars that suit a terminal and a log file alike: every long loop of the project uses :func:`progress_bar`.

On a terminal the bar redraws in place as tqdm's does. Written to a file or a CI log, where each
redraw is a new line, it updates at most every :data:`LOG_INTERVAL` seconds (and at the end), so a
training of 16000 steps leaves tens of lines in ``make run``'s log, not thousands.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["LOG_INTERVAL", "progress_bar"]

LOG_INTERVAL = 30.0
"""Seconds between a bar's updates when stderr is not a terminal."""


def progress_bar(iterable: Any = None, **kwargs: Any):
    """``tqdm(iterable, **kwargs)``, at most one update every :data:`LOG_INTERVAL` s when stderr is not a TTY."""
    from tqdm import tqdm

    if not sys.stderr.isatty():
        kwargs.setdefault("mininterval", LOG_INTERVAL)
        kwargs.setdefault("maxinterval", LOG_INTERVAL * 4)
    return tqdm(iterable, **kwargs)
