"""Killed jobs: a SIGKILLed demo generation, training or evaluation, run again, ends as an uninterrupted run.

Each job runs as a subprocess in its own session and is killed with its workers (``killpg``)
while it is working; the same command then runs to the end, and its output is compared with
an uninterrupted run: nothing lost, nothing duplicated, the same content.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from reliability_jobs import (
    EVAL_SPEC,
    ROOT,
    STUDY_SCRIPT,
    TRAIN_SAVE_EVERY,
    TRAIN_STEPS,
    run_quietly,
    train_command,
)

from agents.checkpoint import load_checkpoint
from benchmarks.evaluate import evaluate
from benchmarks.results import load_results
from mugil_envs.demos.generate import demo_path

pytestmark = pytest.mark.sim


def _kill_when(cmd: list[str], ready: Callable[[], bool], timeout: float = 240) -> None:
    """Start ``cmd``, SIGKILL its whole process group as soon as ``ready()``; fail if it ends first."""
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            assert proc.poll() is None, f"ended before the kill: {proc.stderr.read().decode()[-2000:]}"
            assert time.monotonic() < deadline, "the job never reached the kill point"
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL


def _hdf5_content(path: Path) -> dict[str, object]:
    """Every dataset (as an array) and attribute of an HDF5 file, keyed by its path."""
    out: dict[str, object] = {}

    def visit(name: str, node) -> None:
        if isinstance(node, h5py.Dataset):
            out[name] = node[()]
        out.update({f"{name}@{k}": v for k, v in node.attrs.items()})

    with h5py.File(path, "r") as f:
        out.update({f"@{k}": v for k, v in f.attrs.items()})
        f.visititems(visit)
    return out


def test_demo_generation_killed_mid_episode_resumes_to_the_uninterrupted_file(expert_demos, tmp_path):
    reference, task = expert_demos  # generate_task(task, out, num_demos=2, size=32), uninterrupted
    cmd = [
        sys.executable,
        "-m",
        "mugil_envs.demos",
        "generate",
        "--suite",
        task.suite,
        "--tasks",
        str(task.index),
        "--demos-per-task",
        "2",
        "--size",
        "32",
        "--out",
        str(tmp_path),
    ]
    parts = tmp_path / ".parts" / task.name
    _kill_when(cmd, lambda: (parts / "attempt_0.hdf5").exists())  # the second episode has just begun
    assert not demo_path(tmp_path, task).exists() and not (parts / "attempt_1.hdf5").exists()
    run_quietly(cmd)
    assert sorted(p.name for p in parts.glob("attempt_*")) == ["attempt_0.hdf5", "attempt_1.hdf5"]
    ours, theirs = _hdf5_content(demo_path(tmp_path, task)), _hdf5_content(demo_path(reference, task))
    assert ours.keys() == theirs.keys()
    for key, value in theirs.items():
        np.testing.assert_array_equal(ours[key], value, err_msg=key)


def _killed_training(expert_demos, reference_training, tmp_path) -> Path:
    """A run of the reference command killed right after its first checkpoint, then resumed with ``--resume``."""
    _, cache = reference_training
    out = tmp_path / "run"
    cmd = train_command(expert_demos[0], out, cache)
    _kill_when(cmd, (out / "checkpoint.pt").exists)
    assert TRAIN_SAVE_EVERY <= load_checkpoint(out / "checkpoint.pt")["step"] < TRAIN_STEPS
    i = cmd.index(f"steps_per_epoch={TRAIN_STEPS}")  # --resume refuses to be told the run's own steps_per_epoch
    run_quietly([*cmd[: i - 1], *cmd[i + 1 :], "--resume"])
    return out


@pytest.fixture(scope="module")
def resumed_training(expert_demos, reference_training, tmp_path_factory) -> Path:
    """The killed and resumed training run's folder."""
    return _killed_training(expert_demos, reference_training, tmp_path_factory.mktemp("killed_training"))


def test_training_killed_after_a_checkpoint_resumes_with_nothing_lost_or_repeated(resumed_training):
    payload = load_checkpoint(resumed_training / "checkpoint.pt")
    assert payload["step"] == TRAIN_STEPS
    assert [row["step"] for row in payload["history"]] == list(range(1, TRAIN_STEPS + 1))
    csv_steps = [int(line.split(",")[0]) for line in (resumed_training / "losses.csv").read_text().splitlines()[1:]]
    assert csv_steps == list(range(1, TRAIN_STEPS + 1))


