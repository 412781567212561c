"""Keyframe candidates from robot state (paper Sec. III-B, Fig. 2 step 1).

The core is the keyframe heuristic of Q-attention/C2FARM (``stepjam/ARM``
``arm/demo_loading_utils.py``), reused verbatim by PerAct and RVT and with ``stopping_delta=0.01``
by HDP: frame ``i > 0`` is a keyframe when the gripper open/closed state changes, when it is the
last frame, or when the arm is *stopped* -- every joint velocity within ``stopping_delta`` of
zero, the gripper state equal at ``i-2 .. i+1``, ``i`` not the second-to-last frame, and a
4-step refractory buffer since the previous stop expired. If the last two keyframes are
consecutive frames, the second-to-last is dropped. :func:`keypoint_discovery` is that function.

LIBERO files store no joint velocities, so :func:`joint_velocities` finite-differences
``obs/joint_states`` at the 20 Hz control rate (central differences, one-sided at the ends:
symmetric, so the pre-action observations of our files and the post-action ones of the
official files give the same velocity profile up to one step).

:func:`detect_keyframes` turns the heuristic into *segment ends* -- a gripper toggle at ``i``
ends the segment at ``i - 1``, so the toggle starts a subtask ("close the gripper ...") instead
of ending one; a stop at ``i`` ends the segment at ``i`` -- and adds two robot-state cues (each
switchable in :class:`KeyframeParams`):

* ``departures``: the last frame of every stopped run that the arm leaves again (the heuristic
  marks when the arm arrives; a grasp ends when it departs);
* ``vertical_changes``: the last frame before the end effector's vertical direction changes
  between up, level and down (vertical speed against ``vertical_speed``). Scripted and
  teleoperated arms rarely stop between "carry it above the target" and "lower it", but they
  do turn from moving level to moving down.

Candidates over-segment on purpose: the instruction generator labels each candidate segment
and :func:`mugil_envs.annotate.assign.merge_segments` joins neighbours with one instruction.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import h5py
import numpy as np

__all__ = [
    "CONTROL_HZ",
    "DEFAULT_PARAMS",
    "GRIPPER_SOURCES",
    "KeyframeParams",
    "Kinematics",
    "departures",
    "detect_keyframes",
    "gripper_closed_from_actions",
    "gripper_closed_from_state",
    "joint_velocities",
    "keypoint_discovery",
    "vertical_changes",
]

CONTROL_HZ = 20.0
"""LIBERO's control frequency (``control_freq = 20`` in ``create_dataset.py``)."""

GRIPPER_SOURCES = ("action", "state")


@dataclass(frozen=True)
class KeyframeParams:
    """Thresholds of keyframe detection (defaults documented per field).

    Attributes:
        stopping_delta: rad/s; a frame is stopped when every joint speed is at most this. 0.1 is
            the ARM/PerAct/RVT default (0.005 rad per 20 Hz step), HDP uses 0.01.
        refractory: frames after a stop keyframe during which no stop keyframe fires (ARM: 4).
        hz: control frequency of the demonstration, for the finite differences.
        gripper_source: ``"action"``: closed when the commanded gripper action is > 0 (LIBERO's
            -1 open / +1 close; exact timing in both observation conventions); ``"state"``: from
            the finger gap in ``obs/gripper_states`` (lags the command by a few frames, as
            RLBench's state does in ARM).
        gripper_margin: m; with ``gripper_source="state"``, closed once the gap is this far below
            the demo's open gap, open again above half of it (hysteresis).
        departures: add the last frame of each stopped run as a candidate.
        vertical_changes: add changes of the end effector's vertical direction as candidates.
        vertical_speed: m/s; vertical end-effector speed below this counts as level (0.02 m/s is
            1 mm per step).
    """

    stopping_delta: float = 0.1
    refractory: int = 4
    hz: float = CONTROL_HZ
    gripper_source: str = "action"
    gripper_margin: float = 0.004
    departures: bool = True
    vertical_changes: bool = True
    vertical_speed: float = 0.02

    def __post_init__(self):
        if self.stopping_delta <= 0 or self.hz <= 0 or self.vertical_speed <= 0 or self.gripper_margin <= 0:
            raise ValueError(
                "stopping_delta, hz, vertical_speed and gripper_margin must be positive, got "
                f"{self.stopping_delta}, {self.hz}, {self.vertical_speed}, {self.gripper_margin}"
            )
        if self.refractory < 0:
            raise ValueError(f"refractory must be >= 0 frames, got {self.refractory}")
        if self.gripper_source not in GRIPPER_SOURCES:
            raise ValueError(f"gripper_source must be one of {GRIPPER_SOURCES}, got {self.gripper_source!r}")

    def to_dict(self) -> dict:
        """JSON-able copy (recorded in the annotated file)."""
        return asdict(self)


