"""Write and read demonstration files in LIBERO's HDF5 layout (``mugil_envs.demos.schema``).

One reader for official LIBERO files and ours: :func:`load` validates the schema and raises a
``DemoFileError`` that names the file, the key, and what was expected.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from mugil_envs.demos.schema import (
    DEMO_ATTRS,
    DEMO_DATASETS,
    FILE_ATTRS,
    IMAGE_DATASETS,
    LABEL_GROUP,
    OBS_DATASETS,
)
from mugil_envs.files import atomic_write
from mugil_envs.tasks.suites import ALL_SUITES, TaskSpec, suite_tasks

__all__ = ["DEMO_FILE_PATTERN", "DemoFile", "DemoFileError", "arrays", "find_demo_files", "load", "write_demo_file"]


class DemoFileError(ValueError):
    """A demonstration file that does not follow the LIBERO layout, or is of another task."""


DEMO_FILE_PATTERN = "*_demo.hdf5"
"""LIBERO's demo file naming (``<task name>_demo.hdf5``), which official files and ours share."""


def find_demo_files(root: str | os.PathLike) -> list[Path]:
    """The demo files under ``root`` (or ``root`` itself, if it is a file), sorted.

    Matches :data:`DEMO_FILE_PATTERN` at any depth (``DIR/libero_object/<task>_demo.hdf5``) and skips
    hidden files and folders: generation scratch (``.parts``) and temporaries of atomic writes.

    Raises:
        FileNotFoundError: ``root`` does not exist, or holds no demo file.
    """
    root = Path(root)
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise FileNotFoundError(f"expected a folder of demo files or one demo file, got {root}, which does not exist")
    files = sorted(
        p for p in root.rglob(DEMO_FILE_PATTERN) if not any(s.startswith(".") for s in p.relative_to(root).parts)
    )
    if not files:
        raise FileNotFoundError(
            f"no {DEMO_FILE_PATTERN} files under {root} (expected DIR/<libero suite folder>/<task>_demo.hdf5)"
        )
    return files


def write_demo_file(path: str | os.PathLike, task: TaskSpec, demos: list[dict], file_attrs: dict) -> None:
    """Write ``demos`` (from :func:`mugil_envs.demos.recorder.record_episode`) atomically to ``path``."""
    with atomic_write(path) as tmp, h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        problem = {
            "problem_name": task.name,
            "domain_name": "robosuite",
            "language_instruction": task.bddl_language,
        }
        data.attrs["problem_info"] = json.dumps(problem)
        data.attrs["bddl_file_name"] = task.bddl_file
        data.attrs["num_demos"] = len(demos)
        data.attrs["total"] = sum(len(d["actions"]) for d in demos)
        for key, value in file_attrs.items():
            data.attrs[key] = value if isinstance(value, (str, int, float)) else json.dumps(value)
        for i, demo in enumerate(demos):
            write_demo_group(data.create_group(f"demo_{i}"), demo)


def write_demo_group(group: h5py.Group, demo: dict) -> None:
    """Write one recorded ``demo`` into ``group`` (a ``demo_<i>`` group of LIBERO's layout)."""
    for key in DEMO_DATASETS:
        group.create_dataset(key, data=demo[key])
    obs = group.create_group("obs")
    for key, value in demo["obs"].items():
        obs.create_dataset(
            key, data=value, **({"compression": "gzip", "compression_opts": 4} if value.ndim == 4 else {})
        )
    group.attrs["model_file"] = demo["model_file"]
    group.attrs["init_state"] = demo["init_state"]
    group.attrs["num_samples"] = len(demo["actions"])
    for key, value in demo.get("attrs", {}).items():
        group.attrs[key] = value
    if "labels" in demo:
        labels = group.create_group(LABEL_GROUP)
        for key, value in demo["labels"].items():
            labels.create_dataset(key, data=value)
        for key, value in demo.get("label_attrs", {}).items():
            labels.attrs[key] = value if isinstance(value, (str, int, float)) else json.dumps(value)


