"""LeRobotDataset v3.0: our demos (or annotated official files) written as LeRobot stores them, and read back.

``python -m mugil_envs.demos export --format lerobot --in ANNOTATED --out DIR``
(:func:`mugil_envs.demos.lerobot_export.write_lerobot`) writes the layout of LeRobot's
``CODEBASE_VERSION = "v3.0"`` (lerobot 0.4 to 0.6), with pyarrow only, since lerobot itself does
not install beside this project's Python 3.11 and CPU torch (docs/datasets.md says why)::

    DIR/meta/info.json                       features, fps, totals, path templates
    DIR/meta/tasks.parquet                   task (index) -> task_index: the coarse instructions
    DIR/meta/subtasks.parquet                subtask (index) -> subtask_index: the fine instructions
    DIR/meta/episodes/chunk-000/file-000.parquet   one row per episode: tasks, length, frame range, stats
    DIR/meta/stats.json                      per-feature statistics over the dataset
    DIR/meta/mugil.json                      ours: each episode's task, source file, fine instructions
    DIR/data/chunk-000/file-NNN.parquet      one row per frame

Per frame: ``observation.images.image`` and ``observation.images.wrist_image`` (PNG, LeRobot's
LIBERO orientation: ``image_flip="horizontal"``), ``observation.state`` (8: end-effector position,
axis-angle, gripper qpos, as ``lerobot/libero`` and openpi), ``observation.proprio`` (16: our
``proprio``), ``observation.environment_state`` (78: our privileged ``state``, when the demos
have it), ``action`` (7), and with labels ``subtask_index`` (into ``meta/subtasks.parquet``:
the frame's fine instruction, the subtask table plus per-frame index that LeRobot documents) and
``stage_label`` (the S-way class of the subtask-aware loss); then LeRobot's ``timestamp``,
``frame_index``, ``episode_index``, ``index`` and ``task_index``. ``fps`` is LIBERO's control rate,
20 Hz.

:func:`open_lerobot` reads such a dataset back (ours, or ``lerobot/libero``-style ones with only
frames, state, action and task) as one :class:`LeRobotTask` per task, with the interface of
:class:`mugil_envs.demos.DemoFile`, so ``agents.train --data DIR`` trains on it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from mugil_envs.demos.io import DemoFileError
from mugil_envs.demos.schema import OBS_CONVENTION_OFFICIAL
from mugil_envs.frames import from_png
from mugil_envs.tasks.suites import ALL_SUITES, TaskSpec, get_task, suite_tasks

__all__ = ["CODEBASE_VERSION", "FPS", "LeRobotTask", "is_lerobot_dataset", "open_lerobot"]

CODEBASE_VERSION = "v3.0"
FPS = 20
"""LIBERO's control rate (``control_freq = 20``): the frames are 1/20 s apart."""
LEROBOT_FLIP = "horizontal"
"""The orientation of LeRobot's LIBERO frames (raw robosuite rotated 180 degrees)."""
CAMERAS = {"agentview_rgb": "observation.images.image", "eye_in_hand_rgb": "observation.images.wrist_image"}
"""Our demo files' frame datasets -> LeRobot's LIBERO feature names."""
STATE_NAMES = ["eef_x", "eef_y", "eef_z", "eef_ax", "eef_ay", "eef_az", "gripper_left", "gripper_right"]
PROPRIO_NAMES = [f"joint_{i}" for i in range(7)] + [
    "gripper_left",
    "gripper_right",
    "eef_x",
    "eef_y",
    "eef_z",
    "eef_qx",
    "eef_qy",
    "eef_qz",
    "eef_qw",
]
ACTION_NAMES = ["dx", "dy", "dz", "drx", "dry", "drz", "gripper"]
INDEX_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")
"""The features LeRobot adds to every frame."""
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
DATA_FILE_MB = 100
"""A data file is closed once it holds about this much (LeRobot's ``data_files_size_in_mb``)."""
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
FILE_ATTRS = ("render_quality", "source", "initial_states")
"""Demo-file attrs the export keeps (in ``meta/mugil.json``) for the training reader; one value per dataset."""


