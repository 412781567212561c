"""Training checkpoints: one ``torch.save`` file carrying everything needed to resume or to act.

Contents (``weights_only``-loadable): ``format``, ``agent`` (``mdt | mugil``), ``config``
(dataclass fields), ``policy_kwargs`` (data-dependent sizes), ``model`` and ``ema`` state dicts
(the normaliser's statistics are buffers in both), ``optimizer``, ``scheduler``, ``step``,
``vocabulary`` (instruction strings, encoder name, frozen embeddings), ``env_kwargs`` (the
``gymnasium.make`` arguments matching the training observations), ``data`` (files, sizes) and
``history`` (the logged loss rows).
"""

from __future__ import annotations

import importlib
import os
import pickle
from pathlib import Path
from typing import Any

import torch

from agents.names import LEARNED_AGENTS
from mugil_envs.files import atomic_write

__all__ = [
    "AGENT_CLASSES",
    "FORMAT",
    "POLICIES",
    "agent_payload",
    "load_agent",
    "load_checkpoint",
    "policy_class",
    "save_checkpoint",
]

FORMAT = 1
POLICIES = {name: classes[0] for name, classes in LEARNED_AGENTS.items()}
"""Learned agent name -> policy class (imported lazily)."""
AGENT_CLASSES = {name: classes[1] for name, classes in LEARNED_AGENTS.items()}
"""Learned agent name -> the :class:`~agents.base.Agent` class acting with its policy."""


def _import(name: str, table: dict[str, str]) -> type:
    if name not in table:
        raise ValueError(f"learned agents are {sorted(table)}, got {name!r}")
    module, cls = table[name].split(":")
    return getattr(importlib.import_module(module), cls)


def policy_class(name: str) -> type:
    """The policy class of learned agent ``name``."""
    return _import(name, POLICIES)


def agent_payload(policy, vocabulary, env_kwargs: dict[str, Any], preset: str) -> dict[str, Any]:
    """The checkpoint entries acting needs, with ``policy``'s weights as ``ema``.

    ``agent``, ``preset``, ``config``, ``policy_kwargs``, ``ema``, ``vocabulary``, ``env_kwargs``;
    training adds its optimiser state (see the module docstring).
    """
    return {
        "agent": policy.name,
        "preset": preset,
        "config": policy.config.to_dict(),
        "policy_kwargs": dict(policy.init_kwargs),
        "ema": policy.state_dict(),
        "vocabulary": vocabulary.state_dict(),
        "env_kwargs": dict(env_kwargs),
    }


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically (:func:`mugil_envs.files.atomic_write`)."""
    with atomic_write(path) as tmp:
        torch.save({"format": FORMAT, **payload}, tmp)


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint (tensors on the CPU), checking its format."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (EOFError, OSError, RuntimeError, pickle.UnpicklingError) as error:
        raise ValueError(f"{path}: not a readable checkpoint (empty, truncated or another file?): {error}") from error
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(f"{path}: expected an agents.train checkpoint of format {FORMAT}, got {found!r}")
    return payload


def load_agent(
    path: str | os.PathLike,
    expect: str | None = None,
    seed: int | None = None,
    device: str | None = None,
    execute_steps: int | None = None,
):
    """An agent (:data:`AGENT_CLASSES`) acting with the checkpoint's EMA weights.

    Args:
        path: a checkpoint written by ``python -m agents.train``.
        expect: raise unless the checkpoint is of this agent (``mdt`` or ``mugil``).
        seed: seed of the sampling noise (``None``: torch's global generator).
        device: where to run (default CPU).
        execute_steps: actions of each chunk executed before re-planning (default: the config's).
    """
    from agents.language import Vocabulary

    payload = load_checkpoint(path)
    if expect is not None and payload["agent"] != expect:
        raise ValueError(f"{path}: expected a {expect!r} checkpoint, got one of {payload['agent']!r}")
    cls = policy_class(payload["agent"])
    policy = cls(cls.config_class.from_dict(payload["config"]), **payload["policy_kwargs"])
    policy.load_state_dict(payload["ema"])
    vocabulary = Vocabulary.from_state_dict(payload["vocabulary"])
    agent_cls = _import(payload["agent"], AGENT_CLASSES)
    return agent_cls(
        policy, vocabulary, payload["env_kwargs"], seed=seed, device=device or "cpu", execute_steps=execute_steps
    )
