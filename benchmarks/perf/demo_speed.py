"""Expert demonstrations per minute per core, at 128x128 with both cameras.

``python -m benchmarks.perf.demo_speed [--suite LIBERO-Object --task 0 --demos 5 --render-quality fast]``
generates demos of one task in a single process (one core) into a temporary directory and
prints demos/min/core for each render quality asked for, plus steps/s, with the same init states.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time

import h5py

import mugil_envs  # noqa: F401
from mugil_envs.constants import RENDER_QUALITIES
from mugil_envs.demos.generate import demo_path, generate_task
from mugil_envs.tasks.suites import get_task


def measure(task, demos: int, size: int, render_quality: str) -> dict[str, float]:
    """Wall time of generating ``demos`` demos of ``task`` from scratch in this process."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        result = generate_task(task, out, num_demos=demos, size=size, render_quality=render_quality)
        seconds = time.perf_counter() - start
        with h5py.File(demo_path(out, task), "r") as f:
            steps = int(f["data"].attrs["total"])
    return {"demos": result["written"], "failed": result["failed"], "seconds": seconds, "steps": steps}


def main(argv: list[str] | None = None) -> None:
    """Print a demos/min/core table."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.perf.demo_speed")
    parser.add_argument("--suite", default="LIBERO-Object")
    parser.add_argument("--task", type=int, default=0)
    parser.add_argument("--demos", type=int, default=5)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--render-quality", nargs="+", default=list(RENDER_QUALITIES), choices=RENDER_QUALITIES)
    args = parser.parse_args(argv)
    task = get_task(args.suite, args.task)
    print(f"{args.suite} task {args.task}, {args.size}x{args.size} agentview + wrist, one process, {platform.node()}")
    print(
        "| render quality | demos | failed attempts | seconds | steps/s | demos/min/core |\n|---|---|---|---|---|---|"
    )
    for quality in args.render_quality:
        r = measure(task, args.demos, args.size, quality)
        rate = r["demos"] / (r["seconds"] / 60)
        print(
            f"| {quality} | {r['demos']} | {r['failed']} | {r['seconds']:.1f} | {r['steps'] / r['seconds']:.1f} "
            f"| {rate:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
