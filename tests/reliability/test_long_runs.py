"""Long runs: resets do not leak memory, and a 100-episode two-worker evaluation renders without EGL errors."""

from __future__ import annotations

import ctypes
import gc
import json
import subprocess
import sys

import pytest
from reliability_jobs import ROOT

from mugil_envs.env import LiberoEnv

pytestmark = [pytest.mark.sim, pytest.mark.slow]
_LIBC = ctypes.CDLL("libc.so.6")


def _rss_mb() -> float:
    """This process's resident memory (``VmRSS``) in MB, after returning freed heap pages to the OS.

    ``malloc_trim`` makes the figure live memory rather than the allocator's cache of freed
    blocks (without it, rebuilding a model moves RSS by +-40 MB either way); a leak still shows.
    """
    gc.collect()
    _LIBC.malloc_trim(0)
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS:"))


def _render_once() -> None:
    """Build a rendering env of the task (a new MuJoCo model and GL context), reset it, close it."""
    env = LiberoEnv(
        "LIBERO-Object",
        task_id=0,
        cameras=("agentview", "eye_in_hand"),
        camera_size=32,
        render_quality="fast",
        settle_steps=0,
    )
    try:
        env.reset(seed=0, options={"init_state": 0})
    finally:
        env.close()


def test_500_resets_and_rendering_envs_grow_memory_by_at_most_50_mb():
    env = LiberoEnv("LIBERO-Object", task_id=0, obs_mode="state", settle_steps=0)
    try:
        for i in range(10):  # warm-up: first model, first GL context, caches
            env.reset(seed=i, options={"init_state": i})
        _render_once()
        start = _rss_mb()
        for i in range(500):
            env.reset(seed=i, options={"init_state": i % 50})
        after_resets = _rss_mb()
        for _ in range(3):
            _render_once()
        after_rendering = _rss_mb()
    finally:
        env.close()
    print(
        f"RSS {start:.0f} MB; +{after_resets - start:.1f} MB after 500 resets, "
        f"+{after_rendering - start:.1f} MB after 3 rendering envs"
    )
    assert after_resets - start <= 50 and after_rendering - start <= 50


_EVAL_100 = """
import json, sys
from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
spec = EvalSpec(agent=AgentFactory("agents.reference:RandomAgent", {"seed": 0}), suites=("LIBERO-Object",),
                task_ids=(0,), rollouts=100, max_steps=2, settle_steps=0,
                env_kwargs={"cameras": ["agentview", "eye_in_hand"], "camera_size": 32, "render_quality": "fast"})
result = evaluate(spec, sys.argv[1], workers=2)
print(json.dumps({"episodes": len(result.episodes), "init_states": len({e.init_state for e in result.episodes})}))
"""


def test_two_worker_evaluation_of_100_rendered_episodes_has_no_egl_errors(tmp_path):
    done = subprocess.run(
        [sys.executable, "-c", _EVAL_100, str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout.splitlines()[-1]) == {"episodes": 100, "init_states": 50}
    errors = [line for line in done.stderr.splitlines() if "EGL" in line or "Traceback" in line or "Error" in line]
    assert not errors, "\n".join(errors[:20])
