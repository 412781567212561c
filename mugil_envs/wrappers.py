"""``ActionChunk``: step a chunk of actions open loop and render only the observation that is read.

Action-chunking policies (MDT, MuGIL, diffusion_policy, openpi) predict several actions and execute
them without looking: of the frames an env renders after each of them, only the one after the last
is ever read. On a CPU a 128² frame costs several times a physics step, so an env that renders them
all spends most of its time on frames nobody sees.

Why a wrapper (Gymnasium's way of changing what a step means, as ``FrameStackObservation`` or
``RecordEpisodeStatistics`` do) and not a new method on the env: the env keeps one ``step`` with the
standard contract, every inner wrapper (``TimeLimit``, ``OrderEnforcing``) sees each physics-level
step and counts it, and a user opts in by wrapping. The wrapper asks the env to skip the frames of
the steps inside a chunk (:attr:`mugil_envs.env.LiberoEnv.render_frames`); success and the stage
predicates are still evaluated after every step, and each step's ``info`` comes back in
``info["chunk_infos"]`` so stage-wise counting loses nothing.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["ActionChunk"]


class ActionChunk(gym.Wrapper):
    """Each ``step`` takes ``(n, 7)`` actions, ``1 <= n <= max_actions``, and executes them in order.

    Returns the observation after the last action executed (rendered), the summed reward, whether an
    inner step terminated or truncated (the chunk stops there), and the last step's ``info`` with
    ``info["chunk_infos"]``: every executed step's ``info``, in order.
    """

    def __init__(self, env: gym.Env, max_actions: int):
        super().__init__(env)
        if isinstance(max_actions, bool) or not isinstance(max_actions, int) or max_actions < 1:
            raise ValueError(f"max_actions must be an int >= 1, got {max_actions!r}")
        if not hasattr(env.unwrapped, "render_frames"):
            raise TypeError(f"ActionChunk needs a MuGIL env (with render_frames), got {type(env.unwrapped).__name__}")
        single = env.action_space
        self.max_actions = max_actions
        self.action_space = spaces.Box(
            np.repeat(single.low[None], max_actions, 0),
            np.repeat(single.high[None], max_actions, 0),
            (max_actions, *single.shape),
            single.dtype,
        )

    def step(self, actions) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Execute ``actions`` (n, 7); see the class docstring."""
        actions = np.asarray(actions)
        shape = self.env.action_space.shape
        if actions.ndim != 2 or not 1 <= len(actions) <= self.max_actions or actions.shape[1:] != shape:
            raise ValueError(
                f"expected a chunk of shape (n, {shape[0]}) with 1 <= n <= {self.max_actions}, got {actions.shape}"
            )
        base = self.env.unwrapped
        infos, total = [], 0.0
        try:
            for i, action in enumerate(actions):
                base.render_frames = i == len(actions) - 1
                obs, reward, terminated, truncated, info = self.env.step(action)
                infos.append(info)
                total += float(reward)
                if terminated or truncated:
                    break
        finally:
            base.render_frames = True
        if i < len(actions) - 1:  # it stopped early: the observation read is this step's
            obs = base.observation()
        return obs, total, terminated, truncated, {**info, "chunk_infos": infos}
