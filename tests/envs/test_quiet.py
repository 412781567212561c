"""Processes print none of robosuite's "private macro file" lines, and its other warnings still show."""

import subprocess
import sys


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
    out = subprocess.run([sys.executable, "-c", "import robosuite"], capture_output=True, text=True, check=True,
                         timeout=300)  # fmt: skip
    assert "No private macro file found!" in out.stdout + out.stderr
