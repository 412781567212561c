"""Training samples from LIBERO-layout demo files (or a LeRobotDataset v3 of LIBERO), preloaded into memory.

A sample at step t of a demo (our files pair o_t with a_t, "pre-action"):

* observation at t: ``agentview_rgb`` / ``eye_in_hand_rgb`` uint8 ``(H, W, 3)`` upright at the
  file's resolution, and/or ``proprio`` (16,) = concat(``joint_states``, ``robot_states``) and
  ``state`` (``obs/object_state``, the env's privileged observation);
* ``action``: the chunk a_t .. a_{t+Ta-1} ``(Ta, 7)``, the last action repeated past the end
  (robomimic's ``pad_seq_length``);
* ``language``: the frozen embedding of the instruction of a per-sample language mode drawn from
  ``Categorical(p_coarse, p_fine, p_both)`` (``language_index``, ``language_mode`` 0/1/2 beside it);
* ``stage``: the subtask stage label (annotated files only);
* ``future_*``: the camera frames at ``t + future_offset`` (MGF's target), and ``goal_*``: the
  static frame or the low-dim state ``U{1..goal_window}`` steps ahead (CLA's visual goal), both
  clipped to the episode end.

Image resizing, random-shift augmentation and CLIP normalisation run batched on the policy's
device (:func:`agents.vision.prepare_images`), so the dataset only gathers preloaded arrays:
:meth:`DemoDataset.__getitems__` assembles a whole batch with a few tensor indexing ops.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset, Sampler

from agents.language import Vocabulary
from mugil_envs import constants as C
from mugil_envs.demos import DemoFileError, find_demo_files, load
from mugil_envs.demos.lerobot import is_lerobot_dataset, open_lerobot
from mugil_envs.demos.schema import OBJECT_STATE
from mugil_envs.frames import flip
from mugil_envs.tasks.instructions import both_instruction, non_semantic_instruction
from mugil_envs.tasks.suites import TaskSpec

__all__ = [
    "FINE_KINDS",
    "FUTURE",
    "GOAL",
    "LANGUAGE_MODES",
    "DemoDataset",
    "EpochBatchSampler",
    "MissingLabelsError",
    "check_language_ratios",
    "collate_batch",
]

LANGUAGE_MODES = ("coarse", "fine", "both")
"""The paper's three training language modes (``language_mode`` values 0, 1, 2)."""
FINE_KINDS = ("semantic", "non_semantic")
"""Fine instructions: the annotated sentences, or the paper's ablation "Task k. Step j"."""
FUTURE, GOAL = "future_", "goal_"
"""Key prefixes of the MGF target and of the CLA goal observation."""
_LABEL_KEYS = ("segment", "stage_label", "fine_instructions", "num_stage_classes")


def check_language_ratios(ratios: tuple[float, ...]) -> tuple[float, float, float]:
    """``(p_coarse, p_fine, p_both)`` as floats, or ``ValueError`` unless three non-negatives summing to 1."""
    ratios = tuple(float(p) for p in ratios)
    if len(ratios) != 3 or min(ratios) < 0 or abs(sum(ratios) - 1.0) > 1e-6:
        raise ValueError(f"language ratios must be (p_coarse, p_fine, p_both) >= 0 summing to 1, got {ratios}")
    return ratios


class MissingLabelsError(DemoFileError):
    """Demo files without the fine-instruction / stage labels that MuGIL trains on."""


