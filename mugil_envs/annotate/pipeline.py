"""The annotation pipeline over demo files: keyframes -> instructions -> labels in a copy of the file.

:func:`annotate_dir` walks ``IN`` for ``*.hdf5`` demo files (skipping generation scratch under
``.parts``), and writes each one's annotated copy to the same relative path under ``OUT``
(a temporary file in the target folder, then ``os.replace``). Files already annotated in
``OUT`` are skipped, so an interrupted run resumes. The source is never opened for writing.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from mugil_envs.annotate.assign import check_keyframes, merge_segments, segment_index, stage_labels
from mugil_envs.annotate.generator import InstructionGenerator, SegmentRequest
from mugil_envs.annotate.images import upright, write_png
from mugil_envs.annotate.keyframes import DEFAULT_PARAMS, KeyframeParams, Kinematics, detect_keyframes
from mugil_envs.annotate.review import DemoReview, Review, ReviewError, read_review, review_path, write_review
from mugil_envs.demos import DemoFileError, find_demo_files, load
from mugil_envs.demos.schema import LABEL_GROUP
from mugil_envs.files import atomic_write
from mugil_envs.tasks.stages import plan_for
from mugil_envs.tasks.suites import TaskSpec

__all__ = [
    "ANNOTATION_ATTR",
    "ANNOTATION_VERSION",
    "Annotation",
    "accept_review",
    "annotate_demo",
    "annotate_dir",
    "annotate_file",
    "annotation_config",
    "is_annotated",
    "write_labels",
    "write_task_review",
]

ANNOTATION_VERSION = 1
ANNOTATION_ATTR = "mugil_annotation"
"""``data`` attr of an annotated file: JSON ``{generator, thresholds, S, source, version}``."""


@dataclass(frozen=True)
class Annotation:
    """One demo's segments.

    Attributes:
        keyframes: (K,) segment ends, the last T-1.
        instructions: K semantic fine instructions.
        generator: ``"template"``, ``"openai"`` or ``"reviewed"``.
    """

    keyframes: np.ndarray
    instructions: list[str]
    generator: str


def annotate_demo(
    demo: h5py.Group,
    task: TaskSpec,
    generator: InstructionGenerator,
    params: KeyframeParams = DEFAULT_PARAMS,
    image_flip: str | None = None,
) -> Annotation:
    """Keyframe candidates, one instruction per candidate segment, equal neighbours merged."""
    kinematics = Kinematics.from_demo(demo, params)
    candidates = detect_keyframes(kinematics, params)
    frames = upright(demo["obs/agentview_rgb"][candidates], image_flip) if generator.uses_frames else None
    request = SegmentRequest(task, candidates, kinematics, params, frames)
    keyframes, instructions = merge_segments(candidates, generator.generate(request))
    return Annotation(keyframes, instructions, generator.name)


def write_labels(demo: h5py.Group, annotation: Annotation, num_classes: int) -> None:
    """Write ``keyframes``, ``segment``, ``stage_label`` and their attrs into ``demo/mugil`` (created if absent).

    Datasets of the group other than these three (ours: ``stage``, ``tracker_stage``,
    ``primitive``) are left as they are.
    """
    t = int(demo.attrs["num_samples"])
    keyframes = check_keyframes(annotation.keyframes, t)
    if len(annotation.instructions) != len(keyframes):
        raise ValueError(
            f"expected one instruction per keyframe ({len(keyframes)}), got {len(annotation.instructions)}"
        )
    segment = segment_index(keyframes, t)
    group = demo.require_group(LABEL_GROUP)
    arrays = {
        "keyframes": keyframes,
        "segment": segment,
        "stage_label": stage_labels(segment, len(keyframes), num_classes),
    }
    for name, data in arrays.items():
        if name in group:
            del group[name]
        group.create_dataset(name, data=data)
    group.attrs["fine_instructions"] = json.dumps(list(annotation.instructions))
    group.attrs["num_stage_classes"] = int(num_classes)
    group.attrs["annotation_generator"] = annotation.generator
    group.attrs["annotation_version"] = ANNOTATION_VERSION


def _demo_keys(data: h5py.Group) -> list[str]:
    return sorted((k for k in data if k.startswith("demo_")), key=lambda k: int(k.split("_")[1]))


@contextmanager
def _atomic_copy(src: Path, dst: Path) -> Iterator[h5py.File]:
    """Yield a writable copy of ``src`` that replaces ``dst`` atomically on success."""
    with atomic_write(dst) as tmp:
        shutil.copyfile(src, tmp)
        with h5py.File(tmp, "r+") as f:
            yield f


def is_annotated(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a readable file carrying the pipeline's ``data.attrs["mugil_annotation"]``."""
    try:
        with h5py.File(path, "r") as f:
            return "data" in f and ANNOTATION_ATTR in f["data"].attrs
    except OSError:
        return False


def annotation_config(generator: InstructionGenerator, params: KeyframeParams, num_classes: int, source) -> dict:
    """What an annotated file or dataset records of its annotation: generator, thresholds, S, source, version."""
    config = {
        "generator": generator.name,
        "thresholds": params.to_dict(),
        "S": int(num_classes),
        "source": str(Path(source).resolve()),
        "version": ANNOTATION_VERSION,
    }
    if getattr(generator, "model", None):
        config["model"] = generator.model
    return config


