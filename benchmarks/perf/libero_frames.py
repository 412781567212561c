"""Our frames against LIBERO's own: per-task PSNR of ``full`` and ``fast`` against LIBERO's ``OffScreenRenderEnv``.

``python -m benchmarks.perf.libero_frames [--suite eval] [--size 128] [--init-state 0] [--write]`` loads the
same fixed init state of each task into LIBERO's env (robosuite's geom-group write guarded:
:mod:`mugil_envs.sim.mjv_arrays`; soft reset, fixtures placed from the same seed, since a fixed init
state holds no fixture placement) and into our scene, at ``full`` and at ``fast``, and compares the
agentview and wrist frames (LIBERO's observation images flipped upright, as its users flip them). The
physics state is the same in all three, so what differs is what is drawn and how. The column
"LIBERO unguarded" compares LIBERO's frame with robosuite's collision geoms drawn, as LIBERO's env draws
them under numpy 2 without the guard, with its guarded frame: the error the guard removes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import mugil_envs  # noqa: F401  (sets MUJOCO_GL before robosuite is imported)
from benchmarks.perf.fidelity import psnr
from benchmarks.perf.upstream import libero_env, libero_init_states
from mugil_envs import constants as C
from mugil_envs.tasks.suites import EVAL_SUITES, check_suite, suite_tasks

__all__ = ["CAMERAS", "compare_task", "libero_frames", "main"]

CAMERAS = ("agentview", "eye_in_hand")


def libero_frames(task, init_state: int, size: int, guarded: bool = True) -> dict[str, np.ndarray]:
    """LIBERO's upright frames of ``task`` at ``init_state``: camera -> uint8 (size, size, 3)."""
    env = libero_env(task, size, CAMERAS, guarded=guarded, hard_reset=False)
    try:
        np.random.seed(0)  # LIBERO places the fixtures from the global generator: as our scene's placement_seed=0
        env.reset()
        obs = env.set_init_state(libero_init_states(task)[init_state])
        return {c: np.ascontiguousarray(obs[f"{C.MUJOCO_CAMERAS[c]}_image"][::-1]) for c in CAMERAS}
    finally:
        env.close()


def ours(task, init_state: int, size: int, quality: str) -> dict[str, np.ndarray]:
    """Our scene's upright frames of ``task`` at ``init_state`` at ``quality``."""
    from mugil_envs.sim.scene import LiberoScene

    scene = LiberoScene(task, render_quality=quality)
    try:
        scene.reset(init_state, placement_seed=0)
        return scene.render(CAMERAS, size)
    finally:
        scene.close()


def compare_task(task, init_state: int, size: int) -> dict[str, float]:
    """PSNR (dB) per ``<quality>/<camera>``, and ``unguarded/<camera>`` (LIBERO's own frames, without the guard)."""
    reference = libero_frames(task, init_state, size)
    out = {}
    for quality in ("full", "fast"):
        frames = ours(task, init_state, size, quality)
        out.update({f"{quality}/{c}": psnr(frames[c], reference[c]) for c in CAMERAS})
    unguarded = libero_frames(task, init_state, size, guarded=False)
    out.update({f"unguarded/{c}": psnr(unguarded[c], reference[c]) for c in CAMERAS})
    return out


def _db(value: float) -> str:
    return "identical" if value == float("inf") else f"{value:.1f}"


def main(argv: list[str] | None = None) -> None:
    """Compare every task's frames; print (and with ``--write`` save) the table."""
    from benchmarks.perf.report import emit
    from benchmarks.tables import markdown_table
    from mugil_envs.progress import progress_bar

    p = argparse.ArgumentParser(prog="python -m benchmarks.perf.libero_frames", description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="eval", help="a suite, or 'eval' for the four evaluation suites")
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--init-state", type=int, default=0)
    p.add_argument("--write", action="store_true", help="save as benchmarks/perf/results/libero_frames.md")
    args = p.parse_args(argv)
    suites = EVAL_SUITES if args.suite == "eval" else (check_suite(args.suite),)
    tasks = [task for suite in suites for task in suite_tasks(suite)]
    start, rows, values = time.perf_counter(), [], []
    for task in progress_bar(tasks, desc="tasks", unit="task"):
        r = compare_task(task, args.init_state, args.size)
        values.append(r)
        rows.append([task.suite, str(task.index), *(_db(r[k]) for k in r)])
    keys = list(values[0])
    header = ["suite", "task", *(f"{k.split('/')[0]} {'wrist' if k.endswith('hand') else 'agentview'}" for k in keys)]
    median = ["", "median", *(_db(float(np.median([v[k] for v in values]))) for k in keys)]
    worst = ["", "worst", *(_db(min(v[k] for v in values)) for k in keys)]
    body = "\n".join(
        [
            f"PSNR (dB) of our frames against LIBERO's guarded `OffScreenRenderEnv`, {args.size}x{args.size}, init "
            f"state {args.init_state} of each task; {len(tasks)} tasks, {time.perf_counter() - start:.0f} s. Columns "
            "`full` and `fast`: our render quality; `unguarded`: LIBERO's own frame with robosuite's collision geoms "
            "drawn (numpy 2 without the guard) against its guarded frame. *identical*: every pixel equal.",
            "",
            markdown_table(header, [*rows, median, worst]),
        ]
    )
    emit("libero_frames", "Our frames against LIBERO's", body, args.write)


if __name__ == "__main__":
    main()
