"""LeRobotDataset v3.0 export: demo files (ours, or annotated official ones) written as LeRobot stores them.

``python -m mugil_envs.demos export --format lerobot --in ANNOTATED --out DIR``: the layout and the
features are :mod:`mugil_envs.demos.lerobot`'s; written with pyarrow only.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mugil_envs.demos.io import DemoFileError, find_demo_files, load
from mugil_envs.demos.lerobot import (
    ACTION_NAMES,
    CAMERAS,
    CODEBASE_VERSION,
    DATA_FILE_MB,
    DATA_PATH,
    EPISODES_PATH,
    FILE_ATTRS,
    FPS,
    LEROBOT_FLIP,
    PROPRIO_NAMES,
    QUANTILES,
    STATE_NAMES,
)
from mugil_envs.demos.schema import OBS_CONVENTION_OFFICIAL
from mugil_envs.files import write_json_atomic
from mugil_envs.frames import flip, png_bytes
from mugil_envs.tasks.suites import TaskSpec

__all__ = ["LeRobotEpisode", "episode_of", "write_episodes", "write_lerobot"]


@dataclass
class LeRobotEpisode:
    """One demo as LeRobot's per-frame columns, plus what meta/ records of it."""

    task: TaskSpec
    source: str
    columns: dict[str, np.ndarray]
    frames: dict[str, np.ndarray] = field(default_factory=dict)  # LeRobot feature -> (T, H, W, 3) in its orientation
    fine: list[str] | None = None
    classes: int | None = None
    attrs: dict[str, Any] = field(default_factory=dict)  # the source file's: render_quality, source, initial_states

    @property
    def length(self) -> int:
        """Number of frames."""
        return len(self.columns["action"])


def episode_of(task: TaskSpec, source: str, group, attrs, labels: dict[str, Any]) -> LeRobotEpisode:
    """One LIBERO-layout demo group (h5py, or :func:`mugil_envs.demos.lerobot.open_lerobot`'s) as a LeRobot episode.

    Args:
        task: the demo's task.
        source: ``file:demo_key``, recorded in ``meta/mugil.json``.
        group: ``actions``, ``robot_states`` and ``obs/<name>`` arrays.
        attrs: the demo file's attrs (``image_flip``, ``render_quality``, ``obs_convention``, ...).
        labels: the demo's MuGIL labels (``segment``, ``stage_label``, ``fine_instructions``,
            ``num_stage_classes``), or ``{}``.
    """
    stored = attrs.get("image_flip", "vertical")
    obs = group["obs"]
    columns = {
        "action": group["actions"][()].astype(np.float32),
        "observation.state": np.concatenate([obs["ee_states"][()], obs["gripper_states"][()]], axis=1).astype(
            np.float32
        ),
    }
    if "joint_states" in obs:
        columns["observation.proprio"] = np.concatenate(
            [obs["joint_states"][()], group["robot_states"][()]], axis=1
        ).astype(np.float32)
    if "object_state" in obs:
        columns["observation.environment_state"] = obs["object_state"][()].astype(np.float32)
    kept = {k: attrs[k] for k in FILE_ATTRS if k in attrs}
    kept.setdefault("render_quality", "full")  # official files: LIBERO's own meshes
    # which observation each action is paired with: ours the one before it, official files the one after
    kept["obs_convention"] = str(attrs.get("obs_convention", OBS_CONVENTION_OFFICIAL))
    episode = LeRobotEpisode(task, source, columns, attrs=kept)
    for ours, theirs in CAMERAS.items():
        if ours in obs:
            episode.frames[theirs] = flip(flip(obs[ours][()], stored), LEROBOT_FLIP)
    if "segment" in labels and "fine_instructions" in labels:
        episode.fine = [str(f) for f in labels["fine_instructions"]]
        episode.classes = int(labels["num_stage_classes"])
        columns["segment"] = np.asarray(labels["segment"], np.int64)
        columns["stage_label"] = np.asarray(labels["stage_label"], np.int64)
    return episode


def _episodes(files: list[Path]) -> Iterable[LeRobotEpisode]:
    for path in files:
        with load(path) as demos:
            for i in range(demos.num_demos):
                labels = demos.labels(i) if demos.has_labels() else {}
                yield episode_of(demos.task, f"{path.name}:{demos.demo_keys[i]}", demos.demo(i), demos.attrs, labels)


