"""Serving throughput over openpi's policy-server protocol: requests/s and ms per chunk, in process vs over loopback.

``python -m benchmarks.perf.serve_speed [--checkpoint PATH ...] [--requests 50] [--write]`` measures,
with the real ``openpi_client.WebsocketClientPolicy`` talking to :mod:`agents.serve` on 127.0.0.1:

* ``protocol only``: a policy answering a fixed 10-step chunk, so the time is openpi's wire format
  alone (msgpack-numpy packing of two 224 px frames, the state and the prompt, the websocket round
  trip, unpacking the reply);
* per checkpoint, the agent's ``predict_action_chunk`` in this process (the baseline: what the
  evaluator does without a server), then the same agent behind the server, and their ratio.

Every observation is a real one: the checkpoint's env is reset on LIBERO-Object task 0 and the frame
is mapped to openpi's LIBERO observation by :class:`agents.remote.OpenpiAgent` (as the runner does).
Inference uses one torch thread, as each evaluation worker does.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from agents.remote import CONNECT_DEPRECATION, OpenpiAgent
from agents.serve import serve
from benchmarks.perf.report import emit

__all__ = ["FixedPolicy", "first_observation", "main", "measure", "openpi_observation", "table"]


class FixedPolicy:
    """An openpi-style policy answering the same 10-step chunk: the protocol's cost without a model."""

    def __init__(self, horizon: int = 10):
        self.reply = {"actions": np.zeros((horizon, 7), np.float32)}

    def infer(self, obs: dict) -> dict:
        """The fixed chunk."""
        return self.reply


def first_observation(env_kwargs: dict[str, Any]) -> dict[str, np.ndarray]:
    """The first observation of LIBERO-Object task 0, init state 0, in the env ``env_kwargs`` builds."""
    import gymnasium as gym

    import mugil_envs  # noqa: F401 - registers the envs

    env = gym.make("MuGIL/LIBERO-Object", task_id=0, **{"render_quality": "fast", **env_kwargs})
    try:
        return env.reset(seed=0, options={"task_id": 0, "init_state": 0})[0]
    finally:
        env.close()


def openpi_observation() -> dict[str, Any]:
    """That observation as openpi's LIBERO client sends it (two 224 px frames, state, prompt), plus our state keys."""
    from mugil_envs.tasks.suites import get_task

    client = OpenpiAgent(privileged=True)
    return client.observation(first_observation(client.env_kwargs), get_task("LIBERO-Object", 0).language)


def _interleaved(calls, requests: int, warmup: int) -> tuple[list[float], ...]:
    """Time ``calls`` alternately, request by request, so that a load change on the machine hits all of them."""
    for _ in range(warmup):
        for call in calls:
            call()
    times: tuple[list[float], ...] = tuple([] for _ in calls)
    for _ in range(requests):
        for call, out in zip(calls, times, strict=True):
            start = time.perf_counter()
            call()
            out.append(time.perf_counter() - start)
    return times


def _client(port: int):
    from openpi_client.websocket_client_policy import WebsocketClientPolicy

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", CONNECT_DEPRECATION, DeprecationWarning)
        return WebsocketClientPolicy("127.0.0.1", port)


def measure(checkpoints: list[str], requests: int = 50, warmup: int = 3) -> list[dict[str, Any]]:
    """One row per measured path: ``label``, ``ms`` (median per request), ``per_s``, ``baseline_ms``."""
    import torch

    from agents.checkpoint import load_agent

    torch.set_num_threads(1)
    rows: list[dict[str, Any]] = []
    element = openpi_observation()
    with serve(FixedPolicy(), port=0) as server:
        client = _client(server.port)
        (times,) = _interleaved((lambda: client.infer(element),), requests, warmup)
    rows.append(
        {
            "label": "protocol only (fixed 10-step chunk)",
            "ms": 1e3 * statistics.median(times),
            "per_s": 1 / statistics.mean(times),
            "baseline_ms": None,
        }
    )
    for path in checkpoints:
        agent = load_agent(path, seed=0)
        ours, prompt = first_observation(agent.env_kwargs), element["prompt"]
        with serve(load_agent(path, seed=0), port=0) as server:
            client = _client(server.port)
            calls = (lambda a=agent, o=ours, p=prompt: a.predict_action_chunk(o, p), lambda c=client: c.infer(element))
            local, served = _interleaved(calls, requests, warmup)
        name = f"{agent.name} ({Path(path).parent.name}, {agent.env_kwargs.get('obs_mode', 'rgb')})"
        rows.append(
            {
                "label": f"{name}, in process",
                "ms": 1e3 * statistics.median(local),
                "per_s": 1 / statistics.mean(local),
                "baseline_ms": None,
            }
        )
        rows.append(
            {
                "label": f"{name}, served",
                "ms": 1e3 * statistics.median(served),
                "per_s": 1 / statistics.mean(served),
                "baseline_ms": 1e3 * statistics.median(local),
            }
        )
    return rows


def table(rows: list[dict[str, Any]], requests: int) -> str:
    """The Markdown table."""
    lines = [
        f"{requests} requests per row after 3 warm-up requests; median ms per request, requests/s from the mean; "
        "one torch thread; client and server in one process on 127.0.0.1; a checkpoint's two rows are timed "
        "alternately, request by request.",
        "",
        "| path | ms / chunk | chunks / s | served / in process |",
        "|---|---|---|---|",
    ]
    for row in rows:
        ratio = (
            f"{row['ms'] / row['baseline_ms']:.2f}x ({row['ms'] - row['baseline_ms']:+.1f} ms)"
            if row["baseline_ms"]
            else "-"
        )
        lines.append(f"| {row['label']} | {row['ms']:.1f} | {row['per_s']:.1f} | {ratio} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.perf.serve_speed", description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", action="append", default=[], help="an MDT or MuGIL checkpoint (repeatable)")
    p.add_argument("--requests", type=int, default=50)
    p.add_argument("--write", action="store_true", help="save the table as benchmarks/perf/results/serve_speed.md")
    p.add_argument("--note", default="", help="a sentence for the table's header (e.g. what else ran)")
    args = p.parse_args(argv)
    if args.requests < 1:
        p.error(f"--requests must be >= 1, got {args.requests}")
    missing = [c for c in args.checkpoint if not Path(c).is_file()]
    if missing:
        p.error(f"no checkpoint file at {', '.join(missing)}")
    body = table(measure(args.checkpoint, args.requests), args.requests)
    emit("serve_speed", "Serving over openpi's protocol", body, args.write, args.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
