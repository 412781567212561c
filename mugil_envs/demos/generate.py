"""Generate expert demonstrations per task, resumably: ``python -m mugil_envs.demos generate ...``.

**Held out from evaluation.** Every demo starts from a scene freshly drawn by LIBERO's placement
samplers from the task's BDDL regions (``reset(options={"init_state": "sampled"})``), as LIBERO's
own demonstrations were collected; LIBERO's 50 fixed init states are never used, they are the
evaluation's. Attempt ``k`` of a task resets with the seed :func:`demo_seed` ``(task, k)``,
``SeedSequence([DEMO_SEED_NAMESPACE, suite index, task index, k])``: a namespace of its own,
disjoint from the evaluation's episode seeds, so a later run regenerates the same files.

Each task's file is ``OUT/<suite folder>/<task name>_demo.hdf5`` (LIBERO's naming). Attempts run
in order ``0, 1, 2, ...`` and the first ``--demos-per-task`` successes are kept, so the content is
the same however often the job is interrupted. Every attempt leaves a part file
(``OUT/.parts/<task>/attempt_<k>.hdf5`` for a success, ``.../attempt_<k>.failed`` for a failure),
written atomically; a rerun skips attempts that have a part, and the task file is assembled
(atomically) once enough parts exist. ``--cameras none`` records no frames (privileged-state
training needs none, and it is several times faster).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np

from mugil_envs.files import atomic_write, write_text_atomic
from mugil_envs.tasks.suites import TaskSpec, suite_number

__all__ = ["DEMO_SEED_NAMESPACE", "demo_path", "demo_seed", "generate_task", "generate_tasks", "parse_cameras"]

DEMO_SEED_NAMESPACE = 0x6D75_6465  # "mude": the first entropy word of every demo seed, never a run seed
"""Seed namespace of demo generation (evaluation seeds start with the run seed, a small int)."""
DEFAULT_CAMERAS = ("agentview", "eye_in_hand")
MIN_ATTEMPTS = 50
"""Attempts allowed per task: ``max(MIN_ATTEMPTS, 3 * demos per task)``."""


def demo_path(out: str | os.PathLike, task: TaskSpec) -> Path:
    """LIBERO's file name for ``task``'s demos under ``out``."""
    return Path(out) / task.bddl_file.replace(".bddl", "_demo.hdf5")


def demo_seed(task: TaskSpec, attempt: int) -> int:
    """The ``reset`` seed of demo attempt ``attempt`` of ``task`` (see the module docstring)."""
    entropy = [DEMO_SEED_NAMESPACE, suite_number(task.suite), task.index, attempt]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def generate_task(
    task: TaskSpec,
    out: str | os.PathLike,
    num_demos: int,
    size: int = 128,
    render_quality: str = "fast",
    cameras: tuple[str, ...] = DEFAULT_CAMERAS,
) -> dict:
    """Make ``task``'s demo file (resuming from its parts); returns ``{"written", "failed", "path"}``.

    ``cameras=()`` records no frames (``obs_mode="state"``).
    """
    import gymnasium as gym

    from mugil_envs.demos.io import load, write_demo_file, write_demo_group
    from mugil_envs.demos.recorder import record_episode

    path = demo_path(out, task)
    parts = Path(out) / ".parts" / task.name
    parts.mkdir(parents=True, exist_ok=True)
    cameras = tuple(cameras)
    env_kwargs = {
        "obs_mode": "rgb+state" if cameras else "state",
        "cameras": cameras,
        "camera_size": size,
        "image_flip": "vertical",
        "render_quality": render_quality,
    }
    if path.exists():
        with load(path, expect_task=task) as existing:
            return {"written": existing.num_demos, "failed": _count(parts, ".failed"), "path": str(path)}
    attempts = max(MIN_ATTEMPTS, 3 * num_demos)
    env = None
    try:
        for attempt in range(attempts):
            if _count(parts, ".hdf5") >= num_demos:
                break
            done = parts / f"attempt_{attempt}.hdf5"
            failed = parts / f"attempt_{attempt}.failed"
            if done.exists() or failed.exists():
                continue
            env = env or gym.make(f"MuGIL/{task.suite}", task_id=task.index, **env_kwargs)
            demo = record_episode(env, demo_seed(task, attempt))
            if demo is None:
                why = "the scene failed its premises, went unstable, or the expert ran out of time"
                write_text_atomic(failed, f"no demo: {why}\n")
                continue
            import h5py

            with atomic_write(done) as tmp, h5py.File(tmp, "w") as f:
                write_demo_group(f.create_group("demo"), demo)
    finally:
        if env is not None:
            env.close()
    successes = sorted(parts.glob("attempt_*.hdf5"), key=lambda p: int(p.stem.split("_")[1]))[:num_demos]
    if len(successes) < num_demos:
        raise RuntimeError(
            f"{task.suite} task {task.index}: only {len(successes)} of {num_demos} demos succeeded "
            f"in {attempts} attempts from sampled placements"
        )
    demos = [_read_part(p) for p in successes]
    attrs = {
        "env_args": {
            "type": 1,
            "env_name": "MuGIL/" + task.suite,
            "problem_name": task.name,
            "bddl_file": task.bddl_file,
            "env_kwargs": env_kwargs,
        },
        "render_quality": render_quality,
        "obs_convention": "pre-action",
        "image_flip": "vertical",
        "macros_image_convention": "opengl",
        "source": "mugil_envs.expert",
        "cameras": list(cameras),
        "initial_states": {
            "source": "sampled",
            "how": "LIBERO's placement samplers over the task's BDDL regions, reset(options={'init_state': "
            "'sampled'}); LIBERO's fixed init states are held out for evaluation",
            "seed": "SeedSequence([DEMO_SEED_NAMESPACE, suite index, task index, attempt]).generate_state(1)[0]",
            "seed_namespace": DEMO_SEED_NAMESPACE,
            "attempts": [int(p.stem.split("_")[1]) for p in successes],
        },
    }
    write_demo_file(path, task, demos, attrs)
    return {"written": len(demos), "failed": _count(parts, ".failed"), "path": str(path)}


def _read_part(path: Path) -> dict:
    import h5py

    from mugil_envs.demos.schema import DEMO_ATTRS

    with h5py.File(path, "r") as f:
        g = f["demo"]
        demo = {k: g[k][()] for k in g if k not in ("obs", "mugil")}
        demo["obs"] = {k: g["obs"][k][()] for k in g["obs"]}
        demo["labels"] = {k: g["mugil"][k][()] for k in g["mugil"]}
        demo["label_attrs"] = {
            k: json.loads(v) if isinstance(v, str) and v[:1] == "[" else v for k, v in g["mugil"].attrs.items()
        }
        demo.update({k: g.attrs[k] for k in ("model_file", "init_state")})
        demo["attrs"] = {k: g.attrs[k] for k in g.attrs if k not in DEMO_ATTRS}
    return demo


def _count(folder: Path, suffix: str) -> int:
    return sum(1 for _ in folder.glob(f"attempt_*{suffix}"))


def _worker(job: tuple) -> tuple[str, int, dict]:
    task, out, num_demos, size, quality, cameras = job
    try:
        return task.suite, task.index, generate_task(task, out, num_demos, size, quality, cameras)
    except RuntimeError as error:
        return task.suite, task.index, {"error": str(error)}


def generate_tasks(
    tasks: list[TaskSpec],
    out: str | os.PathLike,
    num_demos: int,
    size: int,
    render_quality: str,
    workers: int,
    cameras: tuple[str, ...] = DEFAULT_CAMERAS,
) -> list[tuple[str, int, dict]]:
    """:func:`generate_task` for each task on ``workers`` processes (``0``: in this one), with a progress bar.

    Returns ``(suite, task index, result)`` per task; a task whose expert fails too often has
    ``{"error": message}`` as its result.
    """
    from mugil_envs.progress import progress_bar

    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 0:
        raise ValueError(f"workers must be a non-negative int (0: in this process), got {workers!r}")
    jobs = [(task, out, num_demos, size, render_quality, tuple(cameras)) for task in tasks]
    if workers == 0:  # the evaluator's meaning of 0, so that one --workers serves both
        return list(progress_bar(map(_worker, jobs), total=len(jobs), desc="demos: tasks", unit="task"))
    with mp.get_context("spawn").Pool(workers) as pool:  # EGL contexts are not fork-safe
        return list(progress_bar(pool.imap(_worker, jobs), total=len(jobs), desc="demos: tasks", unit="task"))


def parse_cameras(text: str) -> tuple[str, ...]:
    """``"agentview,eye_in_hand"`` -> a camera tuple; ``"none"`` -> ``()`` (state-only demos)."""
    from mugil_envs.constants import CAMERA_KEYS

    if text.strip().lower() == "none":
        return ()
    cameras = tuple(c.strip() for c in text.split(",") if c.strip())
    unknown = [c for c in cameras if c not in CAMERA_KEYS]
    if unknown or not cameras:
        raise ValueError(f"cameras must be 'none' or a comma list of {list(CAMERA_KEYS)}, got {text!r}")
    return cameras
