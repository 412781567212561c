"""The command line: ``python -m mugil_envs.demos generate ...`` and ``python -m mugil_envs.demos export ...``.

* ``generate``: scripted-expert demos in LIBERO's HDF5 layout (:mod:`mugil_envs.demos.generate`);
* ``export --format lerobot``: demo files as a LeRobotDataset v3.0 (:mod:`mugil_envs.demos.lerobot`).
"""

from __future__ import annotations

import argparse

from mugil_envs.demos.generate import DEFAULT_CAMERAS, generate_tasks, parse_cameras
from mugil_envs.demos.io import DemoFileError
from mugil_envs.errors import add_debug_option
from mugil_envs.tasks.suites import resolve_suites, select_tasks

__all__ = ["main"]


def main(argv: list[str] | None = None) -> None:
    """``generate`` and ``export``."""
    parser = argparse.ArgumentParser(prog="python -m mugil_envs.demos")
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="scripted-expert demos in LIBERO's HDF5 layout (resumable)")
    gen.add_argument("--suite", default="LIBERO-Object", help="a suite, or 'all' for the four evaluation suites")
    gen.add_argument("--tasks", type=int, nargs="*", help="task ids (default: all of the suite)")
    gen.add_argument("--demos-per-task", type=int, default=20)
    gen.add_argument("--out", required=True)
    gen.add_argument("--workers", type=int, default=1, help="processes (0: in this one; default 1)")
    gen.add_argument("--size", type=int, default=128)
    gen.add_argument("--render-quality", default="fast", choices=("full", "fast"))
    gen.add_argument(
        "--cameras",
        default=",".join(DEFAULT_CAMERAS),
        help="comma list of cameras to record, or 'none' for state-only demos",
    )
    exp = sub.add_parser("export", help="demo files (ours, or annotated official ones) as another dataset format")
    exp.add_argument("--format", required=True, choices=("lerobot",), help="lerobot: a LeRobotDataset v3.0")
    exp.add_argument("--in", dest="src", required=True, help="a folder of *_demo.hdf5 files (annotated or not)")
    exp.add_argument("--out", required=True, help="the dataset folder to create")
    exp.add_argument("--repo-id", default="mugil/libero", help="the dataset's name in meta/mugil.json")
    add_debug_option(parser)
    args = parser.parse_args(argv)
    if args.command == "export":
        from mugil_envs.demos.lerobot_export import write_lerobot

        try:
            out = write_lerobot(args.src, args.out, repo_id=args.repo_id)
        except (FileNotFoundError, FileExistsError, DemoFileError) as error:
            parser.error(str(error))
        import json

        info = json.loads((out / "meta" / "info.json").read_text())
        print(
            f"wrote a LeRobotDataset v3.0 to {out.resolve()}: {info['total_episodes']} episodes, "
            f"{info['total_frames']} frames, {info['total_tasks']} tasks"
        )
        return
    if args.demos_per_task <= 0 or args.workers < 0 or args.size <= 0:
        parser.error(
            f"--demos-per-task and --size must be positive and --workers >= 0, got "
            f"{args.demos_per_task}, {args.size} and {args.workers}"
        )
    try:
        cameras = parse_cameras(args.cameras)
    except ValueError as error:
        parser.error(str(error))
    tasks = select_tasks(resolve_suites(args.suite), args.tasks)
    results = generate_tasks(
        tasks, args.out, args.demos_per_task, args.size, args.render_quality, args.workers, cameras
    )
    print("| suite | task | demos | failed attempts | file |\n|---|---|---|---|---|")
    for suite, index, r in results:
        if "error" in r:
            print(f"| {suite} | {index} | - | - | {r['error']} |")
        else:
            print(f"| {suite} | {index} | {r['written']} | {r['failed']} | {r['path']} |")
    if any("error" in r for *_, r in results):
        raise SystemExit(1)
