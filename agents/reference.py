"""Reference agents: ``random`` (a floor) and ``scripted`` (the privileged expert, an upper bound)."""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.base import ChunkedAgent

__all__ = ["RandomAgent", "ScriptedAgent"]


class RandomAgent(ChunkedAgent):
    """Uniform actions in [-1, 1], seeded: the same seed gives the same actions."""

    name = "random"

    def __init__(self, seed: int = 0, chunk: int = 1):
        super().__init__()
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an int >= 1, got {chunk!r}")
        self.seed, self.chunk = seed, chunk
        self._rng = np.random.default_rng(seed)

    def reset(self, env: Any = None) -> None:
        """Drop queued actions (the RNG stream continues)."""
        super().reset(env)

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """``chunk`` uniform actions, ``(chunk, 7)``, executed open loop."""
        return self._rng.uniform(-1.0, 1.0, (self.chunk, 7)).astype(np.float32)


class ScriptedAgent(ChunkedAgent):
    """The privileged scripted expert (:class:`mugil_envs.expert.ScriptedExpert`); needs ``reset(env)``."""

    name = "scripted"

    def __init__(self) -> None:
        super().__init__()
        self._expert = None

    def reset(self, env: Any = None) -> None:
        """Bind the expert to ``env`` (a MuGIL env right after its ``reset``)."""
        from mugil_envs.expert import ScriptedExpert

        super().reset(env)
        if env is None:
            raise ValueError("the scripted agent reads privileged sim state: call reset(env) with the MuGIL env")
        self._expert = ScriptedExpert(env.unwrapped)
        self._expert.reset()

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """The expert's next action, ``(1, 7)``."""
        if self._expert is None:
            raise RuntimeError("scripted agent: call reset(env) after env.reset() before acting")
        return self._expert.act()[0][None]
