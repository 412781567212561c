"""Per-step labels from keyframes (paper Fig. 2 step 4 and the subtask-aware loss, Sec. III-D).

Keyframes ``w_0 < ... < w_{K-1} = T-1`` are segment *ends*: segment ``j`` covers the steps
``(w_{j-1}, w_j]`` (segment 0 starts at step 0), so ``l(t) = l_j`` for every step of it. This is
the paper's ``t in [w_{j-1}, w_j]`` with each shared keyframe given to the segment it ends.

Stage classes for the subtask-aware loss: the paper sets ``S = 4`` for every demonstration.
With ``K`` segments, segment ``j`` gets class ``floor(j * S / K)`` when ``K > S`` -- contiguous,
in time order, as the paper's boundaries ``b^0 < ... < b^S`` require: the 8 segments of a
two-object LIBERO-10 task map pairwise (reach+grasp, carry+place of the first object, then of
the second) -- and class ``j`` when ``K <= S`` (classes ``K .. S-1`` stay unused).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "check_keyframes",
    "first_segment_of_class",
    "keyframes_of",
    "merge_segments",
    "segment_index",
    "stage_labels",
]


def check_keyframes(keyframes, num_steps: int) -> np.ndarray:
    """Validated (K,) int32 segment ends: strictly increasing, in [0, T-1], the last T-1."""
    w = np.asarray(keyframes)
    if w.ndim != 1 or len(w) == 0 or not np.issubdtype(w.dtype, np.integer):
        raise ValueError(f"keyframes must be a non-empty 1-D list of step indices, got {w.tolist()!r}")
    if np.any(np.diff(w) <= 0) or w[0] < 0 or w[-1] != num_steps - 1:
        raise ValueError(
            f"keyframes must increase strictly from >= 0 and end at the last step {num_steps - 1}, got {w.tolist()}"
        )
    return w.astype(np.int32)


def segment_index(keyframes, num_steps: int) -> np.ndarray:
    """(T,) int16 segment index of each step: ``j`` for ``t in (w_{j-1}, w_j]``."""
    w = check_keyframes(keyframes, num_steps)
    return np.searchsorted(w, np.arange(num_steps), side="left").astype(np.int16)


def keyframes_of(segment: np.ndarray) -> np.ndarray:
    """(K,) int32 segment ends of a (T,) per-step index sequence: steps before a change, and T-1."""
    s = np.asarray(segment)
    if s.ndim != 1 or len(s) == 0:
        raise ValueError(f"expected a non-empty (T,) label sequence, got shape {s.shape}")
    return np.append(np.flatnonzero(s[1:] != s[:-1]), len(s) - 1).astype(np.int32)


def merge_segments(keyframes, instructions: list[str]) -> tuple[np.ndarray, list[str]]:
    """Join neighbouring segments that carry the same instruction.

    Args:
        keyframes: (K,) segment ends.
        instructions: K instructions, one per segment.

    Returns:
        The surviving segment ends (the end of each run of equal instructions) and their
        instructions.
    """
    w = np.asarray(keyframes, np.int32)
    if len(instructions) != len(w):
        raise ValueError(f"expected one instruction per segment ({len(w)}), got {len(instructions)}")
    keep = [j for j in range(len(w)) if j == len(w) - 1 or instructions[j] != instructions[j + 1]]
    return w[keep], [instructions[j] for j in keep]


def stage_labels(segment: np.ndarray, num_segments: int, num_classes: int = 4) -> np.ndarray:
    """(T,) int16 subtask-aware-loss class of each step, in ``[0, num_classes)`` (see module doc)."""
    if num_classes < 1 or num_segments < 1:
        raise ValueError(f"num_classes and num_segments must be >= 1, got {num_classes} and {num_segments}")
    s = np.asarray(segment, np.int64)
    if s.size and (s.min() < 0 or s.max() >= num_segments):
        raise ValueError(f"segment indices must lie in [0, {num_segments}), got [{s.min()}, {s.max()}]")
    if num_segments <= num_classes:
        return s.astype(np.int16)
    return (s * num_classes // num_segments).astype(np.int16)


def first_segment_of_class(stage_class: int, num_segments: int, num_classes: int = 4) -> int:
    """The first of the segments that :func:`stage_labels` gives class ``stage_class``.

    The inverse rule for acting on a stage head's class: with ``K > S`` segments, class ``s``
    covers segments ``ceil(s K / S) .. ceil((s + 1) K / S) - 1`` and this returns the first of
    them (``ceil(s K / S)``); with ``K <= S`` it is ``s`` itself, clipped to the last segment.
    It needs only K (the task's number of stages) and S, no simulator state.
    """
    if num_classes < 1 or num_segments < 1:
        raise ValueError(f"num_classes and num_segments must be >= 1, got {num_classes} and {num_segments}")
    if not 0 <= stage_class < num_classes:
        raise ValueError(f"stage_class must lie in [0, {num_classes}), got {stage_class}")
    if num_segments <= num_classes:
        return min(stage_class, num_segments - 1)
    return -(-stage_class * num_segments // num_classes)
