"""How long lean physics tracks exact physics: the same scene, init state and random actions in both modes.

``python -m benchmarks.perf.lean_tracking [--steps 100] [--tolerance 0.001] [--write]`` steps a
``physics="exact"`` and a ``physics="lean"`` scene of every evaluation task from init state 0 through
the same uniform random actions, and reports per task the first step at which any site's position
differs by more than the tolerance (metres) between the two, and the largest difference seen. Exact
mode is bit-identical to LIBERO's env, so this is how far lean is from LIBERO along a trajectory;
lean is validated by outcomes (``benchmarks.perf.physics_check``) once trajectories part.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

__all__ = ["main", "track"]


def track(suite: str, task_id: int, steps: int, tolerance: float) -> tuple[int | None, float]:
    """``(first step above tolerance or None, largest site-position difference in metres)`` for one task."""
    import mugil_envs  # noqa: F401  (MUJOCO_GL before robosuite)
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.suites import get_task

    task = get_task(suite, task_id)
    exact, lean = LiberoScene(task, physics="exact"), LiberoScene(task, physics="lean")
    try:
        for scene in (exact, lean):
            scene.reset(0, placement_seed=0)
        worst = 0.0
        for t, action in enumerate(np.random.default_rng([task_id, 7, 0]).uniform(-1, 1, (steps, 7))):
            exact.step(action)
            lean.step(action)
            worst = max(worst, float(np.abs(exact.data.site_xpos - lean.data.site_xpos).max()))
            if worst > tolerance:
                return t + 1, worst
        return None, worst
    finally:
        exact.close()
        lean.close()


def main(argv: list[str] | None = None) -> None:
    """Measure every evaluation task; print (and with ``--write`` save) the table."""
    from benchmarks.perf.report import emit
    from benchmarks.tables import markdown_table
    from mugil_envs.progress import progress_bar
    from mugil_envs.tasks.suites import EVAL_SUITES, suite_tasks

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--tolerance", type=float, default=1e-3, help="metres")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args(argv)
    tasks = [(s, i) for s in EVAL_SUITES for i in range(len(suite_tasks(s)))]
    start, rows, firsts, worsts = time.perf_counter(), [], [], []
    for suite, i in progress_bar(tasks, desc="lean vs exact", unit="task"):
        first, worst = track(suite, i, args.steps, args.tolerance)
        firsts.append(first)
        worsts.append(worst)
        rows.append([suite, str(i), "never" if first is None else str(first), f"{worst:.1e}"])
    within = sum(f is None for f in firsts)
    parted = sorted(f for f in firsts if f is not None)
    body = "\n".join(
        [
            f"Every evaluation task from init state 0, {args.steps} uniform random actions in [-1, 1] "
            f"(`default_rng([task_id, 7, 0])`), the same in both modes; tolerance {args.tolerance * 1e3:g} mm on every "
            f"site's position. {time.perf_counter() - start:.0f} s.",
            "",
            f"**{within} of {len(tasks)} tasks stay within the tolerance for all {args.steps} steps**"
            + (f"; the others part at steps {', '.join(map(str, parted))}." if parted else ".")
            + f" Largest difference: median {statistics.median(worsts):.1e} m, worst {max(worsts):.1e} m.",
            "",
            markdown_table(
                ["suite", "task", f"first step above {args.tolerance * 1e3:g} mm", "largest difference (m)"], rows
            ),
        ]
    )
    emit("lean_tracking", "Lean physics against exact: how long the trajectories agree", body, args.write)


if __name__ == "__main__":
    main()