def is_lerobot_dataset(root: str | os.PathLike) -> bool:
    """Whether ``root`` is a folder holding a LeRobotDataset v3 (``meta/info.json`` of a v3 codebase)."""
    info = Path(root) / "meta" / "info.json"
    if not info.is_file():
        return False
    return str(json.loads(info.read_text()).get("codebase_version", "")).startswith("v3")


# --- reading ----------------------------------------------------------------------------------------


class _Group(dict):
    """A demo's arrays with h5py's ``group["obs/x"][()]`` access, so readers of DemoFile need no change."""

    def __getitem__(self, key: str):
        head, _, rest = key.partition("/")
        value = super().__getitem__(head)
        return value[rest] if rest else value


def _task_for(language: str, hint: dict[str, Any] | None) -> TaskSpec:
    if hint is not None:
        return get_task(hint["suite"], hint["task_id"])
    found = [t for s in ALL_SUITES for t in suite_tasks(s) if t.language.strip().lower() == language.strip().lower()]
    if not found:
        raise DemoFileError(f"task {language!r} is not the instruction of a LIBERO task this benchmark knows")
    return found[0]  # LIBERO's own suites come first in ALL_SUITES


def _numpy(column) -> np.ndarray:
    """A parquet column as an array: ``(T,)`` for scalars, ``(T, D)`` for fixed-size lists."""
    import pyarrow as pa

    array = column.combine_chunks()
    if pa.types.is_fixed_size_list(array.type):
        return array.flatten().to_numpy().reshape(len(array), array.type.list_size)
    if pa.types.is_list(array.type):
        return np.stack([np.asarray(v) for v in array.to_pylist()])
    return array.to_numpy(zero_copy_only=False)


