"""Roll agents out on the MuGIL suites: episode specs, worker processes or Ray, resumable runs.

## Evaluation protocol

* **Episodes.** For every suite and task, ``rollouts`` episodes (the paper: 20 per task);
  episode ``i`` loads the task's fixed LIBERO init state ``i mod 50`` (MDT's rollout), so every
  agent meets the same starting scenes. Each episode's ``reset`` seed derives from the run seed
  and the episode (``SeedSequence([seed, suite index, task_id, episode])``) and is recorded.
* **Settling.** After the init state is loaded, ``settle_steps`` open-gripper no-ops run inside
  ``reset`` (default 10, the OpenVLA/lerobot convention; the MDT/MoDE rollout uses 5). They are
  not counted.
* **Step limits.** Policy steps per episode: the suite's limit (Spatial 220, Object 280, Goal
  300, LIBERO-10 520, LIBERO-90 400), or one ``max_steps`` for every suite (MDT/MoDE: 520).
* **Success.** The task's BDDL goal holds at some policy step; the episode ends there. Stage
  flags (latched, any order) and the ordered stage depth are recorded at the end.
* **Language.** What the agent is conditioned on at each step: ``coarse`` (default) the task
  instruction; ``oracle-fine`` the env's fine instruction of the current stage
  (``info["instruction"]["fine"]``, privileged); ``predicted`` the fine instruction of the stage
  the agent's own stage head predicts. The head names one of S classes
  (``agent.predict_stage(obs, coarse) -> int`` in ``[0, agent.num_stage_classes)``); a task with
  K > S stages shares a class among several stages (the annotator's ``floor(j S / K)``), and the
  class is fed as the first stage of its range (``first_segment_of_class``), which needs only
  the task's K, no simulator state.
* **Randomness.** Python's, NumPy's and (when imported) torch's global generators are seeded
  with the episode seed before each episode, so sampling agents that use them repeat per
  episode whatever the worker schedule. Agents with their own generator (``RandomAgent``)
  continue its stream.

Whichever protocol ran is recorded in the result file's ``protocol`` and ``env`` fields.

## Execution

Episodes run in worker processes (``spawn`` or ``forkserver``: a GL context cannot cross a
``fork``), each building its own agent from a picklable :class:`AgentFactory` and its own env;
or on Ray actors (``ray_address="local"`` or a cluster address; ``ray`` is imported only
then); or in this process (``workers=0``). Every finished episode is appended to a journal
(``<results>/<run_id>.episodes.jsonl``, flushed and fsynced per line) by this process alone;
rerunning the same :class:`EvalSpec` resumes from it and never repeats an episode. The final
``<run_id>.json`` is written atomically and then the journal is removed.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib
import json
import multiprocessing as mp
import os
import random
import re
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from agents.base import Agent
from benchmarks.results import (
    EpisodeRecord,
    ResultFileError,
    RunResult,
    capture_git,
    capture_hardware,
    capture_versions,
    load_result,
    now_iso,
    write_result,
)
from mugil_envs import env_id
from mugil_envs.annotate.assign import first_segment_of_class
from mugil_envs.tasks.suites import EVAL_SUITES, SUITE_MAX_STEPS, SUITES, check_index, check_suite, suite_tasks

__all__ = [
    "ENV_KWARGS",
    "LANGUAGES",
    "AgentFactory",
    "EpisodeJournal",
    "EpisodeRecorder",
    "EpisodeRunner",
    "EpisodeSpec",
    "EvalSpec",
    "RecorderFactory",
    "evaluate",
]

LANGUAGES = ("coarse", "oracle-fine", "predicted")
"""Conditioning language modes of the protocol."""
ENV_KWARGS = frozenset({"obs_mode", "cameras", "camera_size", "render_quality", "image_flip"})
"""Env settings an agent (``agent.env_kwargs``) or the caller may choose; the protocol owns the rest."""
MP_CONTEXTS = ("forkserver", "spawn")


# --- what to run ----------------------------------------------------------------------------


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
        obj: Any = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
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
        language: ``coarse | oracle-fine | predicted`` (see the module docstring).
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
        _check_env_kwargs("env_kwargs", self.env_kwargs)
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
        """sha256 of the defining settings: a rerun with the same identity resumes the same run."""
        blob = json.dumps(asdict(self), sort_keys=True, default=list)
        return hashlib.sha256(blob.encode()).hexdigest()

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


def episode_seed(run_seed: int, suite: str, task_id: int, episode: int) -> int:
    """The ``reset`` seed of one episode of a run: ``SeedSequence([run_seed, suite index, task_id, episode])``."""
    return int(np.random.SeedSequence([run_seed, SUITES.index(suite), task_id, episode]).generate_state(1)[0])


def _check_positive(name: str, value: Any, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise ValueError(f"{name} must be a positive int{' or None' if allow_none else ''}, got {value!r}")


def _check_env_kwargs(where: str, kwargs: Any) -> None:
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


# --- recording hook -------------------------------------------------------------------------


class EpisodeRecorder(Protocol):
    """Per-episode hook, called in the worker (e.g. a rerun recording)."""

    def step(self, t: int, obs: dict[str, np.ndarray], info: dict[str, Any], language: str, action: np.ndarray) -> None:
        """Policy step ``t``: the observation and info the agent saw, the language in force, its action."""

    def finish(self, obs: dict[str, np.ndarray], info: dict[str, Any], record: EpisodeRecord) -> None:
        """The final observation and info, and the episode's record."""


