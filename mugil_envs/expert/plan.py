"""``ScriptedExpert``: runs a task's stage plan through the skills, one action per ``act()``."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from mugil_envs.expert.articulated import Articulated
from mugil_envs.expert.geometry import side_opening
from mugil_envs.expert.motion import OPEN, Hand
from mugil_envs.expert.pick_place import PickPlace

__all__ = ["PRIMITIVES", "ScriptedExpert", "run_episode"]

PRIMITIVES = ("approach", "grasp", "lift", "transport", "release", "push", "turn", "press", "pull", "retreat")


class ScriptedExpert:
    """Acts in an unwrapped :class:`mugil_envs.env.LiberoEnv` after its ``reset``.

    ``act()`` returns ``(action float32 (7,), primitive name)``; ``stage_index`` is the plan stage
    whose primitive produced it (ground truth for annotation); it steps back to the reach when
    an object slipped out of the grip and is picked again.

    Its parts: ``hand`` (:class:`~mugil_envs.expert.motion.Hand`, the moves), ``pick_place``
    (:class:`~mugil_envs.expert.pick_place.PickPlace`) and ``articulated``
    (:class:`~mugil_envs.expert.articulated.Articulated`, pushes and fixtures).
    """

    def __init__(self, env, max_retries: int = 2):
        self.env = env
        self.max_retries = max_retries
        self.hand = Hand(env)
        self.pick_place = PickPlace(env, self.hand, max_retries)
        self.articulated = Articulated(env, self.hand)
        self._steps: Iterator[tuple[np.ndarray, str, int]] | None = None
        self.stage_index = 0

    def reset(self) -> None:
        """Start the plan from its first stage (call after ``env.reset``)."""
        self._steps = self._run()
        self.pick_place.reset()

    def act(self) -> tuple[np.ndarray, str]:
        """The next action and the primitive that produced it (zeros/"retreat" once done)."""
        if self._steps is None:
            self.reset()
        try:
            action, primitive, self.stage_index = next(self._steps)
        except StopIteration:
            action, primitive = np.array([0, 0, 0, 0, 0, 0, self.hand.gripper], np.float32), "retreat"
        return action, primitive

    def _run(self):
        self.hand.gripper = OPEN
        stages = list(self.env.tracker.plan.stages)
        j, repicks = 0, []
        while j < len(stages):
            s = stages[j]
            if s.kind == "reach" and j + 1 < len(stages) and stages[j + 1].kind == "push":
                yield from self.articulated.push(stages[j + 1], j)
                j += 2  # reach + push
            elif s.kind == "reach":
                place = stages[j + 3] if j + 3 < len(stages) else None
                into_side = place is not None and place.kind == "place_in"
                side = side_opening(self.env.scene, place.target) if into_side else None
                yield from self.pick_place.pick(s.obj, j, by_handle=side is not None)
                j += 2  # reach + grasp
            elif s.kind == "carry":
                place = stages[j + 1]
                side = side_opening(self.env.scene, place.target) if place.kind == "place_in" else None
                held = yield from (
                    self.pick_place.place(place, j) if side is None else self.pick_place.slide_in(place, j, side)
                )
                if held is False and repicks.count(s.obj) < self.max_retries:  # it slipped out: rising, or carried
                    repicks.append(s.obj)
                    j -= 2  # reach + grasp again
                    continue
                j += 2  # carry + place
            elif s.kind in ("reach_knob", "reach_handle", "reach_door"):
                yield from self.articulated.articulate(stages[j + 1], j)
                j += 2
            else:
                j += 1


def run_episode(env, init_state: int, seed: int = 0, expert: ScriptedExpert | None = None):
    """Yields ``(obs, action, primitive, stage_index, info)`` for one expert episode to the time limit."""
    obs, info = env.reset(seed=seed, options={"init_state": init_state})
    expert = expert or ScriptedExpert(env.unwrapped)
    expert.reset()
    while True:
        action, primitive = expert.act()
        yield obs, action, primitive, expert.stage_index, info
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            yield obs, None, None, expert.stage_index, info
            return
