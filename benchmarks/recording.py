"""``--rerun DIR``: one rerun recording per evaluation episode (:class:`mugil_envs.viz.Recording`).

Each ``DIR/<suite>/task<k>_ep<i>.rrd`` holds the camera frames (the observation's, wrist camera
included when present, or the agentview rendered from the scene for blind and privileged agents),
the end-effector path, the stage index and latched stage flags, the instruction the agent was given
and the tracked stage's, each step's ``action`` (7) and ``proprio`` (16) as scalar series, success,
and a static ``episode`` document with what reproduces it: suite, task, episode, init state, reset
seed, step limit, language and env settings.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mugil_envs import constants as C

__all__ = ["EpisodeRerun", "RerunRecorder"]

EE_SLICE = slice(9, 12)
"""End-effector position inside ``proprio`` (see :data:`mugil_envs.constants.OBS_PROPRIO`)."""


@dataclass(frozen=True)
class RerunRecorder:
    """Picklable recorder factory for :func:`benchmarks.evaluate.evaluate` (``recorder=``).

    Attributes:
        folder: where the ``.rrd`` files go.
        frame_size: side of frames rendered for agents whose observations have none.
    """

    folder: str
    frame_size: int = 128

    def __call__(self, episode, env) -> EpisodeRerun:
        """A recorder for ``episode`` (an :class:`benchmarks.evaluate.EpisodeSpec`) in ``env``."""
        path = Path(self.folder) / episode.suite / f"task{episode.task_id}_ep{episode.episode}.rrd"
        name = f"{episode.suite} task {episode.task_id} ep {episode.episode}"
        rerun = EpisodeRerun(path, env, self.frame_size, name)
        u = env.unwrapped
        rerun.recording.log_document(
            "episode",
            {
                "suite": episode.suite,
                "task_id": episode.task_id,
                "episode": episode.episode,
                "init_state": episode.init_state,
                "seed": episode.seed,
                "env": {
                    k: getattr(u, k, None)
                    for k in ("obs_mode", "camera_size", "render_quality", "image_flip", "physics", "language_mode")
                },
                "reproduce": "env.reset(seed=seed, options={'task_id': task_id, 'init_state': init_state})",
            },
        )
        return rerun


class EpisodeRerun:
    """Logs one episode step by step into an ``.rrd`` file."""

    def __init__(self, path: Path, env, frame_size: int, name: str):
        from mugil_envs.viz import Recording

        self.env = env
        self.frame_size = frame_size
        self.recording = Recording(path, application_id="mugil-eval", name=name)

    def _frames(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        env = self.env.unwrapped
        frames = {name: env.flip_frame(obs[key]) for name, key in C.CAMERA_KEYS.items() if key in obs}  # flips undo
        if not frames:  # state observations: render the static camera for the viewer
            frames = env.scene.render(("agentview",), self.frame_size)
        return frames

    def _log(self, t: int, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        r = self.recording
        r.set_step(t)
        r.log_frames(self._frames(obs))
        r.log_ee(obs[C.OBS_PROPRIO][EE_SLICE])
        r.log_stage(info["stage"], info["stages_reached"])
        r.log_success(bool(info["is_success"]))

    def step(self, t: int, obs: dict[str, np.ndarray], info: dict[str, Any], language: str, action: np.ndarray) -> None:
        """Policy step ``t``: frame, end effector, stage, the language in force."""
        self._log(t, obs, info)
        self.recording.log_vector("action", action)
        self.recording.log_vector("proprio", obs[C.OBS_PROPRIO])
        self.recording.log_instruction(language, kind="given")
        self.recording.log_instruction(info["instruction"]["fine"], kind="stage")

    def finish(self, obs: dict[str, np.ndarray], info: dict[str, Any], record) -> None:
        """The last state, then write the file."""
        self._log(record.steps, obs, info)
        self.recording.close()
