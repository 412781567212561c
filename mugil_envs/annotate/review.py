"""Human verification (paper Fig. 2 step 3): one editable JSON review file per task.

``python -m mugil_envs.annotate ... --review-dir R`` writes, per annotated task file,
``R/<suite folder>/<task>.review.json`` and beside it ``<task>/demo_i/kf_<j>_<step>.png``
(upright agentview thumbnails at the keyframes) and ``<task>/demo_i.rrd`` (a rerun recording:
frames, end-effector path, the keyframes and instructions on the ``step`` timeline). A person
edits ``keyframes`` and ``instructions`` per demo (``vocabulary`` lists the task's stage
instructions) and imports the result with ``--accept FILE``; thumbnails are for viewing only.

Format (``format = "mugil-annotation-review"``, ``version = 1``)::

    {"format", "version", "suite", "task_index", "task", "coarse", "source", "output",
     "relative_path", "num_stage_classes", "vocabulary": [str],
     "demos": [{"demo": "demo_0", "num_steps": T, "keyframes": [int], "instructions": [str],
                "thumbnails": [path relative to the review file], "recording": path}]}
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mugil_envs.annotate.assign import check_keyframes
from mugil_envs.files import write_json_atomic

__all__ = ["REVIEW_FORMAT", "DemoReview", "Review", "ReviewError", "read_review", "review_path", "write_review"]

REVIEW_FORMAT = "mugil-annotation-review"
REVIEW_VERSION = 1


class ReviewError(ValueError):
    """A review file that does not follow the format, or does not fit its demo file."""


@dataclass
class DemoReview:
    """One demo's editable annotation."""

    demo: str
    num_steps: int
    keyframes: list[int]
    instructions: list[str]
    thumbnails: list[str] = field(default_factory=list)
    recording: str | None = None


@dataclass
class Review:
    """One task file's review."""

    suite: str
    task_index: int
    task: str
    coarse: str
    source: str
    output: str
    relative_path: str
    num_stage_classes: int
    vocabulary: list[str]
    demos: list[DemoReview]


def review_path(review_dir: str | os.PathLike, relative_path: str | os.PathLike) -> Path:
    """``REVIEW_DIR/<suite folder>/<task>.review.json`` for an annotated file at ``relative_path``."""
    rel = Path(relative_path)
    return Path(review_dir) / rel.parent / (rel.name.removesuffix("_demo.hdf5").removesuffix(".hdf5") + ".review.json")


def write_review(path: str | os.PathLike, review: Review) -> None:
    """Write ``review`` atomically as indented JSON."""
    write_json_atomic(path, {"format": REVIEW_FORMAT, "version": REVIEW_VERSION, **asdict(review)})


def read_review(path: str | os.PathLike) -> Review:
    """Read and validate an (edited) review file; :class:`ReviewError` names the demo and field."""
    path = Path(path)
    try:
        body = json.loads(path.read_text())
    except FileNotFoundError as error:
        raise ReviewError(f"{path}: no such review file") from error
    except json.JSONDecodeError as error:
        raise ReviewError(f"{path}: not valid JSON ({error})") from error
    if not isinstance(body, dict) or body.get("format") != REVIEW_FORMAT or body.get("version") != REVIEW_VERSION:
        raise ReviewError(f"{path}: expected format {REVIEW_FORMAT!r} version {REVIEW_VERSION}")
    fields = [f for f in Review.__dataclass_fields__ if f != "demos"]
    missing = [f for f in [*fields, "demos"] if f not in body]
    if missing:
        raise ReviewError(f"{path}: missing the fields {missing}")
    demos = []
    for entry in body["demos"]:
        name = entry.get("demo", "?") if isinstance(entry, dict) else "?"
        try:
            demo = DemoReview(**entry)
            check_keyframes(demo.keyframes, int(demo.num_steps))
        except (TypeError, ValueError) as error:
            raise ReviewError(f"{path}: {name}: {error}") from error
        if len(demo.instructions) != len(demo.keyframes):
            raise ReviewError(
                f"{path}: {name}: expected one instruction per keyframe ({len(demo.keyframes)}), "
                f"got {len(demo.instructions)}"
            )
        if not all(isinstance(s, str) and s.strip() for s in demo.instructions):
            raise ReviewError(f"{path}: {name}: instructions must be non-empty strings, got {demo.instructions}")
        demos.append(demo)
    return Review(**{f: body[f] for f in fields}, demos=demos)
