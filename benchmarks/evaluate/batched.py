"""Batched inference: envs in worker processes, the policy in this process, one call over a group's due episodes.

LeRobot's ``lerobot-eval`` batches one policy call over a vector of envs; this is the same for the
evaluator's episodes, pipelined. Each of ``workers`` processes holds one env and runs one episode at a
time. The workers form two fixed groups (even and odd slots) that take turns: while one group executes
its chunks open loop (``ActionChunk``: the frames inside a chunk are not rendered), this process
predicts the next chunks of the other group's episodes in one call
(:meth:`agents.mdt.policy.MDTAgent.predict_action_chunks`). So inference overlaps physics instead of
stopping every env while it runs, and which episodes share a call is fixed by the slots, not by timing:
a rerun batches the same way. An episode that ends frees its worker for the next one: one of its own
task's while any remain (:class:`~benchmarks.evaluate.queue.TaskAffineQueue`), so that it keeps the
scene it has built.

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
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from benchmarks.evaluate.queue import TaskAffineQueue
from benchmarks.evaluate.runner import MAX_CHUNK, EpisodeTally, language_for, make_env, seed_globals
from benchmarks.evaluate.spec import EpisodeSpec, EvalSpec
from benchmarks.results import EpisodeRecord

__all__ = ["can_batch", "run_batched"]

_INFO_KEYS = (
    "is_success",
    "stages_reached",
    "instruction",
    "task_name",
    "num_stages",
    "stage",
    "premise_ok",
    "sim_stable",
)


def can_batch(agent: Any, spec: EvalSpec, recorder: Any = None) -> bool:
    """Whether ``agent`` evaluates under ``spec`` on the batched path (module docstring)."""
    return (
        callable(getattr(agent, "predict_action_chunks", None))
        and getattr(agent, "seed", None) is None
        and recorder is None
        and spec.language != "predicted"
    )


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
                    obs, info = env.reset(
                        seed=episode.seed, options={"task_id": episode.task_id, "init_state": episode.init_state}
                    )
                    conn.send(("ok", (obs, _brief(info))))
                else:
                    obs, _, terminated, truncated, info = chunked.step(arg)
                    flags = [
                        {"is_success": i["is_success"], "stages_reached": i["stages_reached"]}
                        for i in info["chunk_infos"]
                    ]
                    conn.send(("ok", (obs, bool(terminated or truncated), flags, _brief(info))))
            except Exception as e:  # noqa: BLE001 - reported to the parent, which raises it with the episode
                conn.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
    finally:
        if env is not None:
            env.close()
        conn.close()


@dataclass
class _Slot:
    """A worker, the episode it runs and the reply it owes (``"start"``, ``"chunk"`` or ``None``)."""

    conn: Any
    process: Any
    episode: EpisodeSpec | None = None
    tally: EpisodeTally | None = None
    obs: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    generator: Any = None
    started: float = 0.0
    pending: str | None = None
    finished: bool = False

    def send(self, command: str, arg: Any) -> None:
        self.conn.send((command, arg))
        self.pending = command

    def receive(self) -> Any:
        try:
            status, value = self.conn.recv()
        except EOFError as e:
            raise RuntimeError(
                f"the worker running {self.episode} died (a crash or out of memory); finished episodes are in the "
                "journal: rerun to resume"
            ) from e
        self.pending = None
        if status == "error":
            raise RuntimeError(f"{self.episode} failed: {value}")
        return value


def run_batched(
    todo: list[EpisodeSpec],
    spec: EvalSpec,
    env_kwargs: dict[str, Any],
    workers: int,
    mp_context: str = "forkserver",
    agent: Any = None,
) -> Iterator[EpisodeRecord]:
    """Run ``todo`` on ``workers`` env processes, one batched policy call per group and turn; yield each record.

    ``agent``: the spec's agent, already built here (default: built from ``spec.agent``).
    """
    if not todo:
        return
    import torch

    torch.set_num_threads(1)
    agent = spec.agent() if agent is None else agent
    execute = getattr(agent, "execute_steps", None)
    ctx = mp.get_context(mp_context)
    slots: list[_Slot] = []
    for _ in range(min(workers, len(todo))):
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_worker, args=(child, spec, env_kwargs), daemon=True)
        process.start()
        child.close()
        slots.append(_Slot(parent, process))
    queue = TaskAffineQueue(todo)
    groups = [slots[0::2], slots[1::2]] if len(slots) > 1 else [slots]

    def start(slot: _Slot) -> None:
        """Send the slot its next episode (one of its task's while any remain), or mark it finished."""
        episode = queue.take(slot.episode)
        if episode is None:
            slot.finished = True
            return
        slot.episode, slot.started = episode, time.perf_counter()
        slot.send("start", episode)

    def collect(slot: _Slot) -> EpisodeRecord | None:
        """Take the slot's reply; the record of the episode it finished (the next one then started), if any."""
        if slot.pending == "start":
            slot.obs, slot.info = slot.receive()
            slot.tally = EpisodeTally(slot.episode, slot.info, batched=True)
            slot.generator = torch.Generator().manual_seed(slot.episode.seed)
            return None
        slot.obs, done, flags, slot.info = slot.receive()
        slot.tally.add(flags)
        if not done:
            return None
        record = slot.tally.record(slot.info, time.perf_counter() - slot.started)
        start(slot)
        return record

    try:
        for slot in slots:
            start(slot)
        turn = 0
        while not all(slot.finished for slot in slots):
            group = groups[turn % len(groups)]
            turn += 1
            for slot in group:  # the replies to this group's last chunks (the other group steps meanwhile)
                while slot.pending is not None:
                    record = collect(slot)
                    if record is not None:
                        yield record
            ready = [slot for slot in group if not slot.finished]
            if not ready:
                continue
            languages = [language_for(spec.language, s.info) for s in ready]
            chunks = agent.predict_action_chunks([s.obs for s in ready], languages, [s.generator for s in ready])
            for slot, chunk in zip(ready, chunks, strict=True):
                slot.send("chunk", np.clip(np.asarray(chunk, np.float32)[:execute], -1.0, 1.0))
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