DEFAULT_PARAMS = KeyframeParams()


def joint_velocities(joint_states: np.ndarray, hz: float = CONTROL_HZ) -> np.ndarray:
    """Finite-difference joint velocities.

    Args:
        joint_states: (T, J) joint positions (rad) sampled at ``hz``.
        hz: sampling frequency.

    Returns:
        (T, J) velocities in rad/s: central differences, one-sided at the first and last frame.
    """
    q = np.asarray(joint_states, np.float64)
    if q.ndim != 2 or q.shape[0] < 2:
        raise ValueError(f"joint_states must be (T, J) with T >= 2, got shape {q.shape}")
    return np.gradient(q, 1.0 / hz, axis=0)


def gripper_closed_from_actions(actions: np.ndarray) -> np.ndarray:
    """(T,) bool: the commanded gripper action (last column of (T, 7) ``actions``) is "close" (> 0)."""
    a = np.asarray(actions)
    if a.ndim != 2 or a.shape[1] < 1:
        raise ValueError(f"actions must be (T, D) with the gripper command last, got shape {a.shape}")
    return a[:, -1] > 0


def gripper_closed_from_state(gripper_states: np.ndarray, margin: float = 0.004) -> np.ndarray:
    """(T,) bool from (T, 2) finger joint positions, with hysteresis.

    The gap ``q[0] - q[1]`` of the demo's open gripper is its 95th percentile; the gripper is
    closed once the gap falls ``margin`` below it and open again when it is back within
    ``margin / 2`` (an object in the hand stops the fingers early, so no absolute width works).
    """
    g = np.asarray(gripper_states, np.float64)
    if g.ndim != 2 or g.shape[1] != 2:
        raise ValueError(f"gripper_states must be (T, 2) finger positions, got shape {g.shape}")
    gap = g[:, 0] - g[:, 1]
    open_gap = np.percentile(gap, 95)
    closed = np.zeros(len(gap), bool)
    state = False
    for t, value in enumerate(gap):
        if not state and value < open_gap - margin:
            state = True
        elif state and value > open_gap - margin / 2:
            state = False
        closed[t] = state
    return closed


def keypoint_discovery(
    velocities: np.ndarray, gripper_open: np.ndarray, stopping_delta: float = 0.1, refractory: int = 4
) -> list[int]:
    """The ARM/PerAct keyframe heuristic (``keypoint_discovery(demo, stopping_delta)``).

    One deliberate fix: ARM reads ``gripper_open[i - 2]`` at ``i = 0, 1``, which Python wraps to
    the end of the episode; here indices are clamped at 0.

    Args:
        velocities: (T, J) joint velocities.
        gripper_open: (T,) gripper open state per frame.
        stopping_delta: a frame is stopped when ``|v| <= stopping_delta`` for every joint.
        refractory: frames after a stop during which no stop fires (ARM's ``stopped_buffer``).

    Returns:
        Keyframe indices in increasing order (ARM's convention: a gripper change is the first
        frame with the new state); the last frame is always included.
    """
    v = np.asarray(velocities)
    g = np.asarray(gripper_open, bool)
    n = len(v)
    if v.ndim != 2 or g.shape != (n,) or n < 1:
        raise ValueError(f"velocities must be (T, J) and gripper_open (T,), got {v.shape} and {g.shape}")
    keyframes: list[int] = []
    previous = g[0]
    buffer = 0
    for i in range(n):
        stopped = _is_stopped(v, g, i, buffer, stopping_delta)
        buffer = refractory if stopped else buffer - 1
        last = i == n - 1
        if i != 0 and (g[i] != previous or last or stopped):
            keyframes.append(i)
        previous = g[i]
    if len(keyframes) > 1 and keyframes[-1] - 1 == keyframes[-2]:
        keyframes.pop(-2)
    return keyframes


def _is_stopped(v: np.ndarray, g: np.ndarray, i: int, buffer: int, delta: float) -> bool:
    n = len(v)
    if i >= n - 2:  # ARM: "not the second-to-last frame", and the gripper window needs i + 1
        return False
    before, before2 = g[max(i - 1, 0)], g[max(i - 2, 0)]
    gripper_steady = g[i] == g[i + 1] and g[i] == before and before2 == before
    small = bool(np.all(np.abs(v[i]) <= delta))
    return buffer <= 0 and small and gripper_steady


