"""The interface every agent implements, so the runner can evaluate any of them.

Observations are one env's unbatched observation dict (``mugil_envs.constants`` keys: ``agentview_rgb``
uint8 (H, W, 3) upright, ``eye_in_hand_rgb``, ``proprio`` float32 (16,), ``state`` float32
(STATE_DIM,)); ``language`` is the instruction string the evaluation protocol feeds. Actions are
float32 in [-1, 1]: ``(7,)`` from ``select_action``, ``(Ta, 7)`` from ``predict_action_chunk``.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Agent", "ChunkedAgent"]


@runtime_checkable
class Agent(Protocol):
    """What the runner calls. ``reset(env)`` starts an episode; only privileged agents use ``env``."""

    name: str

    def reset(self, env: Any = None) -> None:
        """Forget the previous episode (action queue, history)."""

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """A chunk of actions, float32 ``(Ta, 7)``."""

    def select_action(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """The next action, float32 ``(7,)``."""


class ChunkedAgent:
    """Executes the first ``execute_steps`` actions of each predicted chunk, then predicts the next.

    ``execute_steps=None`` executes each chunk whole (MDT's rollout); fewer re-plan more often
    (receding horizon: diffusion_policy executes 8 of 16, openpi 5 of 10 on LIBERO).
    """

    name = "chunked"

    def __init__(self, execute_steps: int | None = None) -> None:
        if execute_steps is not None and (
            isinstance(execute_steps, bool) or not isinstance(execute_steps, int) or execute_steps < 1
        ):
            raise ValueError(f"execute_steps must be None (the whole chunk) or an int >= 1, got {execute_steps!r}")
        self.execute_steps = execute_steps
        self._queue: deque[np.ndarray] = deque()

    def reset(self, env: Any = None) -> None:
        """Drop any queued actions."""
        self._queue.clear()

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """Subclasses return float32 ``(Ta, 7)``."""
        raise NotImplementedError

    def select_action(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """Pop the queue, refilling it with a new chunk when empty."""
        if not self._queue:
            self._refill(obs, language)
        return self._queue.popleft()

    def take_actions(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """Every action this agent executes open loop from now on, ``(n, 7)``.

        They are what the next ``n`` calls of :meth:`select_action` would return, of which only the first reads
        ``obs`` and ``language``.
        """
        if not self._queue:
            self._refill(obs, language)
        actions = np.stack(self._queue)
        self._queue.clear()
        return actions

    def _refill(self, obs: dict[str, np.ndarray], language: str) -> None:
        chunk = np.asarray(self.predict_action_chunk(obs, language), np.float32)
        if chunk.ndim != 2 or chunk.shape[1] != 7 or len(chunk) == 0:
            raise ValueError(f"{self.name}: expected an action chunk of shape (Ta, 7), got {chunk.shape}")
        self._queue.extend(np.clip(chunk[: self.execute_steps], -1.0, 1.0))
