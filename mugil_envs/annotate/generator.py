"""The instruction-generator interface (paper Fig. 2 step 2): one fine instruction per segment.

A generator receives a :class:`SegmentRequest` -- the task (coarse instruction, BDDL goal),
the candidate segment ends, the demo's robot-state signals and the agentview frame at each
keyframe -- and returns one instruction per segment. The pipeline then joins neighbouring
segments with equal instructions. Two implementations: ``"template"`` (offline, from the BDDL
goal and the gripper events, :mod:`mugil_envs.annotate.template`) and ``"openai"`` (an
OpenAI-compatible chat endpoint, :mod:`mugil_envs.annotate.chat`); :mod:`mugil_envs.annotate.factory` makes one by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mugil_envs.annotate.keyframes import KeyframeParams, Kinematics
from mugil_envs.tasks.suites import TaskSpec

__all__ = ["InstructionGenerator", "SegmentRequest"]


@dataclass(frozen=True)
class SegmentRequest:
    """What a generator sees of one demo.

    Attributes:
        task: the demo's task (``task.language`` is the coarse instruction).
        keyframes: (K,) candidate segment ends; segment j covers ``(w[j-1], w[j]]``.
        kinematics: per-step robot-state signals (T steps).
        params: the thresholds the keyframes were detected with.
        frames: (K, H, W, 3) upright agentview frame at each keyframe, or ``None``.
    """

    task: TaskSpec
    keyframes: np.ndarray
    kinematics: Kinematics
    params: KeyframeParams
    frames: np.ndarray | None = None

    @property
    def num_segments(self) -> int:
        """K."""
        return len(self.keyframes)

    def bounds(self, j: int) -> tuple[int, int]:
        """First and last step of segment ``j`` (inclusive)."""
        return (0 if j == 0 else int(self.keyframes[j - 1]) + 1), int(self.keyframes[j])

    def events(self, j: int) -> dict:
        """Gripper state and end-effector motion of segment ``j``.

        Returns:
            ``{"start", "end", "closed_at_start", "closed_at_end", "gripper_event", "ee_delta"}``;
            ``gripper_event`` is ``"closes"``/``"opens"`` when the gripper toggles at the
            segment's first step, else ``None``; ``ee_delta`` the (3,) displacement in m.
        """
        start, end = self.bounds(j)
        closed = self.kinematics.closed
        event = None
        if start > 0 and closed[start] != closed[start - 1]:
            event = "closes" if closed[start] else "opens"
        return {
            "start": start,
            "end": end,
            "closed_at_start": bool(closed[start]),
            "closed_at_end": bool(closed[end]),
            "gripper_event": event,
            "ee_delta": self.kinematics.ee_pos[end] - self.kinematics.ee_pos[max(start - 1, 0)],
        }


class InstructionGenerator(Protocol):
    """Returns one fine instruction per segment of a request.

    Attributes:
        name: recorded as ``annotation_generator``.
        uses_frames: whether :attr:`SegmentRequest.frames` must be filled (images cost reads).
    """

    name: str
    uses_frames: bool

    def generate(self, request: SegmentRequest) -> list[str]:
        """K instructions for the K segments of ``request``."""
        ...
