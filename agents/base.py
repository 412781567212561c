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
    """Executes each predicted chunk whole before predicting the next (MDT's rollout)."""

    name = "chunked"

    def __init__(self) -> None:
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
            chunk = np.asarray(self.predict_action_chunk(obs, language), np.float32)
            if chunk.ndim != 2 or chunk.shape[1] != 7 or len(chunk) == 0:
                raise ValueError(f"{self.name}: expected an action chunk of shape (Ta, 7), got {chunk.shape}")
            self._queue.extend(np.clip(chunk, -1.0, 1.0))
        return self._queue.popleft()