class DemoDataset(Dataset):
    """All demos of ``data_dir`` in memory, as MDT / MuGIL training samples (see the module docstring).

    Args:
        data_dir: a folder of demo files (or one file).
        obs_mode: ``rgb`` (loads ``cameras``) or ``state`` (loads ``proprio`` and ``state``; needs
            ``obs/object_state``, which official LIBERO files lack).
        cameras: camera names (``mugil_envs.constants.CAMERA_KEYS``) for ``rgb``.
        chunk: action chunk length Ta.
        future_offset: MGF's foresight distance (``None``: no ``future_*`` frames).
        goal_window: goal observations are 1..goal_window steps ahead (``None``: no ``goal_*`` observation).
        language_ratios: ``(p_coarse, p_fine, p_both)``; anything but coarse-only needs labels.
        fine_kind: ``semantic`` or ``non_semantic`` fine instructions.
        need_labels: require (and return) the annotator's stage labels, as MuGIL does.
        seed: seed of the per-sample draws (language mode, goal offset).
    """

    def __init__(
        self,
        data_dir: str | os.PathLike,
        *,
        obs_mode: str = "rgb",
        cameras: tuple[str, ...] = ("agentview",),
        chunk: int = 10,
        future_offset: int | None = 3,
        goal_window: int | None = 49,
        language_ratios: tuple[float, float, float] = (1.0, 0.0, 0.0),
        fine_kind: str = "semantic",
        need_labels: bool = False,
        seed: int = 0,
    ):
        start = time.perf_counter()
        probs = torch.tensor(check_language_ratios(language_ratios))
        if fine_kind not in FINE_KINDS:
            raise ValueError(f"fine_kind must be one of {list(FINE_KINDS)}, got {fine_kind!r}")
        self.obs_mode, self.cameras, self.chunk = obs_mode, tuple(cameras) if obs_mode == "rgb" else (), chunk
        self.future_offset, self.goal_window = future_offset, goal_window
        self.language_ratios, self.fine_kind = probs, fine_kind
        self.need_labels = need_labels or bool(probs[1:].sum() > 0)
        self.generator = torch.Generator().manual_seed(seed)
        if is_lerobot_dataset(data_dir):  # a LeRobotDataset v3: one source per task, DemoFile's interface
            self.files = [Path(data_dir)]
            sources = open_lerobot(data_dir)
        else:
            self.files = find_demo_files(data_dir)
            sources = (load(path) for path in self.files)  # opened one at a time
        self.texts: list[str] = []
        self._text_index: dict[str, int] = {}
        self.tasks: list[TaskSpec] = []
        self.render_quality: str | None = None
        self.initial_states: set[str] = set()
        """How the files' demos started: ``sampled`` (ours), ``fixed`` (ours, made before the held-out split) or
        ``official`` (LIBERO's own files, collected from sampled placements)."""
        self.num_stage_classes: int | None = None
        columns: dict[str, list[np.ndarray]] = {}
        lengths: list[int] = []
        for source in sources:
            self._load_demos(source, columns, lengths)
        frame_shapes = {a.shape[1:] for c in self.cameras for a in columns[C.CAMERA_KEYS[c]]}
        if len(frame_shapes) > 1:
            raise ValueError(f"{data_dir}: all camera frames must have one shape, got {sorted(frame_shapes)}")
        self.arrays = {k: torch.from_numpy(np.concatenate(v)) for k, v in columns.items()}
        self.demo_lengths = torch.tensor(lengths)
        starts = torch.cumsum(self.demo_lengths, 0) - self.demo_lengths
        # global index of the last step of each sample's demo, (N,)
        self.last = torch.repeat_interleave(starts + self.demo_lengths - 1, self.demo_lengths)
        self.embeddings: torch.Tensor | None = None
        self.load_seconds = time.perf_counter() - start

    # -- loading --

    def _text(self, text: str) -> int:
        if text not in self._text_index:
            self._text_index[text] = len(self.texts)
            self.texts.append(text)
        return self._text_index[text]

    def _load_demos(self, demos, columns: dict[str, list[np.ndarray]], lengths: list[int]) -> None:
        """Every demo of one source: a :class:`~mugil_envs.demos.DemoFile` or a LeRobot task (same interface)."""

        def add(key: str, value: np.ndarray) -> None:
            columns.setdefault(key, []).append(value)

        path = demos.path
        with demos:
            task = demos.task
            if task not in self.tasks:
                self.tasks.append(task)
            quality = demos.attrs.get("render_quality", "full")  # official files: LIBERO's own meshes
            if self.render_quality not in (None, quality):
                raise ValueError(f"{path}: render_quality {quality!r}, other files {self.render_quality!r}")
            self.render_quality = quality
            ours = demos.attrs.get("source") == "mugil_envs.expert"
            drawn = demos.attrs.get("initial_states")
            self.initial_states.add(drawn["source"] if isinstance(drawn, dict) else "fixed" if ours else "official")
            stored = demos.attrs.get("image_flip", "vertical")  # official files: robosuite's OpenGL order
            coarse = self._text(task.language)
            for i in range(demos.num_demos):
                group = demos.demo(i)
                t = len(group["actions"])
                add("action", group["actions"][()].astype(np.float32))
                if self.obs_mode == "state":
                    if OBJECT_STATE not in group["obs"]:
                        raise DemoFileError(
                            f"{path}: demo_{i} lacks obs/{OBJECT_STATE}: obs_mode='state' needs the env's privileged "
                            "state, which only files generated by mugil_envs.demos record (official LIBERO files "
                            "do not); train with obs_mode='rgb' on them"
                        )
                    proprio = np.concatenate([group["obs/joint_states"][()], group["robot_states"][()]], axis=1)
                    add(C.OBS_PROPRIO, proprio.astype(np.float32))
                    add(C.OBS_STATE, group["obs"][OBJECT_STATE][()].astype(np.float32))
                for camera in self.cameras:
                    frames = group["obs"][C.CAMERA_KEYS[camera]][()]
                    add(C.CAMERA_KEYS[camera], np.ascontiguousarray(flip(frames, stored)))
                add("coarse", np.full(t, coarse, np.int64))
                if self.need_labels:
                    self._add_labels(path, i, demos.labels(i) if demos.has_labels() else {}, task, coarse, t, add)
                lengths.append(t)

    def _add_labels(self, path: Path, i: int, labels: dict, task: TaskSpec, coarse: int, t: int, add) -> None:
        missing = [k for k in _LABEL_KEYS if k not in labels]
        if missing:
            raise MissingLabelsError(
                f"{path}: demo_{i} lacks the MuGIL labels {missing} (expected data/demo_i/mugil/"
                "{segment, stage_label} and the attrs fine_instructions, num_stage_classes); annotate the files with "
                "`python -m mugil_envs.annotate`, or train MDT, which needs only the coarse instruction"
            )
        segment = np.asarray(labels["segment"], np.int64)
        stage = np.asarray(labels["stage_label"], np.int64)
        fine = list(labels["fine_instructions"])
        classes = int(labels["num_stage_classes"])
        if segment.shape != (t,) or stage.shape != (t,):
            raise MissingLabelsError(
                f"{path}: demo_{i} labels must have shape ({t},), got {segment.shape}, {stage.shape}"
            )
        if segment.min() < 0 or segment.max() >= len(fine):
            raise MissingLabelsError(f"{path}: demo_{i} segment ids must index its {len(fine)} fine_instructions")
        if stage.min() < 0 or stage.max() >= classes:
            raise MissingLabelsError(
                f"{path}: demo_{i} stage_label must lie in [0, {classes}), got {stage.min()}..{stage.max()}"
            )  # noqa: E501
        if self.num_stage_classes not in (None, classes):
            raise MissingLabelsError(f"{path}: num_stage_classes {classes}, other demos {self.num_stage_classes}")
        self.num_stage_classes = classes
        if self.fine_kind == "non_semantic":
            fine = [non_semantic_instruction(task.index, j) for j in range(len(fine))]
        language = self.texts[coarse]
        fine_ids = np.array([self._text(f) for f in fine])
        both_ids = np.array([self._text(both_instruction(language, f)) for f in fine])
        add("fine", fine_ids[segment])
        add("both", both_ids[segment])
        add("stage", stage)

    # -- properties --

    @property
    def camera_size(self) -> int | None:
        """Side of the stored frames (one for all cameras), ``None`` without images."""
        return int(self.arrays[C.CAMERA_KEYS[self.cameras[0]]].shape[1]) if self.cameras else None

    @property
    def low_dim(self) -> dict[str, np.ndarray]:
        """``proprio`` and ``state`` arrays ``(N, dim)`` for fitting the normaliser (``obs_mode="state"``)."""
        return {k: self.arrays[k].numpy() for k in (C.OBS_PROPRIO, C.OBS_STATE) if k in self.arrays}

    def set_vocabulary(self, vocabulary: Vocabulary) -> None:
        """Attach the embeddings of :attr:`texts` (``vocabulary`` may list more strings after them)."""
        if vocabulary.texts[: len(self.texts)] != self.texts:
            raise ValueError("the vocabulary must start with this dataset's instruction texts, in order")
        self.embeddings = vocabulary.embeddings[: len(self.texts)].float()

    def __len__(self) -> int:
        return len(self.last)

    # -- samples --

    def __getitems__(self, indices: list[int]) -> dict[str, torch.Tensor]:
        """A whole batch, ``{key: (B, ...)}`` (see the module docstring for the keys)."""
        idx = torch.as_tensor(indices, dtype=torch.long)
        last = self.last[idx]
        rows = torch.minimum(idx[:, None] + torch.arange(self.chunk), last[:, None])
        mode = torch.multinomial(self.language_ratios, len(idx), replacement=True, generator=self.generator)
        batch = {"action": self.arrays["action"][rows], "language_mode": mode}
        language = self.arrays["coarse"][idx].clone()
        for m, name in enumerate(LANGUAGE_MODES[1:], start=1):
            if name in self.arrays:
                language = torch.where(mode == m, self.arrays[name][idx], language)
        batch["language_index"] = language
        if self.embeddings is not None:
            batch["language"] = self.embeddings[language]
        if "stage" in self.arrays:
            batch["stage"] = self.arrays["stage"][idx]
        cameras = [C.CAMERA_KEYS[c] for c in self.cameras]
        low_dim = [k for k in (C.OBS_PROPRIO, C.OBS_STATE) if k in self.arrays]
        for key in cameras + low_dim:
            batch[key] = self.arrays[key][idx]
        if self.future_offset is not None:
            future = torch.minimum(idx + self.future_offset, last)
            batch.update({FUTURE + key: self.arrays[key][future] for key in cameras})
        if self.goal_window is not None:  # the static camera (the visual goal's encoder) or the low-dim state
            offset = torch.randint(1, self.goal_window + 1, idx.shape, generator=self.generator)
            goal = torch.minimum(idx + offset, last)
            batch.update({GOAL + key: self.arrays[key][goal] for key in cameras[:1] + low_dim})
        return batch

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        """One sample (the batch of one, without its leading dimension)."""
        return {k: v[0] for k, v in self.__getitems__([index]).items()}