class LeRobotTask:
    """The episodes of one task of a LeRobotDataset, with the interface of :class:`mugil_envs.demos.DemoFile`."""

    def __init__(self, root: Path, task: TaskSpec, episodes: list[dict[str, Any]], attrs: dict[str, Any]):
        self.path = root
        self.task = task
        self.attrs = attrs
        self._episodes = episodes  # each: {"columns": {...}, "labels": {...}}
        self.demo_keys = [f"demo_{e['episode_index']}" for e in episodes]

    @property
    def num_demos(self) -> int:
        """Number of episodes."""
        return len(self._episodes)

    def demo(self, i: int) -> _Group:
        """Episode ``i`` as LIBERO-layout arrays: ``actions``, ``robot_states``, ``obs/<name>``."""
        return self._episodes[i]["group"]

    def source(self, i: int) -> str:
        """Where episode ``i`` came from: the export's ``file:demo_key``, else ``<dataset>:episode_<index>``."""
        episode = self._episodes[i]
        hint = episode["hint"] or {}
        return str(hint.get("source") or f"{self.path.name}:episode_{episode['episode_index']}")

    def has_labels(self) -> bool:
        """Whether every episode carries subtask labels."""
        return all(e["labels"] for e in self._episodes)

    def labels(self, i: int) -> dict[str, Any]:
        """``segment``, ``stage_label``, ``fine_instructions``, ``num_stage_classes`` of episode ``i``."""
        labels = self._episodes[i]["labels"]
        if not labels:
            raise DemoFileError(
                f"{self.path}: episode {self._episodes[i]['episode_index']} has no subtask_index "
                "and stage_label columns (MuGIL needs them; MDT trains without); annotate the "
                f"dataset with `python -m mugil_envs.annotate --in {self.path} --out DIR`"
            )
        return labels

    def close(self) -> None:
        """Nothing to close (the arrays are in memory)."""

    def __enter__(self) -> LeRobotTask:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_lerobot(root: str | os.PathLike) -> list[LeRobotTask]:
    """A LeRobotDataset v3 in ``root`` (ours or ``lerobot/libero``-like) as one :class:`LeRobotTask` per task.

    Frames come back in the file's orientation, which ``attrs["image_flip"]`` names (``horizontal``),
    as demo files record theirs.
    """
    import pyarrow.parquet as pq

    root = Path(root)
    if not is_lerobot_dataset(root):
        raise DemoFileError(f"{root}: expected a LeRobotDataset v3 (meta/info.json with codebase_version v3.x)")
    info = json.loads((root / "meta" / "info.json").read_text())
    features = info["features"]
    ours = json.loads((root / "meta" / "mugil.json").read_text()) if (root / "meta" / "mugil.json").exists() else {}
    hints = {e["episode_index"]: e for e in ours.get("episodes", [])}
    task_names = pq.read_table(root / "meta" / "tasks.parquet").to_pydict()
    tasks = dict(zip(task_names["task_index"], task_names["task"], strict=True))
    subtasks: dict[int, str] = {}
    if (root / "meta" / "subtasks.parquet").exists():
        table = pq.read_table(root / "meta" / "subtasks.parquet").to_pydict()
        subtasks = dict(zip(table["subtask_index"], table["subtask"], strict=True))
    state_key = next((k for k in ("observation.state", "state") if k in features), None)
    if "action" not in features or state_key is None:
        raise DemoFileError(f"{root}: expected 'action' and 'observation.state' features, got {sorted(features)}")
    videos = [k for k, v in features.items() if v.get("dtype") == "video"]
    if videos:
        raise DemoFileError(
            f"{root}: the features {videos} are videos; this reader decodes image features only "
            "(re-encode them as images with LeRobot; our export stores PNG frames)"
        )
    images = {ours_key: theirs for ours_key, theirs in CAMERAS.items() if theirs in features}
    by_task: dict[int, list[dict[str, Any]]] = {}
    for path in sorted((root / "data").rglob("*.parquet")):
        table = pq.read_table(path)
        episode_column = table.column("episode_index").to_numpy()
        for ep in np.unique(episode_column):
            rows = table.filter(episode_column == ep)
            rows = rows.take(np.argsort(rows.column("frame_index").to_numpy()))
            arr = {
                name: _numpy(rows.column(name))
                for name in rows.column_names
                if features.get(name, {}).get("dtype") != "image"
            }
            state = arr[state_key].astype(np.float32)
            obs = _Group(ee_states=state[:, :6], ee_pos=state[:, :3], gripper_states=state[:, 6:8])
            group = _Group(actions=arr["action"].astype(np.float32), obs=obs)
            if "observation.proprio" in arr:
                proprio = arr["observation.proprio"].astype(np.float32)
                obs["joint_states"], group["robot_states"] = proprio[:, :7], proprio[:, 7:]
            if "observation.environment_state" in arr:
                obs["object_state"] = arr["observation.environment_state"].astype(np.float32)
            for ours_key, theirs in images.items():
                obs[ours_key] = np.stack([from_png(cell["bytes"]) for cell in rows.column(theirs).to_pylist()])
            hint = hints.get(int(ep))
            labels: dict[str, Any] = {}
            if "subtask_index" in arr and "stage_label" in arr and subtasks:
                ids = arr["subtask_index"].astype(np.int64)
                fine = list(dict.fromkeys(ids.tolist()))  # the episode's subtasks in order of first appearance
                position = {s: j for j, s in enumerate(fine)}
                classes = (hint or {}).get("num_stage_classes") or int(arr["stage_label"].max()) + 1
                labels = {
                    "segment": np.array([position[i] for i in ids.tolist()], np.int64),
                    "stage_label": arr["stage_label"].astype(np.int64),
                    "fine_instructions": [subtasks[i] for i in fine],
                    "num_stage_classes": int(classes),
                }
            by_task.setdefault(int(arr["task_index"][0]), []).append(
                {"episode_index": int(ep), "group": group, "labels": labels, "hint": hint}
            )
    out = []
    attrs = {
        "image_flip": ours.get("image_flip", LEROBOT_FLIP),
        "render_quality": ours.get("render_quality", "full"),
        "source": ours.get("source", "lerobot"),
        "fps": info.get("fps"),
        "obs_convention": ours.get("obs_convention", OBS_CONVENTION_OFFICIAL),
    }
    if "initial_states" in ours:
        attrs["initial_states"] = ours["initial_states"]
    for task_index in sorted(by_task):
        episodes = sorted(by_task[task_index], key=lambda e: e["episode_index"])
        task = _task_for(tasks[task_index], episodes[0]["hint"])
        out.append(LeRobotTask(root, task, episodes, attrs))
    return out
