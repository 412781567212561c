"""The stages every training run goes through, shared by the runner and the study.

Expert demos (:func:`expert_demos`), their annotation (:func:`annotate_demos`), training or reusing
a checkpoint (:func:`train_or_reuse`) and the config echo a learned agent's result records
(:func:`checkpoint_config`). Each stage is resumable: finished files are kept, a partial
checkpoint is resumed. Callers choose the folders (the runner's and the study's caches differ).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

__all__ = ["annotate_demos", "checkpoint_config", "expert_demos", "say", "train_or_reuse", "training_cost"]


def say(message: str) -> None:
    """One timestamped progress line on stdout."""
    print(f"[{time.strftime('%H:%M:%S')}] {message}", flush=True)


def expert_demos(
    tasks, folder: Path, per_task: int, size: int, render_quality: str, workers: int, cameras: tuple[str, ...] = ()
) -> Path:
    """Generate (or finish generating) ``per_task`` expert demos of each task in ``folder``; returns it.

    Raises ``RuntimeError`` naming every task whose generation failed.
    """
    from mugil_envs.demos.generate import generate_tasks

    results = generate_tasks(
        list(tasks), folder, per_task, size=size, render_quality=render_quality, workers=workers, cameras=cameras
    )
    failed = [f"{s} task {i}: {r['error']}" for s, i, r in results if "error" in r]
    if failed:
        raise RuntimeError("demo generation failed for " + "; ".join(failed))
    return folder


def annotate_demos(data: Path, folder: Path, progress: bool = True) -> list[dict]:
    """Annotate every demo file of ``data`` into ``folder`` (template generator, S = 4; resumable); its rows."""
    from mugil_envs.annotate.pipeline import annotate_dir
    from mugil_envs.annotate.template import TemplateGenerator

    return annotate_dir(data, folder, TemplateGenerator(), progress=progress)


def train_or_reuse(
    agent: str,
    train_preset: str,
    data: Path,
    folder: Path,
    overrides: dict[str, Any] | None = None,
    progress: bool = True,
) -> Path:
    """The checkpoint of ``folder``: reused when finished, else trained (resuming a partial one)."""
    from agents.checkpoint import load_checkpoint, policy_class
    from agents.train import CHECKPOINT, train

    checkpoint = folder / CHECKPOINT
    if checkpoint.exists():
        payload = load_checkpoint(checkpoint)
        total = policy_class(agent).config_class.from_dict(payload["config"]).max_steps
        if payload["step"] >= total:
            say(f"train: reusing {checkpoint} (finished, {total} steps)")
            return checkpoint
        say(f"train: resuming {checkpoint} at step {payload['step']} of {total}")
    else:
        say(f"train: {agent} ({train_preset}) on {data} -> {folder}")
    return train(
        agent, data, folder, preset=train_preset, overrides=overrides, resume=checkpoint.exists(), progress=progress
    )


def checkpoint_config(checkpoint: Path, payload: dict[str, Any]) -> dict[str, Any]:
    """The config echo of a learned agent's result: its training config, preset, digest and training data's starts.

    Where the checkpoint holds its training history, also the samples it trained on (``train_samples``) and
    the training loop's wall time (``train_seconds``, :func:`agents.train.training_seconds`); both follow from
    the checkpoint, so they are not part of a run's identity (:data:`benchmarks.evaluate.spec.DERIVED_CONFIG_KEYS`).
    """
    from mugil_envs.files import file_sha256

    return {
        **payload["config"],
        "train_preset": payload["preset"],
        "checkpoint_sha256": file_sha256(checkpoint),
        "train_initial_states": payload.get("data", {}).get("initial_states", ["unrecorded"]),
        **training_cost(payload),
    }


def training_cost(payload: dict[str, Any]) -> dict[str, Any]:
    """``train_samples`` and ``train_seconds`` of a loaded checkpoint, or ``{}`` when it holds no training history."""
    from agents.train import training_seconds

    if not payload.get("history"):
        return {}
    batch = int(payload["config"]["batch_size"])
    return {
        "train_samples": int(payload["step"]) * batch,
        "train_seconds": round(training_seconds(payload["history"], batch), 1),
    }
