"""The older code of a benchmark's ``--compare REF``: a temporary git worktree, and a module run in a fresh process.

Every measurement of a comparison runs in its own process with one checkout's code on ``PYTHONPATH``, so that
this checkout and ``REF`` meet the same interpreter, packages and machine load (rounds interleave them).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

__all__ = ["ROOT", "run_module_in", "worktree_at"]

ROOT = Path(__file__).resolve().parents[2]
"""This checkout."""


@contextmanager
def worktree_at(ref: str) -> Iterator[Path]:
    """A detached git worktree of ``ref`` for the ``with`` block, removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="compare_") as tmp:
        tree = Path(tmp) / "base"
        done = subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), ref], capture_output=True, text=True
        )
        if done.returncode:
            raise ValueError(f"--compare expects a git ref of this repository, got {ref!r}: {done.stderr.strip()}")
        try:
            yield tree
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)


def run_module_in(tree: Path, module: str, args: Sequence[str], threads: int = 1) -> str:
    """``python -m module *args`` with ``tree``'s code, in a fresh process on ``threads`` threads; its stdout."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": str(threads)}
    cmd = [sys.executable, "-m", module, *args]
    done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{module} in {tree} failed ({' '.join(cmd)}):\n{done.stderr[-2000:]}")
    return done.stdout