RecorderFactory = Callable[[EpisodeSpec, Any], EpisodeRecorder]
"""Picklable ``(episode, env) -> EpisodeRecorder``, called in the worker after ``env.reset``."""


# --- worker side ----------------------------------------------------------------------------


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

    def _env_for(self, suite: str):
        if self._suite != suite:
            import gymnasium as gym

            self.close()
            self._env = gym.make(
                env_id(suite),
                max_episode_steps=self.spec.step_limit(suite),
                settle_steps=self.spec.settle_steps,
                **self.env_kwargs,
            )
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
        _seed_globals(episode.seed)
        obs, info = env.reset(seed=episode.seed, options={"task_id": episode.task_id, "init_state": episode.init_state})
        self.agent.reset(env)
        recorder = self.recorder(episode, env) if self.recorder is not None else None
        premise = info.get("premise_ok")
        first: list[int | None] = [0 if f else None for f in info["stages_reached"]]
        steps, success = 0, bool(info["is_success"])
        while True:
            language = self._language(env, obs, info)
            action = np.asarray(self.agent.select_action(obs, language), np.float32)
            if recorder is not None:
                recorder.step(steps, obs, info, language, action)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            success = success or bool(info["is_success"])
            first = [s if s is not None or not f else steps for s, f in zip(first, info["stages_reached"], strict=True)]
            if terminated or truncated:
                break
        record = EpisodeRecord(
            suite=episode.suite,
            task_id=episode.task_id,
            task_name=info["task_name"],
            episode=episode.episode,
            init_state=episode.init_state,
            seed=episode.seed,
            success=success,
            steps=steps,
            num_stages=int(info["num_stages"]),
            stages_reached=[bool(f) for f in info["stages_reached"]],
            furthest_stage=int(info["stage"]),
            stage_first_step=first,
            premise_ok=None if premise is None else bool(premise),
            host=socket.gethostname(),
            wall_s=round(time.perf_counter() - start, 3),
        )
        if recorder is not None:
            recorder.finish(obs, info, record)
        return record

    def _language(self, env, obs: dict[str, np.ndarray], info: dict[str, Any]) -> str:
        mode = self.spec.language
        if mode == "coarse":
            return info["instruction"]["coarse"]
        if mode == "oracle-fine":
            return info["instruction"]["fine"]
        classes = int(self.agent.num_stage_classes)
        stage_class = self.agent.predict_stage(obs, info["instruction"]["coarse"])
        if isinstance(stage_class, bool) or not isinstance(stage_class, int | np.integer) \
                or not 0 <= stage_class < classes:  # fmt: skip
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


