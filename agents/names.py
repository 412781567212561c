"""The learned agents, by name: the one table the registry, checkpoints, training and the runner read."""

from __future__ import annotations

__all__ = ["LEARNED", "LEARNED_AGENTS"]

LEARNED_AGENTS: dict[str, tuple[str, str]] = {
    "mdt": ("agents.mdt.policy:MDTPolicy", "agents.mdt.policy:MDTAgent"),
    "mugil": ("agents.mugil.policy:MuGILPolicy", "agents.mugil.policy:MuGILAgent"),
}
"""Name -> (its policy class, the :class:`~agents.base.Agent` class acting with it), imported lazily."""
LEARNED = tuple(LEARNED_AGENTS)
"""The learned agents' names (they train with ``python -m agents.train`` and need a checkpoint to act)."""
