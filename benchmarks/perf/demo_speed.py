"""Expert demonstrations per minute per core, at 128x128 with both cameras.

``python -m benchmarks.perf.demo_speed [--suite LIBERO-Object --task 0 --demos 5 --render-quality fast]``
generates demos of one task in a single process (one core) into a temporary directory and
prints demos/min/core for each render quality asked for, plus steps/s, with the same init states.

``--compare REF [--rounds 3] [--write]`` measures each render quality also with the code at git ``REF``,
every measurement in its own process, in interleaved rounds, and prints the medians with each one's
ratio to ``REF``'s; ``--write`` saves the table as ``results/demo_speed.md``.
"""

from __future__ import annotations

import argparse
import platform
import re
import statistics
import tempfile
import time

import h5py

import mugil_envs  # noqa: F401
from mugil_envs.constants import RENDER_QUALITIES
from mugil_envs.demos.generate import demo_path, generate_task
from mugil_envs.tasks.suites import get_task

_ROW = re.compile(r"^\| (\w+) \| (\d+) \| (\d+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|$")
"""A row of the table one measurement prints: quality, demos, failed attempts, seconds, steps/s, demos/min/core."""


def measure(task, demos: int, size: int, render_quality: str) -> dict[str, float]:
    """Wall time of generating ``demos`` demos of ``task`` from scratch in this process."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        result = generate_task(task, out, num_demos=demos, size=size, render_quality=render_quality)
        seconds = time.perf_counter() - start
        with h5py.File(demo_path(out, task), "r") as f:
            steps = int(f["data"].attrs["total"])
    return {"demos": result["written"], "failed": result["failed"], "seconds": seconds, "steps": steps}


def compare(args: argparse.Namespace) -> str:
    """Each render quality with this code and with the code at ``args.compare``, interleaved; the Markdown table."""
    from benchmarks.perf.revision import ROOT, run_module_in, worktree_at
    from mugil_envs.progress import progress_bar

    cli = ["--suite", args.suite, "--task", str(args.task), "--demos", str(args.demos), "--size", str(args.size)]
    runs: dict[tuple[str, str], list[tuple[float, ...]]] = {}
    with worktree_at(args.compare) as base:
        plan = [(code, q) for q in args.render_quality for code in ("base", "this")]
        with progress_bar(total=args.rounds * len(plan), desc="demo_speed", unit="run") as bar:
            for _ in range(args.rounds):
                for code, quality in plan:
                    out = run_module_in(
                        base if code == "base" else ROOT,
                        "benchmarks.perf.demo_speed",
                        [*cli, "--render-quality", quality],
                    )
                    rows = [m for m in map(_ROW.match, out.splitlines()) if m and m[1] == quality]
                    if not rows:
                        raise RuntimeError(f"demo_speed at {code} printed no {quality} row:\n{out[-1000:]}")
                    runs.setdefault((code, quality), []).append(tuple(float(x) for x in rows[0].groups()[1:]))
                    bar.update(1)
    lines = [
        "| render quality | code | demos/min/core (median; min-max) | x the old code | env steps/s | failed attempts |",
        "|---|---|---|---|---|---|",
    ]
    for quality in args.render_quality:
        reference = statistics.median(r[4] for r in runs[("base", quality)])
        for code in ("base", "this"):
            results = runs[(code, quality)]
            rates = [r[4] for r in results]
            lines.append(
                f"| `{quality}` | {args.compare if code == 'base' else 'this'} | {statistics.median(rates):.2f}; "
                f"{min(rates):.2f}-{max(rates):.2f} | {statistics.median(rates) / reference:.2f} | "
                f"{statistics.median(r[3] for r in results):.1f} | {sum(int(r[1]) for r in results)} |"
            )
    return "\n".join(
        [
            f"{args.suite} task {args.task}: {args.demos} demos per measurement from sampled scenes (a hard reset "
            f"each), {args.size}x{args.size} agentview + wrist camera, one process each, {args.rounds} interleaved "
            "rounds.",
            "",
            *lines,
        ]
    )


def main(argv: list[str] | None = None) -> None:
    """Print a demos/min/core table (with ``--compare``: against older code)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.perf.demo_speed")
    parser.add_argument("--suite", default="LIBERO-Object")
    parser.add_argument("--task", type=int, default=0)
    parser.add_argument("--demos", type=int, default=5)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--render-quality", nargs="+", default=list(RENDER_QUALITIES), choices=RENDER_QUALITIES)
    parser.add_argument("--compare", default=None, metavar="REF", help="git ref of the code to measure against")
    parser.add_argument("--rounds", type=int, default=3, help="with --compare: interleaved rounds")
    parser.add_argument("--write", action="store_true", help="with --compare: save results/demo_speed.md")
    parser.add_argument("--note", default="", help="with --write: a sentence on the conditions (e.g. the load)")
    args = parser.parse_args(argv)
    if args.compare:
        from benchmarks.perf.report import emit

        emit("demo_speed", "Expert demonstration generation speed", compare(args), args.write, args.note)
        return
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
