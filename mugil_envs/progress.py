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
    """``tqdm(iterable, **kwargs)``, at most one update every :data:`LOG_INTERVAL` s when stderr is not a TTY.

    Then ``set_postfix`` does not redraw either (tqdm's redraws on every call, whatever ``mininterval``
    says): the postfix shows at the next timed update. Move the bar with ``update``, not by setting
    ``n`` and calling ``refresh``, which redraws at once.
    """
    from tqdm import tqdm

    if sys.stderr.isatty():
        return tqdm(iterable, **kwargs)
    kwargs.setdefault("mininterval", LOG_INTERVAL)
    kwargs.setdefault("maxinterval", LOG_INTERVAL * 4)

    class LogBar(tqdm):
        def set_postfix(self, ordered_dict=None, refresh=True, **postfix):  # noqa: ARG002 (tqdm's signature)
            super().set_postfix(ordered_dict, refresh=False, **postfix)

    return LogBar(iterable, **kwargs)
