"""How evaluation throughput grows with workers: episodes per hour at 1 and 2 processes, and on a local Ray.

``python -m benchmarks.perf.eval_scaling [--agent scripted] [--checkpoint PATH] [--suite LIBERO-Object]
[--tasks 0 1] [--rollouts 4] [--ray] [--write]`` evaluates the same episodes (the runner's protocol,
``fast`` rendering, the agent's own observation mode) once per configuration, each into a fresh
results folder, and prints the wall time, episodes per hour and the speed-up over one worker in
the same run. The wall time includes starting the workers (what a user waits for); in-process
(``workers=0``) is the baseline without any worker start-up.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from typing import Any

from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
from benchmarks.perf.report import emit
from benchmarks.tables import markdown_table

__all__ = ["main", "measure"]


def measure(spec: EvalSpec, configs: list[tuple[str, int, str | None]]) -> list[dict[str, Any]]:
    """One row per ``(label, workers, ray_address)``: wall seconds and episodes per hour."""
    rows = []
    episodes = len(spec.episodes())
    for label, workers, ray in configs:
        with tempfile.TemporaryDirectory() as results:
            start = time.perf_counter()
            evaluate(spec, results, workers=workers, ray_address=ray)
            wall = time.perf_counter() - start
        rows.append({"label": label, "workers": workers, "wall_s": wall, "per_hour": 3600 * episodes / wall})
    return rows


def table(rows: list[dict[str, Any]], episodes: int) -> str:
    """The Markdown table, speed-ups against the one-worker row."""
    one = next((r for r in rows if r["workers"] == 1 and r["label"].startswith("processes")), rows[0])
    body = [
        [r["label"], f"{r['wall_s']:.0f}", f"{r['per_hour']:.0f}", f"{r['per_hour'] / one['per_hour']:.2f}x"]
        for r in rows
    ]
    return (
        f"{episodes} episodes per configuration, wall time including worker start-up.\n\n"
        + markdown_table(["configuration", "wall s", "episodes / hour", "vs 1 worker"], body)
        + "\n"
    )


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.perf.eval_scaling", description=__doc__.splitlines()[0])
    p.add_argument("--agent", default="scripted", help="scripted | random | mdt | mugil (with --checkpoint)")
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--suite", default="LIBERO-Object")
    p.add_argument("--tasks", type=int, nargs="+", default=[0, 1])
    p.add_argument("--rollouts", type=int, default=4, help="episodes per task")
    p.add_argument("--ray", action="store_true", help="also a local Ray with 2 actors (needs the [ray] extra)")
    p.add_argument("--write", action="store_true", help="save as benchmarks/perf/results/eval_scaling.md")
    p.add_argument("--note", default="", help="a sentence for the table's header")
    args = p.parse_args(argv)
    kwargs: dict[str, Any] = {"spec": args.agent}
    if args.checkpoint:
        if not os.path.isfile(args.checkpoint):
            p.error(f"no checkpoint file at {args.checkpoint}")
        kwargs["checkpoint"] = args.checkpoint
    env_kwargs: dict[str, Any] = {"render_quality": "fast"}
    if args.agent in ("scripted", "random"):
        env_kwargs["obs_mode"] = "state"
    spec = EvalSpec(
        agent=AgentFactory("agents.registry:make_agent", kwargs, label=args.agent),
        suites=(args.suite,),
        task_ids=tuple(args.tasks),
        rollouts=args.rollouts,
        env_kwargs=env_kwargs,
        preset="scaling",
    )
    configs: list[tuple[str, int, str | None]] = [
        ("in process (workers=0)", 0, None),
        ("processes, 1 worker", 1, None),
        ("processes, 2 workers", 2, None),
    ]
    if args.ray:
        configs.append(("Ray local, 2 actors", 2, "local"))
    body = table(measure(spec, configs), len(spec.episodes()))
    body = f"Agent {args.agent} on {args.suite} tasks {args.tasks}, {args.rollouts} rollouts each.\n\n" + body
    emit("eval_scaling", "Evaluation throughput against workers", body, args.write, args.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