def annotate_file(
    src: str | os.PathLike,
    dst: str | os.PathLike,
    generator: InstructionGenerator,
    params: KeyframeParams = DEFAULT_PARAMS,
    num_classes: int = 4,
) -> dict:
    """Write the annotated copy of demo file ``src`` to ``dst``; returns ``{"demos", "segments"}``."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise ValueError(f"{src}: the annotated copy must go to another path, never over its source")
    with load(src) as source:
        task, flip = source.task, source.attrs.get("image_flip")
    counts = []
    with _atomic_copy(src, dst) as f:
        data = f["data"]
        for key in _demo_keys(data):
            annotation = annotate_demo(data[key], task, generator, params, flip)
            write_labels(data[key], annotation, num_classes)
            counts.append(len(annotation.keyframes))
        data.attrs[ANNOTATION_ATTR] = json.dumps(annotation_config(generator, params, num_classes, src))
    return {"demos": len(counts), "segments": counts}


def annotate_dir(
    in_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    generator: InstructionGenerator,
    params: KeyframeParams = DEFAULT_PARAMS,
    num_classes: int = 4,
    review_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> list[dict]:
    """Annotate every demo file of ``in_dir`` into ``out_dir`` (resumable).

    Returns:
        One row per file: ``{"file", "status" ("annotated" | "skipped"), "demos", "segments"}``.
        With ``review_dir``, every annotated file without a review file gets one.
    """
    from mugil_envs.progress import progress_bar

    if not Path(in_dir).is_dir():
        raise ValueError(f"--in must be a folder of demo files, got {in_dir}")
    files = find_demo_files(in_dir)
    if Path(in_dir).resolve() == Path(out_dir).resolve():
        raise ValueError(f"--out must differ from --in ({in_dir}): official files are never rewritten in place")
    rows = []
    for src in progress_bar(files, desc="annotate", unit="file", disable=not progress):
        rel = src.relative_to(in_dir)
        dst = Path(out_dir) / rel
        if is_annotated(dst):
            row = {"file": str(rel), "status": "skipped"}
        else:
            row = {"file": str(rel), "status": "annotated", **annotate_file(src, dst, generator, params, num_classes)}
        if review_dir is not None and not review_path(review_dir, rel).exists():
            write_task_review(dst, review_dir, rel)
        rows.append(row)
    return rows


def write_task_review(annotated: str | os.PathLike, review_dir: str | os.PathLike, relative_path: str | os.PathLike):
    """Write the review file, keyframe thumbnails and rerun recordings of one annotated file.

    Returns:
        The review file's path.
    """
    from mugil_envs.viz import record_demo

    path = review_path(review_dir, relative_path)
    folder = path.with_suffix("").with_suffix("")  # <task>.review.json -> <task>/
    with load(annotated) as f:
        config = json.loads(f.file["data"].attrs[ANNOTATION_ATTR])
        flip = f.attrs.get("image_flip")
        demos = []
        for i, key in enumerate(f.demo_keys):
            labels = f.labels(i)
            keyframes = labels["keyframes"]
            frames = upright(f.demo(i)["obs/agentview_rgb"][keyframes], flip)
            (folder / key).mkdir(parents=True, exist_ok=True)
            thumbs = []
            for j, (step, frame) in enumerate(zip(keyframes, frames, strict=True)):
                thumb = folder / key / f"kf_{j:02d}_{int(step):04d}.png"
                write_png(thumb, frame)
                thumbs.append(str(thumb.relative_to(path.parent)))
            recording = record_demo(f, i, folder / f"{key}.rrd")
            demos.append(
                DemoReview(
                    key,
                    int(f.demo(i).attrs["num_samples"]),
                    [int(k) for k in keyframes],
                    list(labels["fine_instructions"]),
                    thumbs,
                    str(recording.relative_to(path.parent)),
                )
            )
        task = f.task
    review = Review(
        suite=task.suite,
        task_index=task.index,
        task=task.name,
        coarse=task.language,
        source=config["source"],
        output=str(Path(annotated).resolve()),
        relative_path=str(relative_path),
        num_stage_classes=int(config["S"]),
        vocabulary=[s.fine for s in plan_for(task).stages],
        demos=demos,
    )
    write_review(path, review)
    return path


def accept_review(review_file: str | os.PathLike, out_dir: str | os.PathLike | None = None) -> Path:
    """Import an edited review file into its annotated copy (``annotation_generator = "reviewed"``).

    Args:
        review_file: the edited JSON.
        out_dir: the annotated dataset folder; default: the ``output`` path the review names.

    Returns:
        The rewritten file (replaced atomically).
    """
    review = read_review(review_file)
    target = Path(out_dir) / review.relative_path if out_dir is not None else Path(review.output)
    if not is_annotated(target):
        raise ReviewError(f"{review_file}: {target} is not an annotated demo file; annotate first")
    with _atomic_copy(target, target) as f:
        data = f["data"]
        config = json.loads(data.attrs[ANNOTATION_ATTR])
        for demo in review.demos:
            if demo.demo not in data:
                raise ReviewError(f"{review_file}: {target} has no {demo.demo}")
            group = data[demo.demo]
            if int(group.attrs["num_samples"]) != demo.num_steps:
                raise DemoFileError(
                    f"{review_file}: {demo.demo} has {int(group.attrs['num_samples'])} steps in {target}, "
                    f"the review says {demo.num_steps}"
                )
            annotation = Annotation(np.asarray(demo.keyframes), list(demo.instructions), "reviewed")
            write_labels(group, annotation, int(config["S"]))
        config["reviewed"] = str(Path(review_file).resolve())
        data.attrs[ANNOTATION_ATTR] = json.dumps(config)
    return target