def test_resumed_training_equals_the_uninterrupted_run(resumed_training, reference_training):
    ours = load_checkpoint(resumed_training / "checkpoint.pt")
    theirs = load_checkpoint(reference_training[0] / "checkpoint.pt")
    assert [r["loss"] for r in ours["history"]] == [r["loss"] for r in theirs["history"]]
    for key, value in theirs["ema"].items():
        assert torch.equal(ours["ema"][key], value), key


def test_training_rerun_of_the_same_command_with_resume_is_accepted(reference_training, expert_demos):
    out, cache = reference_training
    done = subprocess.run(
        [*train_command(expert_demos[0], out, cache), "--resume"], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-1500:]
    assert "at step 8 of 8" in done.stdout


_EVAL_SCRIPT = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from reliability_jobs import EVAL_SPEC
from benchmarks.evaluate import evaluate
from benchmarks.results import load_results
if __name__ == "__main__":
    evaluate(EVAL_SPEC, sys.argv[1], workers=1)
"""


def _episodes(result) -> list[dict]:
    """Episode records without where and how fast they ran."""
    return [{k: v for k, v in e.to_dict().items() if k not in ("host", "wall_s")} for e in result.episodes]


def test_evaluation_killed_mid_run_resumes_to_the_uninterrupted_result(tmp_path):
    script = tmp_path / "run_eval.py"
    script.write_text(_EVAL_SCRIPT)
    killed = tmp_path / "killed"
    journal = killed / f"{EVAL_SPEC.run_id()}.episodes.jsonl"
    _kill_when(
        [sys.executable, str(script), str(killed)],
        lambda: journal.exists() and len(journal.read_text().splitlines()) >= 3,
    )
    assert not (killed / f"{EVAL_SPEC.run_id()}.json").exists()
    resumed = evaluate(EVAL_SPEC, killed, workers=0)
    uninterrupted = evaluate(EVAL_SPEC, tmp_path / "uninterrupted", workers=2)
    assert [e.key for e in resumed.episodes] == [("LIBERO-Spatial", 0, i) for i in range(4)]
    assert _episodes(resumed) == _episodes(uninterrupted)
    assert any(any(e.stages_reached) for e in resumed.episodes)  # the records carry progress, not only zeros


def test_training_saves_on_wall_time_and_resumes_from_that_checkpoint(expert_demos, reference_training, tmp_path):
    """``--save-seconds``: a checkpoint between ``--save-every`` steps, from which the run resumes exactly."""
    _, cache = reference_training
    out = tmp_path / "run"
    cmd = [*train_command(expert_demos[0], out, cache), "--save-every", "1000", "--save-seconds", "0.001"]
    _kill_when(cmd, (out / "checkpoint.pt").exists)
    assert load_checkpoint(out / "checkpoint.pt")["step"] < TRAIN_STEPS  # saved on time, not by step count
    i = cmd.index(f"steps_per_epoch={TRAIN_STEPS}")
    run_quietly([*cmd[: i - 1], *cmd[i + 1 :], "--resume"])
    ours, theirs = load_checkpoint(out / "checkpoint.pt"), load_checkpoint(reference_training[0] / "checkpoint.pt")
    assert [r["loss"] for r in ours["history"]] == [r["loss"] for r in theirs["history"]]
    for key, value in theirs["ema"].items():
        assert torch.equal(ours["ema"][key], value), key


def test_a_study_job_killed_in_training_resumes_to_the_uninterrupted_result(annotated_demos, tmp_path):
    """A ``benchmarks.study`` job (train, then evaluate), SIGKILLed after a checkpoint, then run again.

    It ends with the same model and the same episodes as a job never stopped.
    """
    script = tmp_path / "study_job.py"
    script.write_text(STUDY_SCRIPT)
    runs = {}
    for name in ("uninterrupted", "killed"):
        out = tmp_path / name
        cmd = [sys.executable, str(script), str(annotated_demos), str(out)]
        if name == "killed":
            checkpoint = out / "train" / "LIBERO-Object-kill-test-s0" / "checkpoint.pt"
            _kill_when(cmd, checkpoint.exists)
            assert not (out / "results").exists() or not list((out / "results").glob("*.json"))  # still training
        run_quietly(cmd)
        (result,) = load_results(out / "results")
        payload = load_checkpoint(out / "train" / "LIBERO-Object-kill-test-s0" / "checkpoint.pt")
        runs[name] = result, payload
    (ours, mine), (theirs, ref) = runs["killed"], runs["uninterrupted"]
    assert mine["step"] == ref["step"] == 3 * mine["config"]["steps_per_epoch"] > 0
    for key, value in ref["ema"].items():
        assert torch.equal(mine["ema"][key], value), key
    assert ours.preset == "study-smoke" and ours.config["arm"] == "kill-test"
    assert _episodes(ours) == _episodes(theirs) and len(ours.episodes) == 1
