"""Rerun recordings (``.rrd`` files, no viewer spawned) of demonstrations and evaluation episodes.

Open one with ``rerun FILE.rrd`` and scrub the ``step`` timeline. Entities:

* ``camera/<name>``: the camera frames (upright);
* ``world/ee`` (the end effector at each step) and ``world/ee_path`` (its whole path, static);
* ``stage/<name>`` scalars: the current stage index (``stage/true`` for a demo's ground truth,
  ``stage/segment`` for its annotation, ``stage/index`` for an episode), ``stage/flags/<k>``
  latched stage flags, ``gripper/closed``, ``success``;
* ``instruction/<kind>`` text logs, written when the text changes (``fine``, ``true``, ...);
* ``keyframes``: one text log per keyframe, at its step.

:class:`Recording` is the reusable writer (the benchmark runner logs episodes with it);
:func:`record_demo` records one demo of a LIBERO-layout file. rerun is imported lazily.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Recording", "record_demo"]

TIMELINE = "step"


class Recording:
    """A rerun recording streamed into an ``.rrd`` file.

    Args:
        path: the ``.rrd`` file to write (its folder is created).
        application_id: rerun application id (recordings of one id share viewer layouts).
        name: recording name shown in the viewer.
        jpeg_quality: camera frames are stored as JPEG of this quality (a 128 x 128 frame takes
            about 5 kB instead of 49 kB); ``None`` stores raw pixels.

    Use as a context manager, or call :meth:`close` to write the end-effector path and flush.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        application_id: str = "mugil",
        name: str | None = None,
        jpeg_quality: int | None = 90,
    ):
        import rerun as rr

        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in [1, 100] or None, got {jpeg_quality}")
        self.jpeg_quality = jpeg_quality

        self._rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.stream = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        self.stream.save(self.path)
        if name:
            self.stream.send_recording_name(name)
        self._ee: list[np.ndarray] = []
        self._last_text: dict[str, str] = {}
        self._closed = False

    def set_step(self, t: int) -> None:
        """Log what follows at step ``t`` of the ``step`` timeline."""
        self.stream.set_time(TIMELINE, sequence=int(t))

    def log_frames(self, frames: Mapping[str, np.ndarray]) -> None:
        """Camera name -> upright (H, W, 3) uint8 frame, as ``camera/<name>``."""
        for name, frame in frames.items():
            image = self._rr.Image(np.ascontiguousarray(frame))
            self.stream.log(f"camera/{name}", image if self.jpeg_quality is None else image.compress(self.jpeg_quality))

    def log_ee(self, position: Sequence[float]) -> None:
        """The (3,) end-effector position (m), as ``world/ee``; the path is kept for :meth:`close`."""
        p = np.asarray(position, np.float32).reshape(3)
        self._ee.append(p)
        self.stream.log("world/ee", self._rr.Points3D(p[None], radii=0.01))

    def log_scalar(self, name: str, value: float) -> None:
        """One scalar time series, e.g. ``log_scalar("gripper/closed", 1)``."""
        self.stream.log(name, self._rr.Scalars(float(value)))

    def log_vector(self, name: str, values: Sequence[float]) -> None:
        """A vector as one entity of scalar series (one per component), e.g. the 7-D ``action``."""
        self.stream.log(name, self._rr.Scalars(np.asarray(values, np.float64).reshape(-1)))

    def log_document(self, name: str, data: Mapping[str, Any]) -> None:
        """Static JSON text (``rr.TextDocument``), e.g. what reproduces an episode."""
        self.stream.log(
            name, self._rr.TextDocument(json.dumps(dict(data), indent=1), media_type="text/plain"), static=True
        )

    def log_stage(self, index: int, flags: Sequence[bool] | None = None, name: str = "index") -> None:
        """The current stage index as ``stage/<name>`` and latched stage flags as ``stage/flags/<k>``."""
        self.log_scalar(f"stage/{name}", index)
        for k, flag in enumerate(flags or ()):
            self.log_scalar(f"stage/flags/{k}", bool(flag))

    def log_instruction(self, text: str, kind: str = "fine") -> None:
        """``instruction/<kind>`` text, logged only when it differs from the previous one of that kind."""
        if self._last_text.get(kind) != text:
            self.stream.log(f"instruction/{kind}", self._rr.TextLog(text))
            self._last_text[kind] = text

    def log_keyframe(self, label: str) -> None:
        """A keyframe marker at the current step (``keyframes`` text log)."""
        self.stream.log("keyframes", self._rr.TextLog(label, level="INFO"))

    def log_success(self, success: bool) -> None:
        """Episode success so far, as the ``success`` scalar."""
        self.log_scalar("success", bool(success))

    def close(self) -> None:
        """Log the end-effector path (static ``world/ee_path``) and flush the file."""
        if self._closed:
            return
        if len(self._ee) > 1:
            self.stream.log("world/ee_path", self._rr.LineStrips3D([np.stack(self._ee)]), static=True)
        self.stream.flush()
        self.stream.disconnect()
        self._closed = True

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def record_demo(demo_file, i: int, path: str | os.PathLike, segments: tuple | None = None) -> Path:
    """Record demo ``i`` of an open :class:`mugil_envs.demos.DemoFile` into ``path``.

    Args:
        demo_file: the open file (official or ours).
        i: demo index.
        path: the ``.rrd`` file to write.
        segments: ``(keyframes, instructions)`` to show; default: the file's own annotation
            (``mugil/keyframes`` and ``fine_instructions``) if it has one.

    Returns:
        ``path``. Logs both cameras, the end-effector path, the gripper state, the ground-truth
        stage and its fine instruction where the demo carries them (our files), and the
        annotated segment, instruction and keyframes.
    """
    from mugil_envs.annotate.images import upright
    from mugil_envs.demos.schema import LABEL_GROUP
    from mugil_envs.tasks.stages import plan_for

    demo = demo_file.demo(i)
    flip = demo_file.attrs.get("image_flip")
    t_steps = int(demo.attrs["num_samples"])
    cameras = {name: upright(demo["obs"][f"{name}_rgb"][()], flip) for name in ("agentview", "eye_in_hand")}
    ee = demo["obs/ee_pos"][()]
    closed = demo["actions"][:, -1] > 0
    labels = demo[LABEL_GROUP] if LABEL_GROUP in demo else None
    truth = labels["stage"][()] if labels is not None and "stage" in labels else None
    if segments is None and labels is not None and "keyframes" in labels:
        segments = (labels["keyframes"][()], demo_file.labels(i)["fine_instructions"])
    plan = plan_for(demo_file.task)
    segment, ends = None, set()
    if segments is not None:
        from mugil_envs.annotate.assign import segment_index

        keyframes, instructions = np.asarray(segments[0]), list(segments[1])
        segment = segment_index(keyframes, t_steps)
        ends = set(keyframes.tolist())
    name = f"{demo_file.task.suite} task {demo_file.task.index} {demo_file.demo_keys[i]}"
    with Recording(path, name=name) as rec:
        for t in range(t_steps):
            rec.set_step(t)
            rec.log_frames({k: v[t] for k, v in cameras.items()})
            rec.log_ee(ee[t])
            rec.log_scalar("gripper/closed", closed[t])
            rec.log_instruction(demo_file.task.language, "coarse")
            if truth is not None:
                rec.log_stage(int(truth[t]), name="true")
                rec.log_instruction(plan.instruction(int(truth[t]))["fine"], "true")
            if segment is not None:
                rec.log_stage(int(segment[t]), name="segment")
                rec.log_instruction(instructions[segment[t]], "fine")
                if t in ends:
                    rec.log_keyframe(f"keyframe {int(segment[t])}: end of '{instructions[segment[t]]}'")
    return Path(path)
