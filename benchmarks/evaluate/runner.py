"""The worker side: one agent and one env running episodes, and the per-episode recording hook."""

from __future__ import annotations

import random
import socket
import sys
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from agents.base import ChunkedAgent
from benchmarks.evaluate.spec import EpisodeSpec, EvalSpec
from benchmarks.results import EpisodeRecord
from mugil_envs import env_id
from mugil_envs.annotate.assign import first_segment_of_class

__all__ = [
    "LANGUAGE_KEYS",
    "MAX_CHUNK",
    "EpisodeRecorder",
    "EpisodeRunner",
    "EpisodeTally",
    "RecorderFactory",
    "init_worker",
    "language_for",
    "make_env",
    "run_in_worker",
    "seed_globals",
]


class EpisodeRecorder(Protocol):
    """Per-episode hook, called in the worker (e.g. a rerun recording)."""

    def step(self, t: int, obs: dict[str, np.ndarray], info: dict[str, Any], language: str, action: np.ndarray) -> None:
        """Policy step ``t``: the observation and info the agent saw, the language in force, its action."""

    def finish(self, obs: dict[str, np.ndarray], info: dict[str, Any], record: EpisodeRecord) -> None:
        """The final observation and info, and the episode's record."""


RecorderFactory = Callable[[EpisodeSpec, Any], EpisodeRecorder]
"""Picklable ``(episode, env) -> EpisodeRecorder``, called in the worker after ``env.reset``."""


# --- worker side ----------------------------------------------------------------------------


MAX_CHUNK = 256
"""The longest open-loop action chunk the evaluator steps at once."""


def make_env(spec: EvalSpec, suite: str, env_kwargs: dict[str, Any]):
    """The env ``spec`` evaluates ``suite`` in: its step limit and settle steps, the agent's and spec's kwargs."""
    import gymnasium as gym

    return gym.make(
        env_id(suite), max_episode_steps=spec.step_limit(suite), settle_steps=spec.settle_steps, **env_kwargs
    )


class EpisodeRunner:
    """One agent and one env (rebuilt when the suite changes) in one process; runs episodes."""

    def __init__(self, spec: EvalSpec, env_kwargs: dict[str, Any], recorder: RecorderFactory | None = None):
        from mugil_envs.sim.gl import configure_headless_gl

        configure_headless_gl()
        self.spec = spec
        self.env_kwargs = dict(env_kwargs)
        self.recorder = recorder
        self.agent = spec.agent()
        if "torch" in sys.modules:  # a process per core: more intra-op threads only contend (20 ms vs 2.4 s a chunk)
            sys.modules["torch"].set_num_threads(1)
        self._env = None
        self._suite: str | None = None
        self._chunked: tuple[Any, Any] = (None, None)  # (env, its ActionChunk wrapper)

    def _env_for(self, suite: str):
        if self._suite != suite:
            self.close()
            self._env = make_env(self.spec, suite, self.env_kwargs)
            self._suite = suite
        return self._env

    def run(self, episode: EpisodeSpec) -> dict[str, Any]:
        """Run ``episode``; returns its :class:`EpisodeRecord` as a dict (plain types cross processes)."""
        try:
            return self._run(episode).to_dict()
        except Exception as e:
            raise RuntimeError(f"{episode} failed: {type(e).__name__}: {e}") from e

    def _run(self, episode: EpisodeSpec) -> EpisodeRecord:
        start = time.perf_counter()
        env = self._env_for(episode.suite)
        seed_globals(episode.seed)
        obs, info = env.reset(seed=episode.seed, options={"task_id": episode.task_id, "init_state": episode.init_state})
        self.agent.reset(env)
        recorder = self.recorder(episode, env) if self.recorder is not None else None
        tally = EpisodeTally(episode, info)
        # a chunking agent executes its chunks open loop: the frames inside a chunk are never read, so they are not
        # rendered (ActionChunk); every frame is read by a recorder, and by the stage head of 'predicted'
        chunked = isinstance(self.agent, ChunkedAgent) and recorder is None and self.spec.language != "predicted"
        while True:
            language = self._language(env, obs, info)
            if chunked:
                chunk = self.agent.take_actions(obs, language)
                obs, _, terminated, truncated, info = self._chunk_env(env).step(chunk)
                step_infos = info["chunk_infos"]
            else:
                action = np.asarray(self.agent.select_action(obs, language), np.float32)
                if recorder is not None:
                    recorder.step(tally.steps, obs, info, language, action)
                obs, _, terminated, truncated, info = env.step(action)
                step_infos = [info]
            tally.add(step_infos)
            if terminated or truncated:
                break
        record = tally.record(info, time.perf_counter() - start)
        if recorder is not None:
            recorder.finish(obs, info, record)
        return record

    def _chunk_env(self, env):
        if self._chunked[0] is not env:
            from mugil_envs.wrappers import ActionChunk

            self._chunked = (env, ActionChunk(env, max_actions=MAX_CHUNK))
        return self._chunked[1]

    def _language(self, env, obs: dict[str, np.ndarray], info: dict[str, Any]) -> str:
        mode = self.spec.language
        if mode != "predicted":
            return language_for(mode, info)
        classes = int(self.agent.num_stage_classes)
        stage_class = self.agent.predict_stage(obs, info["instruction"]["coarse"])
        if (
            isinstance(stage_class, bool)
            or not isinstance(stage_class, int | np.integer)
            or not 0 <= stage_class < classes
        ):
            raise ValueError(
                f"{self.agent.name}.predict_stage must return an int in [0, {classes}), got {stage_class!r}"
            )
        stage = first_segment_of_class(int(stage_class), int(info["num_stages"]), classes)
        return env.unwrapped.plan.instruction(stage)["fine"]

    def close(self) -> None:
        """Close the env (frees the simulation and its GL context)."""
        if self._env is not None:
            self._env.close()
            self._env, self._suite = None, None


