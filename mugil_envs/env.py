"""``LiberoEnv``: one LIBERO suite as a gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mugil_envs import constants as C
from mugil_envs.frames import flip
from mugil_envs.tasks.bddl import load_problem
from mugil_envs.tasks.premises import failing_premises
from mugil_envs.tasks.stages import plan_for
from mugil_envs.tasks.suites import TaskSpec, check_index, get_task, suite_tasks

__all__ = ["SAMPLED", "LiberoEnv"]

_RESET_OPTIONS = frozenset({"task_id", "init_state"})
SAMPLED = "sampled"
"""``init_state`` reset option: a fresh scene from LIBERO's placement samplers instead of a fixed init state."""


class LiberoEnv(gym.Env):
    """A LIBERO suite (10 or 90 tasks, 50 fixed init states each) as a gymnasium env.

    ## Description
    Language-conditioned tabletop manipulation with a Franka Panda, simulated by LIBERO
    (robosuite 1.4 + MuJoCo). One env id per suite; the task and init state are chosen at
    ``reset``.

    ## Action Space
    ``Box(-1, 1, (7,), float32)``: OSC_POSE deltas ``dx, dy, dz`` (5 cm per unit) and
    ``dax, day, daz`` (0.5 rad per unit, world frame), then the gripper (-1 open, +1 close).
    Values outside [-1, 1] are clipped (as robosuite does); NaN/inf or a wrong shape or
    dtype raises ``ValueError``.

    ## Observation Space
    ``Dict`` with ``agentview_rgb`` (uint8 H x W x 3, upright, i.e. the official HDF5 frames
    flipped vertically; see ``image_flip``), optional ``eye_in_hand_rgb``, ``proprio``
    (float32 16: joint pos 7, gripper qpos 2, eef pos 3, eef quat xyzw 4) and, for
    ``obs_mode`` with ``state``, privileged ``state`` (float32 ``STATE_DIM``: per movable
    object pos + quat xyzw, then fixture joint positions, zero padded).

    ## Rewards
    ``reward_mode="sparse"`` (default): 1.0 on a step where the task's BDDL goal holds, else
    0.0. ``"stages"``: the ordered stage progress in [0, 1] (1.0 on success), for RL.

    ## Starting State
    ``reset(seed, options={"task_id": k, "init_state": j})`` loads LIBERO's fixed init state
    ``j`` of task ``k``; missing options are drawn from the seed. ``init_state="sampled"``
    instead keeps the scene LIBERO's placement samplers draw from the task's BDDL regions with
    the seed (how LIBERO's own demonstrations start; training data comes from these, the fixed
    init states are held out for evaluation). LIBERO places fixtures with
    the process-global NumPy RNG at every reset, so it is seeded from the env's own RNG right
    before (and restored after): same seed and options give the same episode. Objects spawn
    in the air, so ``settle_steps`` open-gripper no-ops follow; they are not counted.

    ## Episode End
    Terminates on success when ``terminate_on_success``; truncation is ``TimeLimit``'s
    (registered per suite: Spatial 220, Object 280, Goal 300, 10: 520, 90: 400).

    ## Info
    ``task_id, task_name, suite, init_state, is_success``; the subtask stage fields
    ``stage`` (ordered prefix depth: index of the first stage not yet completed in order),
    ``stage_name``, ``num_stages``, ``stages_reached`` (latched per-stage flags, any order),
    ``stage_progress`` (``stage / num_stages``), ``instruction`` (``{"coarse", "fine", "both",
    "non_semantic"}`` for the current stage), and ``language`` = ``instruction[language_mode]``.
    ``reset`` adds ``premise_ok``: whether the task's BDDL ``:init`` atoms hold after settling
    (:mod:`mugil_envs.tasks.premises`; ``False`` flags a scene the physics broke, e.g. an object that
    slid off its support). ``sim_stable``, in every info, is ``False`` from the step at which MuJoCo
    found the simulation unstable (a NaN or huge position, velocity or acceleration, settling
    included) and reset its state: every body then stands at the model's origin pose, and the
    episode says nothing about the policy.

    ## Arguments
    suite: ``"LIBERO-Goal" | "LIBERO-Object" | "LIBERO-Spatial" | "LIBERO-10" | "LIBERO-90"``.
    task_id: fix the task for resets without a ``task_id`` option (default: drawn).
    obs_mode: ``"rgb" | "state" | "rgb+state"``.
    cameras: subset of ``("agentview", "eye_in_hand")`` rendered in rgb modes.
    camera_size: square frame side in pixels.
    render_quality: ``"full"`` (LIBERO's meshes) or ``"fast"`` (decimated visual meshes, several
        times faster on CPU; fidelity in ``docs/rendering.md``). Datasets record theirs; evaluate with it.
    physics: ``"exact"`` (default: LIBERO's control loop without robosuite's Python overhead,
        bit-identical trajectories, :mod:`mugil_envs.sim.control`) or ``"robosuite"`` (its own loop).
    image_flip: ``"none" | "vertical" | "horizontal"`` applied to upright frames
        (``vertical`` matches official LIBERO files, ``horizontal`` OpenVLA/OFT/lerobot).
    settle_steps: open-gripper no-ops after loading the init state.
    terminate_on_success: end the episode on the first successful step.
    language_mode: ``"coarse" | "fine" | "both" | "non_semantic"``, which instruction
        ``info["language"]`` carries.
    reward_mode: ``"sparse" | "stages"``.

    ## Version History
    * v0: initial release (``env_version`` 0 in result files), with subtask stages.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    env_version = 0

    def __init__(
        self,
        suite: str,
        task_id: int | None = None,
        obs_mode: str = "rgb",
        cameras: tuple[str, ...] = ("agentview",),
        camera_size: int = 128,
        render_quality: str = "full",
        physics: str = "exact",
        image_flip: str = "none",
        settle_steps: int = 10,
        terminate_on_success: bool = True,
        language_mode: str = "coarse",
        reward_mode: str = "sparse",
        render_mode: str | None = None,
    ):
        self.tasks = suite_tasks(suite)
        self.suite = suite
        self._fixed_task = None if task_id is None else check_index("task_id", task_id, len(self.tasks), suite)
        self.obs_mode = _choice("obs_mode", obs_mode, C.OBS_MODES)
        self.render_quality = _choice("render_quality", render_quality, C.RENDER_QUALITIES)
        self.physics = _choice("physics", physics, C.PHYSICS_MODES)
        self.image_flip = _choice("image_flip", image_flip, C.IMAGE_FLIPS)
        self.language_mode = _choice("language_mode", language_mode, C.LANGUAGE_MODES)
        self.reward_mode = _choice("reward_mode", reward_mode, C.REWARD_MODES)
        self.cameras = tuple(cameras) if "rgb" in obs_mode else ()
        for camera in self.cameras:
            _choice("camera", camera, tuple(C.CAMERA_KEYS))
        if "rgb" in obs_mode and not self.cameras:
            raise ValueError(f"obs_mode={obs_mode!r} needs at least one camera, got cameras={cameras!r}")
        if not isinstance(camera_size, int) or camera_size <= 0:
            raise ValueError(f"camera_size must be a positive int, got {camera_size!r}")
        if not isinstance(settle_steps, int) or settle_steps < 0:
            raise ValueError(f"settle_steps must be a non-negative int, got {settle_steps!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.camera_size = camera_size
        self.settle_steps = settle_steps
        self.terminate_on_success = terminate_on_success
        self.render_mode = render_mode

        self.action_space = spaces.Box(-1.0, 1.0, (C.ACTION_DIM,), np.float32)
        obs_spaces: dict[str, spaces.Space] = {
            C.CAMERA_KEYS[c]: spaces.Box(0, 255, (camera_size, camera_size, 3), np.uint8) for c in self.cameras
        }
        obs_spaces[C.OBS_PROPRIO] = spaces.Box(-np.inf, np.inf, (C.PROPRIO_DIM,), np.float32)
        if "state" in obs_mode:
            obs_spaces[C.OBS_STATE] = spaces.Box(-np.inf, np.inf, (C.STATE_DIM,), np.float32)
        self.observation_space = spaces.Dict(obs_spaces)

        self.render_frames = True
        """``False``: :meth:`step` leaves its observation's camera frames unrendered (zero-filled), for wrappers that
        discard those observations (:class:`mugil_envs.wrappers.ActionChunk`); success, stages and the state are
        still computed every step."""
        self.frames_rendered = 0
        """How many observations had their camera frames rendered (a counter for benchmarks and tests)."""
        self._scene = None  # the LIBERO simulation, built lazily in the process that steps it
        self._tracker = None
        self._task_id: int | None = None
        self._init_state: int | str | None = None
        self._placement_state: np.ndarray | None = None
        self._unstable_before = 0  # the scene's instability resets when the episode began
        self._success = False

    @property
    def task(self) -> TaskSpec:
        """The current task (the fixed or first task before any reset)."""
        return get_task(self.suite, self._task_id if self._task_id is not None else self._fixed_task or 0)

    @property
    def scene(self):
        """The current task's :class:`~mugil_envs.sim.scene.LiberoScene` (``None`` before the first reset)."""
        return self._scene

    @property
    def tracker(self):
        """The current task's :class:`~mugil_envs.tasks.tracker.StageTracker` (``None`` before the first reset)."""
        return self._tracker

    @property
    def plan(self):
        """The current task's :class:`~mugil_envs.tasks.stages.StagePlan` (its stages and their instructions)."""
        return plan_for(self.task)

    @property
    def placement_state(self) -> np.ndarray | None:
        """The flat ``[time, qpos, qvel]`` state of the last reset *before* settling: the scene as placed."""
        return self._placement_state

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Load an init state of a task; see the class docstring."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - _RESET_OPTIONS
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; expected a subset of {sorted(_RESET_OPTIONS)}")
        task_id = options.get("task_id", self._fixed_task)
        if task_id is None:
            task_id = int(self.np_random.integers(len(self.tasks)))
        task = get_task(self.suite, task_id)
        init_state = options.get("init_state")
        if init_state is None and not task.num_init_states:
            raise ValueError(
                f"{self.suite} task {task.index} has no fixed init states yet: pass "
                "options={'init_state': 'sampled'}, or make them with python -m mugil_envs.tasks.add "
                "(docs/adding-a-task.md)"
            )
        if init_state is None:
            init_state = int(self.np_random.integers(task.num_init_states))
        if init_state != SAMPLED:
            init_state = check_index(
                "init_state", init_state, task.num_init_states, f"{self.suite} task {task.index} (or 'sampled')"
            )
        placement_seed = int(self.np_random.integers(2**31))

        scene = self._scene_for(task)
        scene.reset(None if init_state == SAMPLED else init_state, placement_seed)
        self._placement_state = scene.flat_state()
        self._unstable_before = scene.instability_resets()
        for _ in range(self.settle_steps):
            scene.step(np.asarray(C.OPEN_GRIPPER_NOOP))
        self._task_id, self._init_state = task.index, init_state
        self._success = scene.is_success()
        self._tracker.reset()
        self._tracker.update(success=self._success)
        premise_ok = not failing_premises(scene, load_problem(task))
        return self._observation(), {**self._info(), "premise_ok": premise_ok}

    def step(self, action):
        """Apply one 20 Hz control step; returns ``obs, reward, terminated, truncated, info``."""
        if self._scene is None or self._task_id is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        self._scene.step(_check_action(action))
        self._success = self._scene.is_success()
        self._tracker.update(success=self._success)
        if self.reward_mode == "stages":
            reward = 1.0 if self._success else self._tracker.progress
        else:
            reward = 1.0 if self._success else 0.0
        terminated = self._success and self.terminate_on_success
        return self._observation(self.render_frames), reward, terminated, False, self._info()

    def observation(self) -> dict[str, np.ndarray]:
        """The observation of the current state, frames rendered (what :meth:`step` would have returned)."""
        if self._scene is None:
            raise gym.error.ResetNeeded("call reset() before observation()")
        return self._observation()

    def render(self):
        """The agentview frame (``render_mode="rgb_array"``) at ``camera_size``."""
        if self.render_mode != "rgb_array" or self._scene is None:
            return None
        return self.flip_frame(self._scene.render(("agentview",), self.camera_size)["agentview"])

    def close(self):
        """Free the simulation and its GL context."""
        if self._scene is not None:
            self._scene.close()
            self._scene, self._tracker = None, None

    def _scene_for(self, task: TaskSpec):
        if self._scene is not None and self._scene.task == task:
            return self._scene
        self.close()
        from mugil_envs.sim.gl import gl_error, is_gl_failure

        try:  # imports robosuite and MuJoCo, which loads the MUJOCO_GL backend: keep it out of registration
            from mugil_envs.sim.scene import LiberoScene
        except (ImportError, RuntimeError) as error:
            raise (gl_error(error) if is_gl_failure(error) else error) from error
        from mugil_envs.tasks.tracker import StageTracker

        self._scene = LiberoScene(task, render_quality=self.render_quality, physics=self.physics)
        self._tracker = StageTracker(plan_for(task), self._scene)
        return self._scene

    def _observation(self, frames: bool = True) -> dict[str, np.ndarray]:
        obs = {}
        if self.cameras and frames:
            self.frames_rendered += 1
            for camera, frame in self._scene.render(self.cameras, self.camera_size).items():
                obs[C.CAMERA_KEYS[camera]] = self.flip_frame(frame)
        elif self.cameras:  # unrendered: zeros (a fresh array each time, as every observation is)
            for camera in self.cameras:
                obs[C.CAMERA_KEYS[camera]] = np.zeros((self.camera_size, self.camera_size, 3), np.uint8)
        obs[C.OBS_PROPRIO] = self._scene.proprio()
        if "state" in self.obs_mode:
            obs[C.OBS_STATE] = self._scene.privileged_state()
        return obs

    def flip_frame(self, frame: np.ndarray) -> np.ndarray:
        """An upright frame flipped as the env's ``image_flip`` says (as every returned frame is), and back."""
        return frame if self.image_flip == "none" else np.ascontiguousarray(flip(frame, self.image_flip))

    def _info(self) -> dict[str, Any]:
        task = self.task
        stages = self._tracker.info()
        return {
            "task_id": task.index,
            "task_name": task.name,
            "suite": self.suite,
            "init_state": self._init_state,
            "language": stages["instruction"][self.language_mode],
            "is_success": self._success,
            "sim_stable": self._scene.instability_resets() <= self._unstable_before,
            **stages,
        }


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    return value


def _check_action(action: Any) -> np.ndarray:
    array = np.asarray(action)
    if array.shape != (C.ACTION_DIM,):
        raise ValueError(f"action must have shape ({C.ACTION_DIM},), got shape {array.shape}")
    if array.dtype.kind not in "fiu":
        raise ValueError(f"action must be a real-valued float or int array, got dtype {array.dtype}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return np.clip(array.astype(np.float64), -1.0, 1.0)