def departures(speed: np.ndarray, delta: float) -> list[int]:
    """Last frame of each run of stopped frames (``speed <= delta``) that motion follows."""
    still = np.asarray(speed) <= delta
    return [int(t) for t in np.flatnonzero(still[:-1] & ~still[1:])]


def vertical_changes(height: np.ndarray, hz: float, vertical_speed: float) -> list[int]:
    """The last frame before the end effector's vertical direction changes.

    Args:
        height: (T,) end-effector z (m).
        hz: sampling frequency.
        vertical_speed: m/s; slower vertical motion is level.

    Returns:
        Frames ``t - 1`` for every ``t > 0`` whose direction (up, down, or level within
        ``vertical_speed``) differs from frame ``t - 1``'s: the end of "move level above the
        target" before "lower it", of "lower" before "retreat", of a retreat before moving on.
    """
    z = np.asarray(height, np.float64)
    if len(z) < 2:
        return []
    vz = np.gradient(z) * hz
    direction = np.where(vz > vertical_speed, 1, np.where(vz < -vertical_speed, -1, 0))
    return [int(t) for t in np.flatnonzero(direction[1:] != direction[:-1])]


@dataclass(frozen=True)
class Kinematics:
    """Per-step robot-state signals of one demo.

    Attributes:
        speed: (T,) max absolute joint velocity, rad/s.
        closed: (T,) gripper closed.
        ee_pos: (T, 3) end-effector position, m.
        vz: (T,) end-effector vertical velocity, m/s.
        velocities: (T, 7) joint velocities, rad/s.
    """

    speed: np.ndarray
    closed: np.ndarray
    ee_pos: np.ndarray
    vz: np.ndarray
    velocities: np.ndarray

    @property
    def num_steps(self) -> int:
        """T."""
        return len(self.speed)

    @classmethod
    def from_arrays(
        cls,
        joint_states: np.ndarray,
        ee_pos: np.ndarray,
        closed: np.ndarray,
        params: KeyframeParams = DEFAULT_PARAMS,
    ) -> Kinematics:
        """From (T, 7) joint positions, (T, 3) end-effector positions and (T,) gripper closed."""
        velocities = joint_velocities(joint_states, params.hz)
        ee = np.asarray(ee_pos, np.float64)
        closed = np.asarray(closed, bool)
        if ee.shape != (len(velocities), 3) or closed.shape != (len(velocities),):
            raise ValueError(
                f"expected ee_pos (T, 3) and closed (T,) with T = {len(velocities)}, got {ee.shape} and {closed.shape}"
            )
        vz = np.gradient(ee[:, 2]) * params.hz
        return cls(np.abs(velocities).max(axis=1), closed, ee, vz, velocities)

    @classmethod
    def from_demo(cls, demo: h5py.Group, params: KeyframeParams = DEFAULT_PARAMS) -> Kinematics:
        """From a LIBERO-layout ``data/demo_i`` group (official or ours)."""
        obs = demo["obs"]
        if params.gripper_source == "action":
            closed = gripper_closed_from_actions(demo["actions"][()])
        else:
            closed = gripper_closed_from_state(obs["gripper_states"][()], params.gripper_margin)
        return cls.from_arrays(obs["joint_states"][()], obs["ee_pos"][()], closed, params)


def detect_keyframes(kinematics: Kinematics, params: KeyframeParams = DEFAULT_PARAMS) -> np.ndarray:
    """Candidate segment ends of one demo.

    Args:
        kinematics: the demo's signals.
        params: thresholds and which extra cues to add.

    Returns:
        (K,) int32 strictly increasing segment ends in [0, T-1]; the last is T-1. Segment j
        covers the steps ``(w[j-1], w[j]]`` (segment 0 starts at step 0).
    """
    k = kinematics
    t = k.num_steps
    arm = keypoint_discovery(k.velocities, ~k.closed, params.stopping_delta, params.refractory)
    ends = {i - 1 if k.closed[i] != k.closed[i - 1] else i for i in arm}
    if params.departures:
        ends.update(departures(k.speed, params.stopping_delta))
    if params.vertical_changes:
        ends.update(vertical_changes(k.ee_pos[:, 2], params.hz, params.vertical_speed))
    ends.add(t - 1)
    return np.array(sorted(e for e in ends if 0 <= e < t), np.int32)
