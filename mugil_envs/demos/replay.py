"""Replay a demo's actions from its first state: does it reproduce success?"""

from __future__ import annotations

import numpy as np

from mugil_envs.demos.io import DemoFile

__all__ = ["replay_demo"]


def replay_demo(demos: DemoFile, i: int, scene=None) -> bool:
    """Load demo ``i``'s ``model_file`` and ``states[0]``, apply its actions; True if the task succeeds.

    The gripper's command ramp is not part of the MuJoCo state; it is set to "open", the state the
    settle no-ops before every recorded demo leave it in.
    """
    from mugil_envs.sim.scene import LiberoScene

    group = demos.demo(i)
    own = scene is None
    scene = scene or LiberoScene(demos.task)
    try:
        scene.reset(init_state=0, placement_seed=0)
        scene.load_model_state(str(group.attrs["model_file"]), group["states"][0])
        for robot in scene.base.robots:
            robot.gripper.current_action = -np.ones(robot.gripper.dof)
        for action in group["actions"][()]:
            scene.step(action)
            if scene.is_success():
                return True
        return False
    finally:
        if own:
            scene.close()