def collate_batch(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """``DataLoader`` ``collate_fn`` for :meth:`DemoDataset.__getitems__`, which already returns a batch."""
    return batch


class EpochBatchSampler(Sampler[list[int]]):
    """Endless shuffled batches of one process: each pass over the data is a fresh permutation, split over ranks.

    Batch ``k`` depends only on ``(seed, k)``, so training resumes exactly with ``start_batch``.

    Args:
        num_samples: dataset size N.
        batch_size: samples per batch of this process.
        seed: seed of the permutations.
        rank: this process's rank; ``world`` processes share each permutation.
        world: number of processes.
        start_batch: index of the first batch to yield.
    """

    def __init__(
        self, num_samples: int, batch_size: int, seed: int = 0, rank: int = 0, world: int = 1, start_batch: int = 0
    ):
        self.per_pass = num_samples // world // batch_size
        if self.per_pass < 1:
            raise ValueError(
                f"{num_samples} samples cannot fill one batch of {batch_size} on each of {world} processes"
            )
        self.num_samples, self.batch_size, self.seed = num_samples, batch_size, seed
        self.rank, self.world, self.start_batch = rank, world, start_batch

    def __iter__(self) -> Iterator[list[int]]:
        k = self.start_batch
        while True:
            data_pass, j = divmod(k, self.per_pass)
            generator = torch.Generator().manual_seed(self.seed + 1_000_003 * data_pass)
            perm = torch.randperm(self.num_samples, generator=generator)
            mine = perm[self.rank :: self.world]
            while j < self.per_pass:
                yield mine[j * self.batch_size : (j + 1) * self.batch_size].tolist()
                j += 1
                k += 1