def _feature(dtype: str, shape: tuple[int, ...], names: list[str] | None) -> dict[str, Any]:
    return {"dtype": dtype, "shape": list(shape), "names": names}


def _stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's per-feature statistics of ``(T, ...)`` values over axis 0 (images: per channel, in [0, 1])."""
    values = np.asarray(values, np.float64)
    if values.ndim == 4:  # (T, H, W, C) frames -> per channel, shaped (C, 1, 1) as LeRobot keeps them
        values = values.reshape(-1, values.shape[-1]) / 255.0
        shape = (values.shape[-1], 1, 1)
    else:
        values = values.reshape(len(values), -1)
        shape = (values.shape[1],)
    out = {"min": values.min(0), "max": values.max(0), "mean": values.mean(0), "std": values.std(0)}
    for q, level in zip(("q01", "q10", "q50", "q90", "q99"), QUANTILES, strict=True):
        out[q] = np.quantile(values, level, axis=0)
    out = {k: v.reshape(shape) for k, v in out.items()}
    out["count"] = np.array([len(values)], np.int64)
    return out


def _aggregate(per_episode: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Dataset statistics from episode statistics: exact min/max/mean/std; quantiles weighted by frames (LeRobot's)."""
    counts = np.array([int(s["count"][0]) for s in per_episode], np.float64)
    w = counts / counts.sum()
    means = np.stack([s["mean"] for s in per_episode])
    mean = np.tensordot(w, means, 1)
    var = np.tensordot(w, np.stack([s["std"] ** 2 for s in per_episode]) + (means - mean) ** 2, 1)
    out = {
        "min": np.min([s["min"] for s in per_episode], 0),
        "max": np.max([s["max"] for s in per_episode], 0),
        "mean": mean,
        "std": np.sqrt(var),
        "count": np.array([int(counts.sum())], np.int64),
    }
    for q in ("q01", "q10", "q50", "q90", "q99"):
        out[q] = np.tensordot(w, np.stack([s[q] for s in per_episode]), 1)
    return out


def _pandas_indexed(table, index: str):
    """``table`` with the pandas metadata that makes ``pd.read_parquet`` restore ``index`` as its index."""
    import pyarrow as pa

    columns = [
        {
            "name": n,
            "field_name": n,
            "pandas_type": "unicode" if pa.types.is_string(t) else "int64",
            "numpy_type": "object" if pa.types.is_string(t) else "int64",
            "metadata": None,
        }
        for n, t in zip(table.column_names, table.schema.types, strict=True)
    ]
    meta = {
        "index_columns": [index],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": columns,
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    return table.replace_schema_metadata({b"pandas": json.dumps(meta).encode()})


def _hf_features(features: dict[str, dict[str, Any]]) -> bytes:
    """The ``huggingface`` schema metadata (datasets' feature types) LeRobot's data files carry."""
    out: dict[str, Any] = {}
    for name, spec in features.items():
        if spec["dtype"] == "image":
            out[name] = {"_type": "Image"}
        elif spec["shape"] == [1]:
            out[name] = {"dtype": spec["dtype"], "_type": "Value"}
        else:
            out[name] = {
                "feature": {"dtype": spec["dtype"], "_type": "Value"},
                "length": spec["shape"][0],
                "_type": "List",
            }
    return json.dumps({"info": {"features": out}}).encode()


def write_lerobot(
    src: str | os.PathLike, out: str | os.PathLike, repo_id: str = "mugil/libero", progress: bool = True
) -> Path:
    """Write the demos under ``src`` (LIBERO-layout HDF5, ours or annotated official) as a LeRobotDataset v3.0.

    The dataset is written to a temporary sibling of ``out`` and renamed into place when complete.
    Every episode must carry the same features: all with frames or none, all annotated or none.

    Returns:
        ``out``.
    """
    files = find_demo_files(src)
    return write_episodes(_episodes(files), out, src, repo_id, progress, total=len(files), unit="file")


def write_episodes(
    episodes: Iterable[LeRobotEpisode],
    out: str | os.PathLike,
    src,
    repo_id: str = "mugil/libero",
    progress: bool = True,
    total: int | None = None,
    unit: str = "episode",
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write ``episodes`` as a LeRobotDataset v3.0 in ``out`` (a temporary sibling, renamed into place when whole).

    Args:
        episodes: the episodes, in order.
        out: the dataset folder; must not exist.
        src: what they came from, for error messages.
        repo_id: the dataset's name in ``meta/mugil.json``.
        progress: show a progress bar.
        total: the progress bar's length.
        unit: its unit (``file``: it counts distinct source files).
        meta: more keys for ``meta/mugil.json`` (e.g. the annotation's configuration).

    Returns:
        ``out``.
    """
    from mugil_envs.progress import progress_bar

    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; LeRobot datasets are written whole: remove it or pick another --out")
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    writer = _DatasetWriter(tmp)
    try:
        with progress_bar(total=total, desc="write lerobot", unit=unit, disable=not progress) as bar:
            done = set()
            for episode in episodes:
                writer.add(episode)
                done.add(episode.source.split(":")[0] if unit == "file" else episode.source)
                bar.update(len(done) - bar.n)
        writer.close(repo_id, src, meta or {})
        tmp.rename(out)
    except BaseException:
        writer.abort()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


class _DatasetWriter:
    """Episodes into ``root``'s data files (rotated at :data:`DATA_FILE_MB`), then ``meta/`` on :meth:`close`."""

    def __init__(self, root: Path):
        self.root = root
        self.tasks: dict[str, int] = {}
        self.subtasks: dict[str, int] = {}
        self.features: dict[str, dict[str, Any]] | None = None
        self.signature: tuple | None = None
        self.episodes: list[dict[str, Any]] = []
        self.stats: list[dict[str, dict[str, np.ndarray]]] = []
        self.provenance: list[dict[str, Any]] = []
        self.attrs: dict[str, Any] = {}
        self.frames = 0
        self._file, self._file_index, self._file_bytes = None, 0, 0

    def _check(self, episode: LeRobotEpisode) -> None:
        this = (
            tuple(sorted(episode.columns)),
            tuple(sorted(episode.frames)),
            tuple((k, v.shape[1:]) for k, v in sorted(episode.frames.items())),
        )
        self.signature = self.signature or this
        if this != self.signature:
            raise DemoFileError(
                f"{episode.source}: its features {this[:2]} differ from the first episode's "
                f"{self.signature[:2]}; export files of one kind (all annotated or none, all with "
                "frames or none, one frame size)"
            )
        for key, value in episode.attrs.items():
            if self.attrs.setdefault(key, value) != value and key in ("render_quality", "obs_convention"):
                raise DemoFileError(
                    f"{episode.source}: {key} {value!r}, earlier files {self.attrs[key]!r}; "
                    "export files of one rendering and one observation convention"
                )

    def _columns(self, episode: LeRobotEpisode) -> dict[str, np.ndarray]:
        """LeRobot's per-frame columns of ``episode``: its own, the subtask index, then the index features."""
        t, ep = episode.length, len(self.episodes)
        columns: dict[str, np.ndarray] = {}
        for name, values in episode.columns.items():
            if name == "segment":  # the frame's fine instruction, as an index into meta/subtasks.parquet
                ids = np.array([self.subtasks.setdefault(f, len(self.subtasks)) for f in episode.fine], np.int64)
                columns["subtask_index"] = ids[values]
            else:
                columns[name] = values
        columns["timestamp"] = (np.arange(t) / FPS).astype(np.float32)
        columns["frame_index"] = np.arange(t, dtype=np.int64)
        columns["episode_index"] = np.full(t, ep, np.int64)
        columns["index"] = np.arange(self.frames, self.frames + t, dtype=np.int64)
        columns["task_index"] = np.full(t, self.tasks.setdefault(episode.task.language, len(self.tasks)), np.int64)
        return columns

    def _declare(self, episode: LeRobotEpisode, columns: dict[str, np.ndarray]) -> dict[str, dict[str, Any]]:
        features = {
            name: _feature("image", frames.shape[1:], ["height", "width", "channels"])
            for name, frames in episode.frames.items()
        }
        names = {"observation.state": STATE_NAMES, "observation.proprio": PROPRIO_NAMES, "action": ACTION_NAMES}
        for name, values in columns.items():
            features[name] = _feature(
                "float32" if values.dtype == np.float32 else "int64", values.shape[1:] or (1,), names.get(name)
            )
        return features

    def _table(self, episode: LeRobotEpisode, columns: dict[str, np.ndarray]):
        import pyarrow as pa

        arrays = []
        for name, spec in self.features.items():
            if spec["dtype"] == "image":
                data = [{"bytes": png_bytes(f), "path": None} for f in episode.frames[name]]
                arrays.append(pa.array(data, pa.struct([("bytes", pa.binary()), ("path", pa.string())])))
            elif spec["shape"] == [1]:
                arrays.append(pa.array(columns[name]))
            else:
                arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(columns[name].reshape(-1)), spec["shape"][0]))
        fields = [pa.field(name, array.type) for name, array in zip(self.features, arrays, strict=True)]
        return pa.Table.from_arrays(
            arrays, schema=pa.schema(fields, metadata={b"huggingface": _hf_features(self.features)})
        )

    def _write(self, table) -> None:
        import pyarrow.parquet as pq

        if self._file is not None and self._file_bytes > DATA_FILE_MB * 2**20:
            self._file.close()
            self._file, self._file_index, self._file_bytes = None, self._file_index + 1, 0
        if self._file is None:
            path = self.root / DATA_PATH.format(chunk_index=0, file_index=self._file_index)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = pq.ParquetWriter(path, table.schema)
        self._file.write_table(table)
        self._file_bytes += table.nbytes

    def add(self, episode: LeRobotEpisode) -> None:
        """Append one episode."""
        self._check(episode)
        columns = self._columns(episode)
        self.features = self.features or self._declare(episode, columns)
        self._write(self._table(episode, columns))
        ep, t = len(self.episodes), episode.length
        self.stats.append(
            {
                name: _stats(episode.frames[name] if spec["dtype"] == "image" else columns[name])
                for name, spec in self.features.items()
            }
        )
        self.episodes.append(
            {
                "episode_index": ep,
                "tasks": [episode.task.language],
                "length": t,
                "data/chunk_index": 0,
                "data/file_index": self._file_index,
                "dataset_from_index": self.frames,
                "dataset_to_index": self.frames + t,
            }
        )
        self.provenance.append(
            {
                "episode_index": ep,
                "suite": episode.task.suite,
                "task_id": episode.task.index,
                "task_name": episode.task.name,
                "source": episode.source,
                "fine_instructions": episode.fine,
                "num_stage_classes": episode.classes,
            }
        )
        self.frames += t

    def close(self, repo_id: str, src, meta: dict[str, Any]) -> None:
        """Close the data file and write ``meta/``."""
        self.abort()
        if self.features is None:
            raise DemoFileError(f"{src}: no demos to export")
        provenance = {**self.attrs, **meta, "subtasks": list(self.subtasks), "episodes": self.provenance}
        _write_meta(
            self.root,
            repo_id,
            self.features,
            self.tasks,
            self.subtasks,
            self.episodes,
            self.stats,
            provenance,
            self.frames,
        )

    def abort(self) -> None:
        """Close the open data file, if any."""
        if self._file is not None:
            self._file.close()
            self._file = None


def _write_meta(root: Path, repo_id: str, features, tasks, subtasks, episodes, episode_stats, mugil, frames) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = root / "meta"
    (meta / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    for name, table in (("tasks", tasks), ("subtasks", subtasks)):
        if name == "subtasks" and not table:
            continue
        index = name[:-1]
        t = pa.table({f"{index}_index": pa.array(list(table.values()), pa.int64()), index: list(table)})
        pq.write_table(_pandas_indexed(t, index), meta / f"{name}.parquet")
    rows = {k: [e[k] for e in episodes] for k in episodes[0]}
    for name in features:
        for stat in ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"):
            rows[f"stats/{name}/{stat}"] = [s[name][stat].tolist() for s in episode_stats]
    rows["meta/episodes/chunk_index"] = [0] * len(episodes)
    rows["meta/episodes/file_index"] = [0] * len(episodes)
    pq.write_table(pa.table(rows), root / EPISODES_PATH)
    total = {name: _aggregate([s[name] for s in episode_stats]) for name in features}
    write_json_atomic(meta / "stats.json", {n: {k: v.tolist() for k, v in s.items()} for n, s in total.items()})
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "panda",
        "total_episodes": len(episodes),
        "total_frames": frames,
        "total_tasks": len(tasks),
        "chunks_size": 1000,
        "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": 200,
        "fps": FPS,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }
    write_json_atomic(meta / "info.json", info)
    write_json_atomic(meta / "mugil.json", {"repo_id": repo_id, "image_flip": LEROBOT_FLIP, **mugil})
