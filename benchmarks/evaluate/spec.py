"""What to evaluate: the agent factory, the episode list, the protocol, and the run's identity."""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import re
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from agents.base import Agent
from mugil_envs.files import portable_path
from mugil_envs.tasks.suites import (
    EVAL_SUITES,
    SUITE_MAX_STEPS,
    check_index,
    check_suite,
    suite_number,
    suite_tasks,
)

__all__ = [
    "DERIVED_CONFIG_KEYS",
    "ENV_KWARGS",
    "LANGUAGES",
    "AgentFactory",
    "EpisodeSpec",
    "EvalSpec",
    "check_env_kwargs",
    "episode_seed",
    "identity_of",
    "settings_digest",
]

LANGUAGES = ("coarse", "oracle-fine", "oracle-both", "predicted")
"""Conditioning language modes of the protocol."""
ENV_KWARGS = frozenset({"obs_mode", "cameras", "camera_size", "render_quality", "image_flip", "physics"})
"""Env settings an agent (``agent.env_kwargs``) or the caller may choose; the protocol owns the rest."""


@dataclass(frozen=True)
class AgentFactory:
    """A picklable recipe that builds an agent where it runs (a worker process or Ray actor).

    Attributes:
        target: ``"module:callable"`` returning an :class:`agents.base.Agent`, e.g.
            ``"agents.reference:RandomAgent"`` or ``"agents:make_agent"``.
        kwargs: JSON-serialisable keyword arguments, e.g. ``{"seed": 0}`` or
            ``{"spec": "mugil", "checkpoint": "runs/mugil/last.pt"}``.
        label: the leaderboard row name (default: ``kwargs["spec"]``, else the callable's name).
    """

    target: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    label: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.target, str) or not re.fullmatch(r"[\w.]+:[\w.]+", self.target):
            raise ValueError(f"target must be 'module:callable', got {self.target!r}")
        _check_json("agent kwargs", self.kwargs)

    @property
    def row_label(self) -> str:
        """The label shown on the leaderboard."""
        if self.label:
            return self.label
        return str(self.kwargs.get("spec") or self.target.rsplit(":", 1)[1])

    def __call__(self) -> Agent:
        """Import ``target`` and build the agent."""
        module, name = self.target.split(":")
        try:
            obj: Any = importlib.import_module(module)
        except ModuleNotFoundError as e:
            raise ValueError(
                f"agent {self.target!r}: cannot import module {module!r} ({e}); expected an installed package or a "
                f"module on PYTHONPATH"
            ) from e
        for part in name.split("."):
            if not hasattr(obj, part):
                owner = getattr(obj, "__name__", module)
                raise ValueError(f"agent {self.target!r}: {owner!r} has no attribute {part!r}")
            obj = getattr(obj, part)
        if not callable(obj):
            raise ValueError(f"agent {self.target!r}: expected a callable returning an Agent, got {type(obj).__name__}")
        try:
            signature = inspect.signature(obj)
        except (TypeError, ValueError):  # a builtin without one: let the call say
            signature = None
        if signature is not None:
            try:
                signature.bind(**self.kwargs)
            except TypeError as e:
                raise ValueError(
                    f"agent {self.target!r}: {e} (its signature: {name}{signature}; got keyword "
                    f"arguments {sorted(self.kwargs)})"
                ) from e
        agent = obj(**self.kwargs)
        if not isinstance(agent, Agent):
            raise ValueError(
                f"{self.target}(**{self.kwargs}) must return an Agent (name, reset, select_action, "
                f"predict_action_chunk), got {type(agent).__name__}"
            )
        return agent


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run: ``(suite, task_id, episode)`` and what it loads."""

    suite: str
    task_id: int
    episode: int
    init_state: int
    seed: int

    @property
    def key(self) -> tuple[str, int, int]:
        """``(suite, task_id, episode)``, as :attr:`benchmarks.results.EpisodeRecord.key`."""
        return self.suite, self.task_id, self.episode


@dataclass(frozen=True)
class EvalSpec:
    """Everything that defines a run (its :meth:`identity`); how it is executed is not part of it.

    Attributes:
        agent: builds the agent in each worker.
        suites: suites to evaluate (default: the paper's four).
        task_ids: task indices evaluated in every suite (default: all).
        rollouts: episodes per task (the paper: 20).
        seed: run seed, from which every episode seed derives.
        language: ``coarse | oracle-fine | oracle-both | predicted`` (see the module docstring).
        max_steps: one policy-step limit for every suite, or ``None`` for the per-suite limits.
        settle_steps: uncounted open-gripper no-ops after loading the init state.
        env_kwargs: env settings (keys in :data:`ENV_KWARGS`) overriding the agent's ``env_kwargs``.
        preset: the preset name recorded with the result (``smoke | quick | paper``).
        config: the training/agent config echo stored in the result (ablations are read from it).
    """

    agent: AgentFactory
    suites: tuple[str, ...] = EVAL_SUITES
    task_ids: tuple[int, ...] | None = None
    rollouts: int = 20
    seed: int = 0
    language: str = "coarse"
    max_steps: int | None = None
    settle_steps: int = 10
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    preset: str = "custom"
    config: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.agent, AgentFactory):
            raise ValueError(f"agent must be an AgentFactory, got {type(self.agent).__name__}")
        if isinstance(self.suites, str) or not self.suites:
            raise ValueError(f"suites must be a non-empty tuple of suite names, got {self.suites!r}")
        object.__setattr__(self, "suites", tuple(check_suite(s) for s in self.suites))
        if self.task_ids is not None:
            if not self.task_ids:
                raise ValueError("task_ids must be None (all tasks) or a non-empty tuple of ints, got ()")
            for suite in self.suites:
                for t in self.task_ids:
                    check_index("task_id", t, len(suite_tasks(suite)), suite)
            object.__setattr__(self, "task_ids", tuple(int(t) for t in self.task_ids))
        _check_positive("rollouts", self.rollouts)
        _check_positive("max_steps", self.max_steps, allow_none=True)
        if not isinstance(self.settle_steps, int) or isinstance(self.settle_steps, bool) or self.settle_steps < 0:
            raise ValueError(f"settle_steps must be a non-negative int, got {self.settle_steps!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {self.seed!r}")
        if self.language not in LANGUAGES:
            raise ValueError(f"language must be one of {list(LANGUAGES)}, got {self.language!r}")
        check_env_kwargs("env_kwargs", self.env_kwargs)
        _check_json("config", self.config)

    def tasks(self, suite: str) -> tuple[int, ...]:
        """Task indices evaluated in ``suite``."""
        return self.task_ids if self.task_ids is not None else tuple(t.index for t in suite_tasks(suite))

    def step_limit(self, suite: str) -> int:
        """Policy steps allowed per episode of ``suite``."""
        return self.max_steps if self.max_steps is not None else SUITE_MAX_STEPS[suite]

    def episodes(self) -> list[EpisodeSpec]:
        """Every episode, ordered by suite, task and rollout index."""
        out = []
        for suite in self.suites:
            for task_id in self.tasks(suite):
                n_init = suite_tasks(suite)[task_id].num_init_states
                for episode in range(self.rollouts):
                    seed = episode_seed(self.seed, suite, task_id, episode)
                    out.append(EpisodeSpec(suite, task_id, episode, episode % n_init, seed))
        return out

    def identity(self) -> str:
        """sha256 of the defining settings: a rerun with the same identity resumes the same run.

        A checkpoint counts by its content (``config["checkpoint_sha256"]``, else the file's digest),
        not by where it lies: the same checkpoint on another machine or in another folder is the same
        run, and a retrained one at the same path is another.
        """
        return identity_of(asdict(self))

    def recorded_kwargs(self) -> dict[str, Any]:
        """The agent's kwargs as a result file records them: a checkpoint by :func:`portable_path`."""
        kwargs = dict(self.agent.kwargs)
        if isinstance(kwargs.get("checkpoint"), str):
            kwargs["checkpoint"] = portable_path(kwargs["checkpoint"])
        return kwargs

    def run_id(self) -> str:
        """``<agent label>-<preset>-<identity[:10]>``, safe as a file name."""
        slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{self.agent.row_label}-{self.preset}").strip("_.")
        return f"{slug}-{self.identity()[:10]}"

    def protocol(self) -> dict[str, Any]:
        """The protocol as recorded in result files."""
        return {
            "rollouts_per_task": self.rollouts,
            "tasks": {suite: list(self.tasks(suite)) for suite in self.suites},
            "init_states": "episode i of a task loads its fixed LIBERO init state i mod num_init_states",
            "step_limits": {suite: self.step_limit(suite) for suite in self.suites},
            "settle_steps": self.settle_steps,
            "language": self.language,
            "terminate_on_success": True,
        }


DERIVED_CONFIG_KEYS = frozenset({"train_samples", "train_seconds"})
"""Config keys read off a checkpoint that the identity already holds by its digest: left out of the identity, so
that a result recorded before they were written keeps its name when they are added."""


def identity_of(spec: dict[str, Any]) -> str:
    """:meth:`EvalSpec.identity` of ``asdict(spec)``: its JSON's sha256, a checkpoint path replaced by its digest.

    :data:`DERIVED_CONFIG_KEYS` are left out.
    """
    if DERIVED_CONFIG_KEYS & spec["config"].keys():
        spec = {**spec, "config": {k: v for k, v in spec["config"].items() if k not in DERIVED_CONFIG_KEYS}}
    kwargs = spec["agent"]["kwargs"]
    if isinstance(kwargs.get("checkpoint"), str):
        digest = spec["config"].get("checkpoint_sha256")
        if digest is None:
            from mugil_envs.files import file_sha256

            digest = file_sha256(kwargs["checkpoint"])
        spec = {**spec, "agent": {**spec["agent"], "kwargs": {**kwargs, "checkpoint": f"sha256:{digest}"}}}
    return settings_digest(spec)


def settings_digest(spec: dict[str, Any]) -> str:
    """sha256 of ``spec``'s canonical JSON (sorted keys, tuples as lists): the hash every run identity is."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=list).encode()).hexdigest()


def episode_seed(run_seed: int, suite: str, task_id: int, episode: int) -> int:
    """The ``reset`` seed of one episode of a run: ``SeedSequence([run_seed, suite number, task_id, episode])``.

    The suite number is :func:`mugil_envs.tasks.suites.suite_number`: LIBERO's suites keep 0-4.
    """
    return int(np.random.SeedSequence([run_seed, suite_number(suite), task_id, episode]).generate_state(1)[0])


def _check_positive(name: str, value: Any, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise ValueError(f"{name} must be a positive int{' or None' if allow_none else ''}, got {value!r}")


def check_env_kwargs(where: str, kwargs: Any) -> None:
    """Raise ``ValueError`` unless ``kwargs`` is a dict of :data:`ENV_KWARGS` keys only (``where`` names it)."""
    if not isinstance(kwargs, dict) or set(kwargs) - ENV_KWARGS:
        extra = sorted(set(kwargs) - ENV_KWARGS) if isinstance(kwargs, dict) else kwargs
        raise ValueError(f"{where} may only set {sorted(ENV_KWARGS)} (the protocol owns the rest), got {extra!r}")


def _check_json(what: str, value: Any) -> None:
    try:
        json.dumps(value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be JSON-serialisable, got {value!r} ({e})") from e
    if not isinstance(value, dict):
        raise ValueError(f"{what} must be a dict, got {type(value).__name__}")