@dataclass
class DemoFile:
    """An open, validated demonstration file. Use as a context manager or call :meth:`close`."""

    path: Path
    task: TaskSpec
    file: h5py.File
    attrs: dict

    @property
    def num_demos(self) -> int:
        """Number of ``demo_i`` groups."""
        return len(self.demo_keys)

    @property
    def demo_keys(self) -> list[str]:
        """``demo_i`` keys in numeric order."""
        return sorted(self.file["data"].keys(), key=lambda k: int(k.split("_")[1]))

    def demo(self, i: int) -> h5py.Group:
        """The ``data/demo_i`` group (arrays read lazily)."""
        return self.file["data"][self.demo_keys[i]]

    def has_labels(self) -> bool:
        """Whether every demo carries our label group."""
        return all(LABEL_GROUP in self.file["data"][k] for k in self.demo_keys)

    def labels(self, i: int) -> dict:
        """Our label arrays and attrs of demo ``i``; a clear error for official files without them."""
        group = self.demo(i)
        if LABEL_GROUP not in group:
            raise DemoFileError(
                f"{self.path}: demo_{i} has no '{LABEL_GROUP}' label group (an official file?); "
                "annotate it first with `python -m mugil_envs.annotate`"
            )
        labels = group[LABEL_GROUP]
        out = {k: labels[k][()] for k in labels}
        out.update({k: _maybe_json(v) for k, v in labels.attrs.items()})
        return out

    def close(self) -> None:
        """Close the HDF5 file."""
        self.file.close()

    def __enter__(self) -> DemoFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def load(path: str | os.PathLike, expect_task: TaskSpec | None = None) -> DemoFile:
    """Open and validate a LIBERO-layout demo file (official or ours)."""
    path = Path(path)
    if not path.exists():
        raise DemoFileError(f"{path}: no such demonstration file")
    try:
        f = h5py.File(path, "r")
    except OSError as error:
        raise DemoFileError(f"{path}: not a readable HDF5 file (truncated or corrupt?): {error}") from error
    try:
        if "data" not in f:
            raise DemoFileError(f"{path}: expected a top-level 'data' group (LIBERO layout), found {list(f.keys())}")
        data = f["data"]
        missing = [a for a in FILE_ATTRS if a not in data.attrs and a != "env_args"]
        if missing:
            raise DemoFileError(f"{path}: 'data' lacks the attributes {missing}")
        task = _task_of(path, data.attrs)
        if expect_task is not None and (task.suite, task.index) != (expect_task.suite, expect_task.index):
            raise DemoFileError(
                f"{path}: expected demos of {expect_task.suite} task {expect_task.index} ({expect_task.name}), "
                f"the file holds {task.suite} task {task.index} ({task.name})"
            )
        keys = [k for k in data.keys() if k.startswith("demo_")]
        if not keys:
            raise DemoFileError(f"{path}: 'data' holds no demo_i groups")
        if len(keys) != int(data.attrs["num_demos"]):
            raise DemoFileError(f"{path}: num_demos says {int(data.attrs['num_demos'])}, found {len(keys)} demo groups")
        cameras = _maybe_json(data.attrs["cameras"]) if "cameras" in data.attrs else None  # official: absent
        frames = IMAGE_DATASETS if not isinstance(cameras, list) else tuple(f"{c}_rgb" for c in cameras)
        for key in keys:
            _check_demo(path, key, data[key], frames)
        return DemoFile(path, task, f, {k: _maybe_json(v) for k, v in data.attrs.items()})
    except BaseException:
        f.close()
        raise


def _check_demo(path: Path, key: str, group: h5py.Group, frames: tuple[str, ...] = IMAGE_DATASETS) -> None:
    where = f"{path}: data/{key}"
    for attr in DEMO_ATTRS:
        if attr not in group.attrs:
            raise DemoFileError(f"{where} lacks the attribute '{attr}'")
    t = int(group.attrs["num_samples"])
    expected = [(name, shape, group) for name, shape in DEMO_DATASETS.items()]
    if "obs" not in group:
        raise DemoFileError(f"{where} lacks the 'obs' group")
    expected += [(f"obs/{name}", shape, group) for name, shape in OBS_DATASETS.items() if shape is not None]
    expected += [(f"obs/{name}", None, group) for name in frames]
    for name, shape, parent in expected:
        if name not in parent:
            raise DemoFileError(f"{where} lacks the dataset '{name}'")
        actual = parent[name].shape
        if shape is None and name.startswith("obs/"):
            ok = len(actual) == 4 and actual[3] == 3
            shape_text = "(T, H, W, 3)"
        else:
            ok = shape is None or tuple(actual[1:]) == shape
            shape_text = f"(T, {', '.join(map(str, shape))})" if shape else "(T, ...)"
        if not ok or actual[0] != t:
            raise DemoFileError(f"{where}/{name}: expected shape {shape_text} with T = num_samples = {t}, got {actual}")


def _task_of(path: Path, attrs) -> TaskSpec:
    """The task a file's ``bddl_file_name`` / ``problem_info`` names."""
    bddl = str(attrs["bddl_file_name"]).replace("\\", "/")
    tail = "/".join(bddl.split("/")[-2:])
    for suite in ALL_SUITES:  # LIBERO's suites first: their files win over a variant's copy
        for task in suite_tasks(suite):
            if task.bddl_file.endswith(tail):
                return task
    raise DemoFileError(f"{path}: bddl_file_name {bddl!r} is not a task of the LIBERO suites")


def _maybe_json(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str) and value[:1] in "[{":
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return value
    return value


def arrays(group: h5py.Group) -> dict[str, np.ndarray]:
    """All datasets of a demo group as arrays (``obs/x`` keys flattened)."""
    out = {k: group[k][()] for k in DEMO_DATASETS}
    out.update({f"obs/{k}": group["obs"][k][()] for k in group["obs"]})
    return out
