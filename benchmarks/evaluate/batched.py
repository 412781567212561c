"""Batched inference: envs in worker processes, the policy once per round in this process, over every due episode.

LeRobot's ``lerobot-eval`` batches one policy call over a vector of envs; this is the same for the
evaluator's episodes. Each of ``workers`` processes holds one env and runs one episode at a time; in
every round each running episode sends its observation, this process predicts the chunks of all of
them in one call (:meth:`agents.mdt.policy.MDTAgent.predict_action_chunks`), and each worker executes
its chunk open loop (``ActionChunk``: the frames inside a chunk are not rendered) while the others do
theirs. An episode that ends frees its worker for the next one.

The episodes and seeds are the unbatched path's: each episode's sampling noise comes from a generator
seeded with its episode seed, which is where the unbatched path's torch global generator stands after
:func:`~benchmarks.evaluate.runner.seed_globals`. What may differ is float rounding: a policy pass over
several observations need not round as a pass over one, so an episode can part from its unbatched twin
where a last bit decides (``tests/benchmarks/test_evaluate.py`` counts them).

Agents qualify when they have ``predict_action_chunks`` and no generator of their own (``seed=None``);
the driver falls back to the unbatched path otherwise, and for ``predicted`` language and recorders,
which read every step.
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from benchmarks.evaluate.runner import MAX_CHUNK, EpisodeTally, language_for, make_env, seed_globals
from benchmarks.evaluate.spec import EpisodeSpec, EvalSpec
from benchmarks.results import EpisodeRecord

__all__ = ["can_batch", "run_batched"]

_INFO_KEYS = ("is_success", "stages_reached", "instruction", "task_name", "num_stages", "stage", "premise_ok")


def can_batch(agent: Any, spec: EvalSpec, recorder: Any = None) -> bool:
    """Whether ``agent`` evaluates under ``spec`` on the batched path (module docstring)."""
    return (callable(getattr(agent, "predict_action_chunks", None)) and getattr(agent, "seed", None) is None
            and recorder is None and spec.language != "predicted")  # fmt: skip


def _brief(info: dict[str, Any]) -> dict[str, Any]:
    return {k: info[k] for k in _INFO_KEYS if k in info}


def _worker(conn, spec: EvalSpec, env_kwargs: dict[str, Any]) -> None:
    """A worker process: one env (rebuilt when the suite changes); commands ``start``, ``chunk`` and ``close``."""
    from mugil_envs.sim.gl import configure_headless_gl
    from mugil_envs.wrappers import ActionChunk

    configure_headless_gl()
    env = chunked = suite = None
    try:
        while True:
            command, arg = conn.recv()
            if command == "close":
                break
            try:
                if command == "start":
                    episode: EpisodeSpec = arg
                    if suite != episode.suite:
                        if env is not None:
                            env.close()
                        env, suite = make_env(spec, episode.suite, env_kwargs), episode.suite
                        chunked = ActionChunk(env, max_actions=MAX_CHUNK)
                    seed_globals(episode.seed)
                    obs, info = env.reset(seed=episode.seed,
                                          options={"task_id": episode.task_id, "init_state": episode.init_state})
                    conn.send(("ok", (obs, _brief(info))))
                else:
                    obs, _, terminated, truncated, info = chunked.step(arg)
                    flags = [{"is_success": i["is_success"], "stages_reached": i["stages_reached"]}
                             for i in info["chunk_infos"]]  # fmt: skip
                    conn.send(("ok", (obs, bool(terminated or truncated), flags, _brief(info))))
            except Exception as e:  # noqa: BLE001 - reported to the parent, which raises it with the episode
                conn.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
    finally:
        if env is not None:
            env.close()
        conn.close()


@dataclass
class _Slot:
    """A worker and the episode it runs."""

    conn: Any
    process: Any
    episode: EpisodeSpec | None = None
    tally: EpisodeTally | None = None
    obs: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    generator: Any = None
    started: float = 0.0

    def call(self, command: str, arg: Any) -> Any:
        self.conn.send((command, arg))
        return self.receive()

    def receive(self) -> Any:
        try:
            status, value = self.conn.recv()
        except EOFError as e:
            raise RuntimeError(
                f"the worker running {self.episode} died (a crash or out of memory); finished episodes are in the "
                "journal: rerun to resume"
            ) from e
        if status == "error":
            raise RuntimeError(f"{self.episode} failed: {value}")
        return value


def run_batched(todo: list[EpisodeSpec], spec: EvalSpec, env_kwargs: dict[str, Any], workers: int,
                mp_context: str = "forkserver") -> Iterator[EpisodeRecord]:  # fmt: skip
    """Run ``todo`` on ``workers`` env processes with one batched policy call per round; yield each record."""
    if not todo:
        return
    import torch

    torch.set_num_threads(1)
    agent = spec.agent()
    execute = getattr(agent, "execute_steps", None)
    ctx = mp.get_context(mp_context)
    slots: list[_Slot] = []
    for _ in range(min(workers, len(todo))):
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_worker, args=(child, spec, env_kwargs), daemon=True)
        process.start()
        child.close()
        slots.append(_Slot(parent, process))
    queue = deque(todo)

    def begin(slot: _Slot) -> None:
        slot.episode = queue.popleft()
        slot.started = time.perf_counter()
        slot.obs, slot.info = slot.call("start", slot.episode)
        slot.tally = EpisodeTally(slot.episode, slot.info)
        slot.generator = torch.Generator().manual_seed(slot.episode.seed)

    try:
        for slot in slots:
            begin(slot)
        active = list(slots)
        while active:
            languages = [language_for(spec.language, s.info) for s in active]
            chunks = agent.predict_action_chunks([s.obs for s in active], languages, [s.generator for s in active])
            for slot, chunk in zip(active, chunks, strict=True):
                slot.conn.send(("chunk", np.clip(np.asarray(chunk, np.float32)[:execute], -1.0, 1.0)))
            running = []
            for slot in active:
                slot.obs, done, flags, slot.info = slot.receive()
                slot.tally.add(flags)
                if not done:
                    running.append(slot)
                    continue
                yield slot.tally.record(slot.info, time.perf_counter() - slot.started)
                if queue:
                    begin(slot)
                    running.append(slot)
            active = running
    finally:
        for slot in slots:
            try:
                slot.conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
            slot.process.join(timeout=30)
            if slot.process.is_alive():
                slot.process.kill()
            slot.conn.close()
