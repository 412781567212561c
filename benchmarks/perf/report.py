"""Measurement tables as generated files: ``results/<name>.md`` with the command, machine and date stated once.

Every measurement script prints its Markdown and, with ``--write``, saves it here through :func:`write_report`,
so a table in the docs is always the output of the command its header names.
"""

from __future__ import annotations

import os
import shlex
import sys
import time
from pathlib import Path

from mugil_envs.files import portable_text, write_text_atomic

__all__ = ["RESULTS", "emit", "machine", "write_report"]

RESULTS = Path(__file__).parent / "results"


def machine() -> str:
    """One line: CPU model, logical cores, GPUs, MuJoCo and its GL backend."""
    import mujoco

    from benchmarks.results import capture_hardware

    hw = capture_hardware()
    gpus = ", ".join(hw["gpus"]) or "no GPU"
    gl = os.environ.get("MUJOCO_GL")
    return f"{hw['cpu']}, {hw['cores']} CPUs, {gpus}; mujoco {mujoco.__version__}, MUJOCO_GL={gl}"


def write_report(name: str, title: str, body: str, note: str = "", argv: list[str] | None = None) -> Path:
    """Write ``results/<name>.md``: ``# title``, the command (``python -m <module> <argv>``), machine, date, body."""
    module = sys.modules["__main__"].__spec__.name if getattr(sys.modules["__main__"], "__spec__", None) else name
    args = sys.argv[1:] if argv is None else argv
    command = " ".join(["python", "-m", module, *map(shlex.quote, args)])
    header = [
        f"# {title}",
        "",
        f"Command: `{command}`.",
        f"Machine: {machine()}.",
        f"Date: {time.strftime('%Y-%m-%d')}." + (f" {note}" if note else ""),
        "",
    ]
    text = portable_text("\n".join(header) + body.rstrip() + "\n")  # no machine's folders in a committed table
    return write_text_atomic(RESULTS / f"{name}.md", text)


def emit(name: str, title: str, body: str, write: bool, note: str = "") -> None:
    """Print ``body``; with ``write`` also save it (:func:`write_report`) and print the path."""
    print(body)
    if write:
        print(write_report(name, title, body, note=note))
