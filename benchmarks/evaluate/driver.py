"""The driver: run (or resume) an :class:`~benchmarks.evaluate.spec.EvalSpec` inline, on worker processes or on Ray."""

from __future__ import annotations

import multiprocessing as mp
import os
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from pathlib import Path
from typing import Any

from benchmarks.evaluate.batched import can_batch, run_batched
from benchmarks.evaluate.journal import EpisodeJournal
from benchmarks.evaluate.runner import EpisodeRunner, RecorderFactory, init_worker, run_in_worker
from benchmarks.evaluate.spec import EvalSpec, check_env_kwargs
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

__all__ = ["MP_CONTEXTS", "evaluate"]

MP_CONTEXTS = ("forkserver", "spawn")
"""Start methods of worker processes (a GL context cannot cross a ``fork``)."""


def evaluate(
    spec: EvalSpec,
    results_dir: str | os.PathLike,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    recorder: RecorderFactory | None = None,
    mp_context: str = "forkserver",
    progress: Callable[[EpisodeRecord, int, int], None] | None = None,
    batched: bool = False,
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
        batched: with ``workers >= 1``, envs in the workers and one policy call per round over every due
            episode in this process (:mod:`benchmarks.evaluate.batched`), where the agent qualifies; the
            same episodes and seeds as the unbatched path.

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
    env_kwargs, agent_info, probe = _probe_agent(spec)
    env_info = _describe_env(spec, env_kwargs)

    results_dir = Path(results_dir)
    run_id, identity = spec.run_id(), spec.identity()
    final = results_dir / f"{run_id}.json"
    journal = EpisodeJournal(results_dir / f"{run_id}.episodes.jsonl", {"identity": identity, "started": now_iso()})
    try:
        started = journal.header["started"]
        episodes = spec.episodes()
        if final.exists():  # finished before: its episodes count as done
            previous = load_result(final)
            if previous.identity != identity:
                raise ResultFileError(f"{final}: identity {previous.identity} differs from this run's {identity}")
            if {e.key for e in episodes} <= {r.key for r in previous.episodes}:
                journal.close(remove=True)
                return previous  # complete: left as written, with the commit and versions that ran it
            started = previous.started
            for record in previous.episodes:
                journal.append(record)
        todo = [e for e in episodes if e.key not in journal.records]
        if batched and workers >= 1 and ray_address is None and can_batch(probe, spec, recorder):
            stream = run_batched(todo, spec, env_kwargs, workers, mp_context, agent=probe)
        elif workers == 0:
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
        records = sorted((r for k, r in journal.records.items() if k in wanted), key=lambda r: r.key)
        result = _result(spec, agent_info, env_info, started, records)
        write_result(result, results_dir)
    except BaseException:
        journal.close()
        raise
    journal.close(remove=True)
    return result


def _probe_agent(spec: EvalSpec) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """Build the agent once here, so a bad factory, checkpoint or language fails before any worker starts.

    Returns the env kwargs (the agent's, then the spec's), the result file's ``agent`` record and the agent.
    """
    probe = spec.agent()
    if spec.language == "predicted" and not (
        callable(getattr(probe, "predict_stage", None)) and isinstance(getattr(probe, "num_stage_classes", None), int)
    ):
        raise ValueError(
            f"language='predicted' needs an agent with predict_stage(obs, language) -> int and "
            f"num_stage_classes (a stage head); {probe.name!r} has none: use 'coarse', 'oracle-fine' or 'oracle-both'"
        )
    agent_env = dict(getattr(probe, "env_kwargs", None) or {})
    check_env_kwargs(f"agent {probe.name!r} env_kwargs", agent_env)
    agent_info = {
        "label": spec.agent.row_label,
        "name": probe.name,
        "target": spec.agent.target,
        "kwargs": spec.recorded_kwargs(),
    }
    return {**agent_env, **spec.env_kwargs}, agent_info, probe


def _result(spec: EvalSpec, agent: dict, env: dict, started: str, episodes: list[EpisodeRecord]) -> RunResult:
    """The run's result file: what ran, on what, and every episode."""
    return RunResult(
        run_id=spec.run_id(),
        identity=spec.identity(),
        agent=agent,
        preset=spec.preset,
        config=spec.config,
        protocol=spec.protocol(),
        env=env,
        seeds={
            "seed": spec.seed,
            "episode_seed": "SeedSequence([seed, suite_number(suite), task_id, episode]).generate_state(1)[0]",
        },
        versions=capture_versions(),
        git=capture_git(),
        hardware=capture_hardware(),
        started=started,
        finished=now_iso(),
        episodes=episodes,
    )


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
        "physics": u.physics,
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
        initializer=init_worker,
        initargs=(spec, env_kwargs, recorder),
    )
    try:
        pending = {pool.submit(run_in_worker, e) for e in todo}  # submitted in order: tasks stay grouped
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