LANGUAGE_KEYS = {"coarse": "coarse", "oracle-fine": "fine", "oracle-both": "both"}
"""Evaluation languages read from the env's ``info["instruction"]`` (``predicted`` asks the agent)."""


def language_for(mode: str, info: dict[str, Any]) -> str:
    """The instruction ``mode`` feeds at a step whose ``info`` is given (every mode but ``predicted``)."""
    return info["instruction"][LANGUAGE_KEYS[mode]]


class EpisodeTally:
    """One episode's running record: steps, success and the first step of every stage, from the env's infos.

    Args:
        episode: the episode.
        info: the ``info`` of its ``reset``.
        batched: its actions come from policy calls shared with other episodes (recorded).
    """

    def __init__(self, episode: EpisodeSpec, info: dict[str, Any], batched: bool = False):
        self.episode, self.batched = episode, batched
        self.premise = info.get("premise_ok")
        self.first: list[int | None] = [0 if f else None for f in info["stages_reached"]]
        self.steps, self.success = 0, bool(info["is_success"])

    def add(self, step_infos: list[dict[str, Any]]) -> None:
        """Count env steps, each with its info (``is_success``, ``stages_reached``)."""
        for step_info in step_infos:
            self.steps += 1
            self.success = self.success or bool(step_info["is_success"])
            self.first = [
                s if s is not None or not f else self.steps
                for s, f in zip(self.first, step_info["stages_reached"], strict=True)
            ]

    def record(self, info: dict[str, Any], wall_s: float) -> EpisodeRecord:
        """The finished episode's record, from its last ``info``."""
        e = self.episode
        return EpisodeRecord(
            suite=e.suite,
            task_id=e.task_id,
            task_name=info["task_name"],
            episode=e.episode,
            init_state=e.init_state,
            seed=e.seed,
            success=self.success,
            steps=self.steps,
            num_stages=int(info["num_stages"]),
            stages_reached=[bool(f) for f in info["stages_reached"]],
            furthest_stage=int(info["stage"]),
            stage_first_step=self.first,
            premise_ok=None if self.premise is None else bool(self.premise),
            host=socket.gethostname(),
            wall_s=round(wall_s, 3),
            batched=self.batched,
            sim_stable=None if info.get("sim_stable") is None else bool(info["sim_stable"]),
        )


def seed_globals(seed: int) -> None:
    """Seed Python's, NumPy's and (when imported) torch's global generators with an episode's seed."""
    random.seed(seed)
    np.random.seed(seed)
    if "torch" in sys.modules:  # only agents that use torch import it
        sys.modules["torch"].manual_seed(seed)


_RUNNER: EpisodeRunner | None = None


def init_worker(spec: EvalSpec, env_kwargs: dict[str, Any], recorder: RecorderFactory | None) -> None:
    """A pool worker's initializer: build this process's :class:`EpisodeRunner`."""
    global _RUNNER
    from multiprocessing.util import Finalize

    _RUNNER = EpisodeRunner(spec, env_kwargs, recorder)
    Finalize(_RUNNER, _RUNNER.close, exitpriority=10)  # pool workers leave through os._exit: no atexit


def run_in_worker(episode: EpisodeSpec) -> dict[str, Any]:
    """Run ``episode`` on this worker's runner; the record as a dict (picklable)."""
    return _RUNNER.run(episode)
