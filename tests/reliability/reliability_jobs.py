"""The jobs the reliability tests run, kill and compare: one place for their commands and specs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from benchmarks.evaluate import AgentFactory, EvalSpec

ROOT = Path(__file__).resolve().parents[2]
TRAIN_STEPS = 8
"""Optimiser steps of the reference training run (one epoch), checkpointed every ``TRAIN_SAVE_EVERY``."""
TRAIN_SAVE_EVERY = 3
EVAL_SPEC = EvalSpec(
    agent=AgentFactory("agents.reference:ScriptedAgent", label="scripted"),
    suites=("LIBERO-Spatial",),
    task_ids=(0,),
    rollouts=4,
    max_steps=45,
    env_kwargs={"obs_mode": "state"},
    preset="kill-test",
)
"""Four short scripted episodes (each reaches the first stage at step 40): deterministic per episode."""


def train_command(data: Path, out: Path, cache: Path) -> list[str]:
    """``python -m agents.train`` for the reference run: MDT's smoke model, a loss row per step."""
    return [
        sys.executable,
        "-m",
        "agents.train",
        "--agent",
        "mdt",
        "--data",
        str(data),
        "--preset",
        "smoke",
        "--set",
        "epochs=1",
        "--set",
        f"steps_per_epoch={TRAIN_STEPS}",
        "--out",
        str(out),
        "--cache-dir",
        str(cache),
        "--save-every",
        str(TRAIN_SAVE_EVERY),
        "--log-every",
        "1",
        "--threads",
        "1",
        "--no-progress",
    ]


def run_quietly(cmd: list[str], timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``cmd`` from the repository root with one OpenMP thread; fail the test with its output."""
    done = subprocess.run(
        cmd, cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


STUDY_SCRIPT = """
import sys
from pathlib import Path
from benchmarks.study import Arm, Job, run_job
ARM = Arm("kill-test", "mdt", {"epochs": 3, "steps_per_epoch": 0, "batch_size": 16, "precision": "bf16"},
          ("LIBERO-Object",), (0,), "the reliability tests' arm: three passes over the data, in bf16 as the pixel arms")
if __name__ == "__main__":
    data, out = Path(sys.argv[1]), Path(sys.argv[2])
    run_job(Job("LIBERO-Object", ARM, 0), data, out, out / "results", smoke=True)
"""
"""One ``benchmarks.study`` job at toy scale (``run_job(smoke=True)``, the smoke image model in bf16, as the pixel
study trains): train three passes, evaluate one episode."""