def _seed_globals(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    if "torch" in sys.modules:  # only agents that use torch import it
        sys.modules["torch"].manual_seed(seed)


_RUNNER: EpisodeRunner | None = None


def _init_worker(spec: EvalSpec, env_kwargs: dict[str, Any], recorder: RecorderFactory | None) -> None:
    global _RUNNER
    from multiprocessing.util import Finalize

    _RUNNER = EpisodeRunner(spec, env_kwargs, recorder)
    Finalize(_RUNNER, _RUNNER.close, exitpriority=10)  # pool workers leave through os._exit: no atexit


def _run_in_worker(episode: EpisodeSpec) -> dict[str, Any]:
    return _RUNNER.run(episode)


# --- journal --------------------------------------------------------------------------------


class EpisodeJournal:
    """Append-only JSONL of finished episodes: a header line, then one record per line.

    Each append is flushed and fsynced. On open, a truncated last line (a kill mid-write) is cut
    off; a malformed line elsewhere, or a header of another run, is a :class:`ResultFileError`.
    An exclusive lock refuses a second process on the same run.
    """

    def __init__(self, path: str | os.PathLike, header: dict[str, Any]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a+b")  # noqa: SIM115 - held open for appends, closed in close()
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            self._file.close()
            raise RuntimeError(f"another evaluation of this run holds {self.path}; wait for it or stop it") from e
        self.header, self.records = self._load(header)

    def _load(self, header: dict[str, Any]) -> tuple[dict[str, Any], dict[tuple[str, int, int], EpisodeRecord]]:
        self._file.seek(0)
        lines = self._file.read().split(b"\n")
        good = 0  # byte offset after the last complete, valid line
        parsed: list[Any] = []
        for i, line in enumerate(lines):
            last = i == len(lines) - 1  # text after the final newline: empty, or a torn write
            try:
                value = json.loads(line) if line else None
            except json.JSONDecodeError as e:
                if last:
                    break
                raise ResultFileError(f"{self.path}: line {i + 1} is not valid JSON ({e})") from e
            if last:
                break
            parsed.append(value)
            good += len(line) + 1
        self._file.truncate(good)
        if not parsed:
            self._write(header)
            return header, {}
        stored = parsed[0]
        if not isinstance(stored, dict) or stored.get("identity") != header["identity"]:
            raise ResultFileError(
                f"{self.path}: journal of another run (identity {stored!r}); expected {header['identity']}"
            )
        records: dict[tuple[str, int, int], EpisodeRecord] = {}
        for i, value in enumerate(parsed[1:], start=2):
            record = EpisodeRecord.from_dict(value, f"{self.path}: line {i}")
            records.setdefault(record.key, record)
        return stored, records

    def _write(self, data: dict[str, Any]) -> None:
        self._file.seek(0, os.SEEK_END)
        self._file.write(json.dumps(data).encode() + b"\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, record: EpisodeRecord) -> None:
        """Durably add a finished episode (ignored if its key is already there)."""
        if record.key not in self.records:
            self._write(record.to_dict())
            self.records[record.key] = record

    def close(self, remove: bool = False) -> None:
        """Release the lock; ``remove`` deletes the file (its records are in the final JSON)."""
        if remove:
            self.path.unlink(missing_ok=True)
        self._file.close()


# --- driver ---------------------------------------------------------------------------------


def evaluate(
    spec: EvalSpec,
    results_dir: str | os.PathLike,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    recorder: RecorderFactory | None = None,
    mp_context: str = "forkserver",
    progress: Callable[[EpisodeRecord, int, int], None] | None = None,
) -> RunResult:
    """Run (or resume) ``spec`` and write ``results_dir/<run_id>.json``.

    Args:
        spec: what to evaluate.
        results_dir: folder of result files (``leaderboard/results``).
        workers: worker processes or Ray actors; ``0`` runs in this process.
        ray_address: ``None`` for local processes, ``"local"`` for a local Ray instance, or a Ray
            cluster address (the package must be installed on every node).
        recorder: per-episode hook factory (picklable), e.g. rerun recordings.
        mp_context: ``"forkserver"`` or ``"spawn"``.
        progress: called as ``progress(record, done, total)`` after each finished episode.

    Returns:
        The run's result, as written.
    """
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 0:
        raise ValueError(f"workers must be a non-negative int, got {workers!r}")
    if mp_context not in MP_CONTEXTS:
        raise ValueError(
            f"mp_context must be one of {list(MP_CONTEXTS)} (a GL context cannot cross fork), got {mp_context!r}"
        )
    if ray_address is not None and workers == 0:
        raise ValueError("ray_address needs workers >= 1 (the number of Ray actors), got workers=0")
    probe = spec.agent()  # fail here, before any worker starts, on a bad factory or checkpoint
    if spec.language == "predicted" and not (
        callable(getattr(probe, "predict_stage", None)) and isinstance(getattr(probe, "num_stage_classes", None), int)
    ):
        raise ValueError(
            f"language='predicted' needs an agent with predict_stage(obs, language) -> int and "
            f"num_stage_classes (a stage head); {probe.name!r} has none: use 'coarse' or 'oracle-fine'"
        )
    agent_env = dict(getattr(probe, "env_kwargs", None) or {})
    _check_env_kwargs(f"agent {probe.name!r} env_kwargs", agent_env)
    env_kwargs = {**agent_env, **spec.env_kwargs}
    env_info = _describe_env(spec, env_kwargs)
    agent_info = {
        "label": spec.agent.row_label,
        "name": probe.name,
        "target": spec.agent.target,
        "kwargs": spec.agent.kwargs,
    }
    del probe

    results_dir = Path(results_dir)
    run_id, identity = spec.run_id(), spec.identity()
    final = results_dir / f"{run_id}.json"
    journal = EpisodeJournal(results_dir / f"{run_id}.episodes.jsonl", {"identity": identity, "started": now_iso()})
    try:
        started = journal.header["started"]
        if final.exists():  # finished before: its episodes count as done
            previous = load_result(final)
            if previous.identity != identity:
                raise ResultFileError(f"{final}: identity {previous.identity} differs from this run's {identity}")
            started = previous.started
            for record in previous.episodes:
                journal.append(record)
        episodes = spec.episodes()
        todo = [e for e in episodes if e.key not in journal.records]
        if workers == 0:
            stream = _run_inline(todo, spec, env_kwargs, recorder)
        elif ray_address is not None:
            stream = _run_ray(todo, spec, env_kwargs, recorder, workers, ray_address)
        else:
            stream = _run_pool(todo, spec, env_kwargs, recorder, workers, mp_context)
        with closing(stream):  # stops the workers if anything below raises
            for record in stream:
                journal.append(record)
                if progress is not None:
                    progress(record, len(journal.records), len(episodes))
        wanted = {e.key for e in episodes}
        result = RunResult(
            run_id=run_id,
            identity=identity,
            agent=agent_info,
            preset=spec.preset,
            config=spec.config,
            protocol=spec.protocol(),
            env=env_info,
            seeds={
                "seed": spec.seed,
                "episode_seed": "SeedSequence([seed, SUITES.index(suite), task_id, episode]).generate_state(1)[0]",
            },
            versions=capture_versions(),
            git=capture_git(),
            hardware=capture_hardware(),
            started=started,
            finished=now_iso(),
            episodes=sorted((r for k, r in journal.records.items() if k in wanted), key=lambda r: r.key),
        )
        write_result(result, results_dir)
    except BaseException:
        journal.close()
        raise
    journal.close(remove=True)
    return result


def _describe_env(spec: EvalSpec, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env settings as the env resolves them (constructing it builds no simulation)."""
    import gymnasium as gym

    env = gym.make(env_id(spec.suites[0]), settle_steps=spec.settle_steps, **env_kwargs)
    u = env.unwrapped
    info = {
        "obs_mode": u.obs_mode,
        "cameras": list(u.cameras),
        "camera_size": u.camera_size,
        "render_quality": u.render_quality,
        "image_flip": u.image_flip,
        "env_version": u.env_version,
    }
    env.close()
    return info


def _run_inline(todo, spec, env_kwargs, recorder) -> Iterator[EpisodeRecord]:
    if not todo:
        return
    runner = EpisodeRunner(spec, env_kwargs, recorder)
    try:
        for episode in todo:
            yield EpisodeRecord.from_dict(runner.run(episode))
    finally:
        runner.close()


def _run_pool(todo, spec, env_kwargs, recorder, workers, mp_context) -> Iterator[EpisodeRecord]:
    if not todo:
        return
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(todo)),
        mp_context=mp.get_context(mp_context),
        initializer=_init_worker,
        initargs=(spec, env_kwargs, recorder),
    )
    try:
        pending = {pool.submit(_run_in_worker, e) for e in todo}  # submitted in order: tasks stay grouped
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                try:
                    data = future.result()
                except BrokenProcessPool as e:
                    raise RuntimeError(
                        "a worker process died (a crash, out of memory, or a __main__ module without an "
                        "`if __name__ == '__main__':` guard); finished episodes are in the journal: rerun to resume"
                    ) from e
                yield EpisodeRecord.from_dict(data)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_ray(todo, spec, env_kwargs, recorder, workers, address) -> Iterator[EpisodeRecord]:
    if not todo:
        return
    try:
        import ray
    except ImportError as e:
        raise ImportError("ray_address needs Ray: pip install 'mugil-bench[ray]' (or pip install ray)") from e
    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False)
        else:
            ray.init(address=address)
    actor_cls = ray.remote(num_cpus=1)(EpisodeRunner)
    actors = [actor_cls.remote(spec, env_kwargs, recorder) for _ in range(min(workers, len(todo)))]
    queue = deque(todo)
    pending: dict[Any, Any] = {}
    try:
        for actor in actors:
            pending[actor.run.remote(queue.popleft())] = actor
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            actor = pending.pop(ref)
            record = EpisodeRecord.from_dict(ray.get(ref))
            if queue:
                pending[actor.run.remote(queue.popleft())] = actor
            yield record
    finally:
        for actor in actors:
            ray.kill(actor)
        if started_here:
            ray.shutdown()
