"""A saved stable-baselines3 model (PPO, SAC, TD3, ...) behind the runner's interface: ``sb3:PATH``.

The algorithm is read from the zip's ``data`` entry: the module of its ``policy_class``
(``stable_baselines3.sac.policies`` -> SAC; also TD3, DQN, sb3-contrib's TQC ...), or for the
shared on-policy policies of ``stable_baselines3.common`` the hyperparameters saved beside it
(``clip_range`` -> PPO, else ``n_steps`` -> A2C); ``algo=`` overrides. Observations: a
``Dict`` observation space gets the env observation's entries of the same keys; a ``Box`` space
gets ``proprio`` and ``state`` (those present) concatenated, flattened, and checked against its size.
The model's deterministic action is one step; the runner calls it every step.
"""

from __future__ import annotations

import importlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import ChunkedAgent
from mugil_envs import constants as C

__all__ = ["SB3Agent", "sb3_algorithm"]

_LOW_DIM_ORDER = (C.OBS_PROPRIO, C.OBS_STATE)


def sb3_algorithm(path: str | os.PathLike, algo: str | None = None) -> type:
    """The stable-baselines3 (or sb3-contrib) algorithm class that saved ``path`` (or named ``algo``)."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = data["policy_class"]["__module__"]  # e.g. "stable_baselines3.sac.policies"
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a stable-baselines3 model zip (no data/policy_class): {error}") from error
    package, name = module.split(".")[:2]
    if algo is None:
        algo = name if name != "common" else "ppo" if "clip_range" in data else "a2c" if "n_steps" in data else name
    cls = getattr(importlib.import_module(package), algo.upper(), None)
    if cls is None:
        raise ValueError(f"{path}: cannot tell the algorithm ({module}, guessed {algo!r}); pass algo='PPO' or the like")
    return cls


class SB3Agent(ChunkedAgent):
    """Acts with a saved stable-baselines3 model's deterministic policy.

    Args:
        path: the model zip (``model.save(path)``).
        algo: the algorithm class name (``PPO``, ``SAC`` ...); default: read from the zip.
        device: torch device of the model.
    """

    name = "sb3"

    def __init__(self, path: str | os.PathLike, algo: str | None = None, device: str = "cpu"):
        super().__init__()
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no stable-baselines3 model at {path}")
        self.path = path
        self.model = sb3_algorithm(path, algo).load(path, device=device)
        self.name = f"sb3:{path.name}"

    def observation(self, obs: dict[str, np.ndarray]) -> Any:
        """The env's observation dict as the model's observation."""
        from gymnasium import spaces

        space = self.model.observation_space
        if isinstance(space, spaces.Dict):
            missing = [k for k in space.spaces if k not in obs]
            if missing:
                raise ValueError(f"{self.name}: the model observes {list(space.spaces)}, the env gave {sorted(obs)}")
            return {k: np.asarray(obs[k]) for k in space.spaces}
        flat = np.concatenate([np.asarray(obs[k], np.float32).ravel() for k in _LOW_DIM_ORDER if k in obs])
        if flat.shape != space.shape:
            raise ValueError(
                f"{self.name}: the model observes a Box of shape {space.shape}; concat of "
                f"{[k for k in _LOW_DIM_ORDER if k in obs]} has shape {flat.shape}"
            )
        return flat

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """The model's deterministic action, ``(1, 7)``."""
        action, _ = self.model.predict(self.observation(obs), deterministic=True)
        return np.asarray(action, np.float32).reshape(1, -1)
