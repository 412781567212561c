"""The other side of a benchmark's ``--compare REF``: a temporary worktree, and a module run with its code."""

from __future__ import annotations

import subprocess

import pytest

from benchmarks.perf.revision import ROOT, run_module_in, worktree_at


def _head(tree) -> str:
    return subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()


def test_a_worktree_holds_the_ref_runs_its_code_and_is_removed_afterwards():
    with worktree_at("HEAD") as tree:
        assert tree != ROOT and _head(tree) == _head(ROOT)
        assert (tree / "benchmarks" / "perf" / "demo_speed.py").exists()
        usage = run_module_in(tree, "benchmarks.perf.demo_speed", ["--help"])
        assert "usage: python -m benchmarks.perf.demo_speed" in usage
        with pytest.raises(RuntimeError, match="unrecognized arguments: --no-such-flag"):
            run_module_in(tree, "benchmarks.perf.demo_speed", ["--no-such-flag"])
    assert not tree.exists()
    listed = subprocess.run(["git", "-C", str(ROOT), "worktree", "list"], capture_output=True, text=True).stdout
    assert str(tree) not in listed


def test_a_ref_that_is_not_one_is_named_in_the_error():
    with pytest.raises(ValueError, match="git ref of this repository, got 'no-such-ref'"):
        with worktree_at("no-such-ref"):
            pass
