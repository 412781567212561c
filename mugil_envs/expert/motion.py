"""The expert's hand: where the grip site is, and clipped proportional moves of it.

A move is a generator of ``(action float32 (7,), primitive, stage index)``: the OSC
controller's position and rotation actions towards a way-point, and the gripper command.
"""

from __future__ import annotations

import numpy as np

from mugil_envs.expert.geometry import down_frame, rotation_error, unit, wrap, wrap_turn

__all__ = [
    "CLOSE",
    "GAIN",
    "MAX_SPEED",
    "MAX_TURN",
    "OPEN",
    "PRESS_TILT",
    "STALL_STEPS",
    "TILT_DOWN",
    "TILT_OVER",
    "WRIST_SLACK",
    "Hand",
]

OPEN, CLOSE = -1.0, 1.0  # gripper commands
GAIN = 15.0  # action per metre of error (OSC: action 1 = 5 cm per step)
MAX_SPEED = 0.8
MAX_TURN = 0.5  # rotation action limit
# rad: a hand approaching a grasp that tilts more is turned back to pointing down; on the way
# over the object, and on a first attempt's way down to it
TILT_OVER, TILT_DOWN = 0.2, 0.1
STALL_STEPS = 8  # steps without motion after which a move gives up (see ``Hand.move``)
PRESS_TILT = 0.5  # rad: the hand's tilt when pressing a drawer shut
WRIST_SLACK = 0.25  # rad: a finger-line turn the wrist cannot make that is smaller is left undone, not gone round


