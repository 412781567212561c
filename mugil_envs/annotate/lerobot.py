"""The annotation pipeline over a LeRobotDataset v3: the same labels as for demo files, in an annotated copy.

``python -m mugil_envs.annotate --in LEROBOT_DIR --out DIR`` reads the dataset with
:func:`mugil_envs.demos.lerobot.open_lerobot`, annotates every episode as
:func:`mugil_envs.annotate.pipeline.annotate_demo` annotates an HDF5 demo, and writes a whole new
dataset to ``DIR`` with the ``subtask_index`` and ``stage_label`` features and
``meta/subtasks.parquet`` (:func:`mugil_envs.demos.lerobot_export.write_episodes`). Annotating
this project's export of un-annotated demos gives the dataset that exporting the annotated demos
gives.

Keyframes come from joint velocities, so the dataset needs joint positions: this project's
``observation.proprio``. ``lerobot/libero``-style datasets with only the 8-D end-effector state
are refused with that reason.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from mugil_envs.annotate.assign import segment_index, stage_labels
from mugil_envs.annotate.generator import InstructionGenerator
from mugil_envs.annotate.keyframes import DEFAULT_PARAMS, KeyframeParams
from mugil_envs.annotate.pipeline import ANNOTATION_ATTR, annotate_demo, annotation_config
from mugil_envs.demos.io import DemoFileError
from mugil_envs.demos.lerobot import is_lerobot_dataset, open_lerobot
from mugil_envs.demos.lerobot_export import episode_of, write_episodes

__all__ = ["annotate_lerobot", "is_annotated_lerobot"]


def is_annotated_lerobot(root: str | os.PathLike) -> bool:
    """Whether ``root`` is a LeRobotDataset that this pipeline annotated (``meta/mugil.json`` says so)."""
    meta = Path(root) / "meta" / "mugil.json"
    return is_lerobot_dataset(root) and meta.is_file() and ANNOTATION_ATTR in json.loads(meta.read_text())


def annotate_lerobot(
    src: str | os.PathLike,
    out: str | os.PathLike,
    generator: InstructionGenerator,
    params: KeyframeParams = DEFAULT_PARAMS,
    num_classes: int = 4,
    progress: bool = True,
) -> list[dict]:
    """Write the annotated copy of the LeRobotDataset ``src`` to ``out``.

    Returns:
        One row per task: ``{"file": "<suite> task <k>", "status" ("annotated" | "skipped"), "demos", "segments"}``.
        An ``out`` that already holds this pipeline's annotation is skipped, so a rerun is a no-op.
    """
    src, out = Path(src), Path(out)
    if src.resolve() == out.resolve():
        raise ValueError(f"--out must differ from --in ({src}): a dataset is never rewritten in place")
    if is_annotated_lerobot(out):
        return [{"file": str(out), "status": "skipped"}]
    tasks = open_lerobot(src)
    missing = [f"{t.task.suite} task {t.task.index}" for t in tasks if "joint_states" not in t.demo(0)["obs"]]
    if missing:
        raise DemoFileError(
            f"{src}: annotating needs the joint positions (the 'observation.proprio' feature of this "
            f"project's export) for keyframes from joint velocities; {missing[0]} has only "
            "'observation.state' (8-D end-effector state)"
        )
    rows: list[dict] = []

    def episodes():
        for demos in tasks:
            counts = []
            for i in range(demos.num_demos):
                group = demos.demo(i)
                annotation = annotate_demo(group, demos.task, generator, params, demos.attrs.get("image_flip"))
                t = len(group["actions"])
                segment = segment_index(annotation.keyframes, t)
                labels = {
                    "segment": segment,
                    "stage_label": stage_labels(segment, len(annotation.keyframes), num_classes),
                    "fine_instructions": annotation.instructions,
                    "num_stage_classes": num_classes,
                }
                counts.append(len(annotation.keyframes))
                yield episode_of(demos.task, demos.source(i), group, demos.attrs, labels)
            rows.append(
                {
                    "file": f"{demos.task.suite} task {demos.task.index}",
                    "status": "annotated",
                    "demos": len(counts),
                    "segments": counts,
                }
            )

    config = annotation_config(generator, params, num_classes, src)
    total = sum(t.num_demos for t in tasks)
    write_episodes(episodes(), out, src, progress=progress, total=total, meta={ANNOTATION_ATTR: config})
    return rows
