"""A user's mistake on the command line is one line and exit status 2; ``--debug`` gives the traceback."""

import subprocess
import sys

import pytest

MISTAKES = [
    (["benchmarks.run", "--agent", "nosuch"], "package.module:factory"),
    (["benchmarks.run", "--agent", "random", "--suite", "LIBERO-Nope"], "unknown suite 'LIBERO-Nope'"),
    (["benchmarks.run", "--agent", "random", "--tasks", "99"], "task_id"),
    (["benchmarks.run", "--agent", "mdt", "--checkpoint", "no/such/checkpoint.pt"], "no/such/checkpoint.pt"),
    (["benchmarks.study", "--arms", "nosuch", "--list"], "unknown study arms"),
    (["mugil_envs.demos", "generate", "--suite", "LIBERO-Nope", "--out", "x"], "unknown suite"),
]


@pytest.mark.parametrize(("argv", "message"), MISTAKES, ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_a_mistake_is_one_line_naming_it(argv, message, tmp_path):
    done = subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and message in done.stderr, done.stderr[-2000:]
    assert len([line for line in lines if "error:" in line]) == 1


def test_debug_shows_the_traceback(tmp_path):
    argv = [sys.executable, "-m", "benchmarks.run", "--agent", "random", "--tasks", "99", "--debug"]
    done = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert done.returncode != 0 and "Traceback" in done.stderr