class Hand:
    """The robot's grip site in an unwrapped :class:`mugil_envs.env.LiberoEnv`, and the moves that drive it.

    ``gripper`` is the last gripper command a move or hold issued.
    """

    def __init__(self, env):
        self.env = env
        self.gripper = OPEN

    @property
    def scene(self):
        """The env's current :class:`~mugil_envs.sim.scene.LiberoScene`."""
        return self.env.scene

    def eef(self) -> np.ndarray:
        """(3,) world position of the grip site."""
        scene = self.scene
        return scene.data.site_xpos[scene.base.robots[0].eef_site_id].copy()

    def frame(self) -> np.ndarray:
        """(3, 3) world frame of the grip site (columns: x along the finger line, y, z pointing)."""
        scene = self.scene
        return scene.data.site_xmat[scene.base.robots[0].eef_site_id].reshape(3, 3).copy()

    def fingers_yaw(self) -> float:
        """World yaw of the line from the right finger pad to the left one."""
        scene = self.scene
        gripper, data = scene.base.robots[0].gripper, scene.sim.data
        left, right = (data.get_geom_xpos(gripper.important_geoms[k][0]) for k in ("left_fingerpad", "right_fingerpad"))
        d = left - right
        return float(np.arctan2(d[1], d[0]))

    def move(
        self,
        target,
        yaw,
        gripper,
        primitive,
        j,
        tol=0.01,
        steps=80,
        rot=None,
        until=None,
        max_tilt=None,
        turn_tol=0.05,
        finger_line=False,
    ):
        """Way-point move; ``yaw``: finger yaw to hold, or ``rot``: a full (3, 3) target site frame.

        The fingers turn to ``yaw`` the shorter way (they are symmetric under a half turn). With
        ``finger_line`` (``yaw`` only says where the finger line lies: a grasp), they turn the longer
        way when, at the move's start, the shorter one would take the wrist joint out of its range.

        ``turn_tol`` (rad): the rotation error at which the move is done, with the position within ``tol``.
        ``max_tilt`` (rad, with ``yaw``): once the hand tilts more (after a drawer pull, or drifting
        on a long reach), it is turned back to pointing down for the rest of the move.

        Ends early once the hand, over 5 mm off, has neither moved 2 mm nor turned 2 mrad in
        ``STALL_STEPS`` steps (blocked by a fixture), or once ``until()`` holds.
        """
        self.gripper = gripper
        target = np.asarray(target, float)
        around = None  # with finger_line, where the wrist cannot turn the shorter way: the yaw the longer way
        short = wrap(yaw - self.fingers_yaw()) if yaw is not None else 0.0
        if finger_line and abs(short) > WRIST_SLACK and not self.wrist_can_turn(short):
            around = self.fingers_yaw() + short - np.pi * np.sign(short)  # decided once: no flip-flop
        trail = []  # (grip position, rotation error), to stop a move that is blocked
        for _ in range(steps):
            if until is not None and until():
                return
            error = target - self.eef()
            if max_tilt is not None and rot is None and self.frame()[2, 2] > -np.cos(max_tilt):
                rot = min((down_frame(yaw + k * np.pi) for k in (0, 1)), key=self.turn_to)
            turn = np.zeros(3)
            if rot is not None:
                turn = rotation_error(rot, self.frame())
            elif yaw is not None:
                turn[2] = wrap(yaw - self.fingers_yaw()) if around is None else wrap_turn(around - self.fingers_yaw())
            trail.append(np.concatenate([error, turn]))
            stalled = len(trail) > STALL_STEPS and np.abs(trail[-1] - trail[-1 - STALL_STEPS]).max() < 0.002
            if stalled and np.linalg.norm(error) > 0.005:  # blocked; not a fine convergence, nor a hold
                return
            if np.linalg.norm(error) < tol and np.linalg.norm(turn) < turn_tol:
                return
            action = np.zeros(7, np.float32)
            action[:3] = np.clip(error * GAIN, -MAX_SPEED, MAX_SPEED)
            action[3:6] = np.clip(2.0 * turn, -MAX_TURN, MAX_TURN)
            action[6] = gripper
            yield action, primitive, j

    def wrist_can_turn(self, turn: float) -> bool:
        """Whether the wrist can turn the fingers' yaw by ``turn`` (rad), as far as its range tells.

        The wrist is the arm's last joint, which turns the hand about its pointing axis. It cannot
        when it stands within 0.1 rad of a limit and the turn would take it past that limit. The
        other joints turn the hand too as it moves, so a wrist farther from its limits is not
        judged. With the hand far from pointing down a yaw is not a wrist turn: True.
        """
        scene = self.scene
        model, data = scene.model, scene.data
        joint = model.joint(scene.base.robots[0].robot_model.joints[-1]).id
        along = float(data.xaxis[joint][2])  # the wrist axis's vertical part: yaw turned per joint turn
        if abs(along) < 0.5:
            return True
        low, high = model.jnt_range[joint]
        q = float(data.qpos[model.jnt_qposadr[joint]])
        end = q + turn / along
        return not ((q > high - 0.1 and end > high) or (q < low + 0.1 and end < low))

    def hold(self, gripper, steps, primitive, j):
        """Keep still for ``steps`` steps with the gripper command ``gripper``."""
        self.gripper = gripper
        for _ in range(steps):
            yield np.array([0, 0, 0, 0, 0, 0, gripper], np.float32), primitive, j

    def pressing_frame(self, lead: np.ndarray) -> np.ndarray:
        """(3, 3) site frame for pressing along horizontal ``lead``.

        The hand points down, tilted by ``PRESS_TILT`` so the fingertips lead (the wrist and
        forearm trail, clear of what is above the part pressed); the finger line lies across
        ``lead``, on the side of the current one.
        """
        lead = unit([lead[0], lead[1], 0.0])
        fingers = np.array([-lead[1], lead[0], 0.0])
        fingers *= np.sign(fingers @ self.frame()[:, 0]) or 1.0
        pointing = np.array([0.0, 0.0, -np.cos(PRESS_TILT)]) + lead * np.sin(PRESS_TILT)
        return np.column_stack([fingers, np.cross(pointing, fingers), pointing])

    def turn_to(self, frame: np.ndarray) -> float:
        """The angle (rad) from the hand's site frame to ``frame`` (3, 3)."""
        return float(np.linalg.norm(rotation_error(frame, self.frame())))
