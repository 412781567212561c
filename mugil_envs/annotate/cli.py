"""``python -m mugil_envs.annotate``: annotate a dataset folder, import a review, or score.

* ``python -m mugil_envs.annotate --in DIR --out DIR [--generator template|openai] [--url URL --model NAME]
  [--review-dir DIR] [--stage-classes 4] [threshold flags]``: annotate every demo file (resumable), or
  a LeRobotDataset into an annotated copy;
* ``python -m mugil_envs.annotate --accept FILE [--out DIR]``: import an edited review file;
* ``python -m mugil_envs.annotate score --in DIR [--tolerance 3]``: per-suite boundary F1 and
  step agreement against the expert's ground truth.
"""

from __future__ import annotations

import argparse

from mugil_envs.annotate.factory import GENERATORS, make_generator
from mugil_envs.annotate.keyframes import DEFAULT_PARAMS, GRIPPER_SOURCES, KeyframeParams
from mugil_envs.errors import add_debug_option

__all__ = ["main"]


def _annotate_parser() -> argparse.ArgumentParser:
    d = DEFAULT_PARAMS
    p = argparse.ArgumentParser(
        prog="python -m mugil_envs.annotate",
        description="Annotate demo files with fine instructions; --accept FILE imports a review; "
        "'score --in DIR' measures the annotation against the expert's ground truth.",
    )
    p.add_argument(
        "--in",
        dest="in_dir",
        help="folder of LIBERO-layout demo files (official or ours), or a "
        "LeRobotDataset v3 with joint positions (this project's export)",
    )
    p.add_argument(
        "--out",
        dest="out_dir",
        help="folder for the annotated copies (same relative paths), or the annotated LeRobotDataset",
    )
    p.add_argument("--generator", default="template", choices=GENERATORS)
    p.add_argument("--url", help="OpenAI-compatible API base for --generator openai, e.g. https://api.openai.com/v1")
    p.add_argument("--model", help="chat model for --generator openai, e.g. gpt-4o")
    p.add_argument("--review-dir", help="write one review file per task (JSON, thumbnails, rerun recordings)")
    p.add_argument("--accept", metavar="FILE", help="import an edited review file into its annotated copy")
    p.add_argument("--stage-classes", type=int, default=4, help="S, classes of the subtask-aware loss (paper: 4)")
    p.add_argument("--stopping-delta", type=float, default=d.stopping_delta, help="rad/s (ARM/PerAct 0.1, HDP 0.01)")
    p.add_argument("--refractory", type=int, default=d.refractory, help="frames between stop keyframes (ARM: 4)")
    p.add_argument("--gripper-source", default=d.gripper_source, choices=GRIPPER_SOURCES)
    p.add_argument("--vertical-speed", type=float, default=d.vertical_speed, help="m/s below which motion is level")
    p.add_argument("--no-departures", action="store_true", help="ARM keyframes without stop departures")
    p.add_argument("--no-vertical-changes", action="store_true", help="ARM keyframes without vertical changes")
    p.add_argument("--no-progress", action="store_true")
    return p


def _score(argv: list[str]) -> None:
    from mugil_envs.annotate.score import format_table, score_dir

    p = argparse.ArgumentParser(prog="python -m mugil_envs.annotate score", description="annotation quality")
    p.add_argument("--in", dest="in_dir", required=True, help="folder of annotated generated demo files")
    p.add_argument("--tolerance", type=int, default=3, help="boundary match window in steps")
    args = p.parse_args(argv)
    if args.tolerance < 0:
        p.error(f"--tolerance must be >= 0, got {args.tolerance}")
    print(format_table(score_dir(args.in_dir, args.tolerance), args.tolerance))


def main(argv: list[str] | None = None) -> None:
    """CLI entry point."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["score"]:
        return _score(argv[1:])
    parser = _annotate_parser()
    add_debug_option(parser)
    args = parser.parse_args(argv)
    if args.accept:
        from mugil_envs.annotate.pipeline import accept_review

        print(f"accepted {args.accept} into {accept_review(args.accept, args.out_dir)}")
        return None
    if not args.in_dir or not args.out_dir:
        parser.error("--in and --out are required (or --accept FILE)")
    if args.stage_classes < 1:
        parser.error(f"--stage-classes must be >= 1, got {args.stage_classes}")
    try:
        params = KeyframeParams(
            stopping_delta=args.stopping_delta,
            refractory=args.refractory,
            gripper_source=args.gripper_source,
            vertical_speed=args.vertical_speed,
            departures=not args.no_departures,
            vertical_changes=not args.no_vertical_changes,
        )
        generator = make_generator(args.generator, url=args.url, model=args.model)
    except ValueError as error:
        parser.error(str(error))
    from mugil_envs.demos.lerobot import is_lerobot_dataset

    if is_lerobot_dataset(args.in_dir):
        from mugil_envs.annotate.lerobot import annotate_lerobot

        if args.review_dir:
            parser.error("--review-dir works on demo files: annotate the HDF5 files, review, then export")
        rows = annotate_lerobot(args.in_dir, args.out_dir, generator, params, args.stage_classes, not args.no_progress)
    else:
        from mugil_envs.annotate.pipeline import annotate_dir

        rows = annotate_dir(
            args.in_dir, args.out_dir, generator, params, args.stage_classes, args.review_dir, not args.no_progress
        )
    print("| file | status | demos | segments per demo |\n|---|---|---|---|")
    for row in rows:
        segments = " ".join(map(str, row.get("segments", []))) or "-"
        print(f"| {row['file']} | {row['status']} | {row.get('demos', '-')} | {segments} |")
    return None
