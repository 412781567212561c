"""Compare MuJoCo versions on LIBERO: raw ``mj_step`` rate, env step rate, a known premise.

Run it in one venv per MuJoCo version (the project pins one; a side venv holds the other):
``python -m benchmarks.perf.physics_stack``. It prints one Markdown row per run.
The premise is LIBERO-Spatial task 5's "bowl on the ramekin" after 20 settle steps, which
RLinf#1460 reports broken from mujoco 3.4.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

import mugil_envs  # noqa: F401  (MUJOCO_GL before robosuite)
from mugil_envs.constants import OPEN_GRIPPER_NOOP
from mugil_envs.sim.scene import LiberoScene
from mugil_envs.tasks.suites import get_task


def raw_step_rate(scene: LiberoScene, steps: int = 5000) -> float:
    """``mj_step`` calls per second on the scene's model from its current state."""
    model, data = scene.model, scene.data
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - start)


def env_step_rate(scene: LiberoScene, steps: int = 200) -> float:
    """20 Hz control steps per second under random actions (physics only)."""
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 7))
    start = time.perf_counter()
    for action in actions:
        scene.step(action)
    return steps / (time.perf_counter() - start)


def bowl_on_ramekin(init_states: range = range(5), settle: int = 20) -> int:
    """How many of ``init_states`` keep LIBERO-Spatial task 5's premise after settling."""
    scene = LiberoScene(get_task("LIBERO-Spatial", 5))
    held = 0
    try:
        for k in init_states:
            scene.reset(k, placement_seed=0)
            for _ in range(settle):
                scene.step(np.asarray(OPEN_GRIPPER_NOOP))
            held += scene.eval_predicate(("on", "akita_black_bowl_1", "glazed_rim_porcelain_ramekin_1"))
    finally:
        scene.close()
    return held


def main() -> None:
    """Print one Markdown table row for this venv's MuJoCo."""
    scene = LiberoScene(get_task("LIBERO-10", 3))
    try:
        scene.reset(0, placement_seed=0)
        env_rate = env_step_rate(scene)
        scene.reset(0, placement_seed=0)
        raw_rate = raw_step_rate(scene)
    finally:
        scene.close()
    held = bowl_on_ramekin()
    print("| mujoco | numpy | raw mj_step/s (LIBERO-10 t3) | env steps/s, physics only | Spatial t5 bowl on ramekin |")
    print("|---|---|---|---|---|")
    print(f"| {mujoco.__version__} | {np.__version__} | {raw_rate:,.0f} | {env_rate:.1f} | {held}/5 |")


if __name__ == "__main__":
    main()
