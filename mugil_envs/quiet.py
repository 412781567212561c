"""Silence exactly robosuite's three "No private macro file found" lines, printed by every process at import.

A filter on robosuite's logger (``robosuite_logs``), installed before robosuite is imported, drops those three
messages and nothing else: robosuite's other warnings still print.
"""

from __future__ import annotations

import logging

__all__ = ["MACRO_MESSAGES", "silence_macro_warning"]

MACRO_MESSAGES = ("No private macro file found!", "It is recommended to use a private macro file")
"""The first two lines verbatim; the third is ``To setup, run: python <robosuite>/scripts/setup_macros.py``."""


class _MacroFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        third = message.startswith("To setup, run: python ") and message.endswith("/scripts/setup_macros.py")
        return not (message in MACRO_MESSAGES or third)


def silence_macro_warning() -> None:
    """Install the filter on robosuite's logger (idempotent)."""
    logger = logging.getLogger("robosuite_logs")
    if not any(isinstance(f, _MacroFilter) for f in logger.filters):
        logger.addFilter(_MacroFilter())
