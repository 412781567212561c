"""Processes print none of robosuite's "private macro file" lines, and its other warnings still show."""

import subprocess
import sys

import pytest


def test_macro_lines_are_silenced_and_other_robosuite_warnings_are_not():
    code = (
        "import mugil_envs, robosuite, logging\n"
        "logging.getLogger('robosuite_logs').warning('a different robosuite warning')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    text = out.stdout + out.stderr
    assert "macro file" not in text and "setup_macros.py" not in text, text
    assert "a different robosuite warning" in text


def test_without_the_filter_robosuite_prints_them():
    import importlib.util

    import pytest

    if importlib.util.find_spec("robosuite.macros_private") is not None:
        pytest.skip("a private macro file is installed: robosuite prints nothing to silence")
    out = subprocess.run(
        [sys.executable, "-c", "import robosuite"], capture_output=True, text=True, check=True, timeout=300
    )
    assert "No private macro file found!" in out.stdout + out.stderr


@pytest.mark.sim
def test_the_runner_and_its_workers_print_no_library_warnings(tmp_path):
    """A whole ``benchmarks.run`` (its parent and a worker process) says only what it means to say."""
    command = [
        sys.executable,
        "-m",
        "benchmarks.run",
        "--agent",
        "random",
        "--suite",
        "LIBERO-Object",
        "--tasks",
        "0",
        "--rollouts",
        "1",
        "--workers",
        "1",
        "--preset",
        "smoke",
        "--out",
        str(tmp_path / "out"),
        "--results",
        str(tmp_path / "results"),
        "--leaderboard",
        str(tmp_path / "leaderboard"),
    ]
    out = subprocess.run(command, capture_output=True, text=True, check=True, timeout=600)
    text = out.stdout + out.stderr
    assert "results: " in text
    for noise in ("macro file", "setup_macros.py", "Warning", "warn("):
        assert noise not in text, text[-3000:]
