"""Acting on things without lifting them: pushing an object, turning knobs, drawers and doors."""

from __future__ import annotations

import numpy as np

from mugil_envs.expert.geometry import (
    GRIPPER_REACH,
    body_geometry,
    down_frame,
    geom_points,
    object_geometry,
    open_end,
    top_on_path,
    yaw_across,
)
from mugil_envs.expert.motion import CLOSE, OPEN, Hand
from mugil_envs.tasks.stages import Stage

__all__ = ["Articulated"]


class Articulated:
    """The push stages and the fixture stages (open, close, turn on/off) of one episode, driving ``hand``."""

    def __init__(self, env, hand: Hand):
        self.env = env
        self.hand = hand

    @property
    def scene(self):
        """The env's current :class:`~mugil_envs.sim.scene.LiberoScene`."""
        return self.env.scene

    def push(self, s: Stage, j: int):
        """Closed fingers behind the object, then advance it towards the target, re-aiming every few steps."""
        hand = self.hand
        g = object_geometry(self.scene, s.obj)
        goal = self.scene.sim.data.get_site_xpos(s.target)[:2]
        radius, z = float(np.max(g.half[:2])), float(g.centre[2] - g.half[2]) + 0.008  # low: do not tip it
        direction = (goal - g.centre[:2]) / (np.linalg.norm(goal - g.centre[:2]) + 1e-9)
        start = g.centre[:2] - direction * (radius + 0.03)
        yaw = yaw_across(direction)  # fingers across the push: a paddle
        yield from hand.move(np.array([*start, z + 0.08]), yaw, CLOSE, "approach", j, tol=0.02)
        yield from hand.move(np.array([*start, z]), yaw, CLOSE, "approach", j, tol=0.01, steps=40)
        for _ in range(40):
            if self.env.tracker.goal_holds(s):
                break
            centre = object_geometry(self.scene, s.obj).centre[:2]
            error = goal - centre
            direction = error / (np.linalg.norm(error) + 1e-9)
            yaw = yaw_across(direction)
            target = centre - direction * (radius + 0.005) + direction * min(0.04, float(np.linalg.norm(error)))
            yield from hand.move(np.array([*target, z]), yaw, CLOSE, "push", j + 1, tol=0.005, steps=8)
        yield from hand.move(hand.eef() + [0, 0, 0.1], None, CLOSE, "retreat", j + 1, tol=0.02, steps=30)

    def articulate(self, s: Stage, j: int):
        """Act on the part of fixture ``s.obj`` that its joint moves: a drawer, a knob or a door."""
        scene = self.scene
        model, data = scene.model, scene.data
        body = self.env.tracker.moving_body(s.obj)
        joint = next(int(i) for i in range(model.njnt) if model.jnt_bodyid[i] == body)
        g = body_geometry(scene, body)
        anchor, axis = data.xanchor[joint].copy(), data.xaxis[joint].copy()
        if model.jnt_type[joint] == 2 and s.kind == "open":
            yield from self.pull_drawer(s, j, body, joint)
        elif model.jnt_type[joint] == 2:
            yield from self.push_drawer(s, j, body, joint)
        elif abs(axis[2]) > 0.9 and np.linalg.norm((g.centre - anchor)[:2]) < 0.03 and g.half[:2].max() < 0.07:  # knob
            yield from self.turn_knob(s, j, body, joint)
        else:
            yield from self.swing_door(s, j, body, joint)

    def swing_door(self, s: Stage, j: int, body: int, joint: int):
        """Push a hinged door at its far edge along the arc, re-aiming at the edge as it swings.

        The hand is tilted, fingertips leading, so it clears the frame above the door as it shuts.
        """
        hand, scene = self.hand, self.scene
        model, data = scene.model, scene.data
        geoms = scene.collision_geoms(body)
        far = open_end(model, joint)
        turn = np.sign(far) * (1.0 if s.kind == "open" else -1.0)  # about the joint axis

        def edge() -> tuple[np.ndarray, np.ndarray]:
            points = np.concatenate([geom_points(model, data, g) for g in geoms])
            anchor, axis = data.xanchor[joint], data.xaxis[joint]
            radial = points - anchor
            radial -= np.outer(radial @ axis, axis)
            r = radial[int(np.argmax(np.linalg.norm(radial, axis=1)))]
            tangent = np.cross(axis, r / np.linalg.norm(r)) * turn
            point = anchor + r * (1 - 0.03 / np.linalg.norm(r))
            return np.array([*point[:2], points[:, 2].mean()]), tangent

        point, tangent = edge()
        start = point - tangent * 0.05
        top = max(float(geom_points(model, data, g)[:, 2].max()) for g in geoms)
        high = max(start[2] + 0.08, top + 0.04, hand.eef()[2])  # over the door, not through it
        yield from hand.move(np.array([*start[:2], high]), yaw_across(tangent), CLOSE, "approach", j, tol=0.02)
        yield from hand.move(start, None, CLOSE, "approach", j, tol=0.01, steps=40, rot=hand.pressing_frame(tangent))
        for _ in range(25):
            if self.env.tracker.goal_holds(s):
                break
            point, tangent = edge()
            rot = hand.pressing_frame(tangent)
            yield from hand.move(point + tangent * 0.03, None, CLOSE, "press", j + 1, steps=8, rot=rot)
        yield from hand.move(hand.eef() - tangent * 0.05 + [0, 0, 0.05], None, OPEN, "retreat", j + 1, steps=30)

    def turn_knob(self, s: Stage, j: int, body: int, joint: int):
        """Pinch the knob's handle bar across its width, then turn the wrist about the knob's axis."""
        hand, scene = self.hand, self.scene
        model, data = scene.model, scene.data
        parts = [geom_points(model, data, g) for g in scene.collision_geoms(body, descendants=False)]
        top = max(float(p[:, 2].max()) for p in parts)
        bar = np.concatenate([p for p in parts if p[:, 2].max() > top - 0.02])  # the handle above the base
        flat = bar[:, :2] - bar[:, :2].mean(0)
        long = np.linalg.eigh(flat.T @ flat)[1][:, -1]
        yaw = yaw_across(long)  # fingers across the bar
        grip = np.array([*data.xanchor[joint][:2], top - 0.02])
        sign = 1.0 if s.kind == "turn_on" else -1.0
        sign *= np.sign(data.xaxis[joint][2])  # the hand turns about +z
        over = top_on_path(self.scene, hand.eef()[:2], grip[:2], np.full(2, GRIPPER_REACH), skip="")
        if over + 0.03 > grip[2] + 0.08:  # across over what stands on the way (a pot on the stove), then down
            high = max(over + 0.03, hand.eef()[2])
            if high > hand.eef()[2] + 0.01:
                yield from hand.move(np.array([*hand.eef()[:2], high]), None, OPEN, "approach", j, tol=0.02)
            yield from hand.move(np.array([*grip[:2], high]), yaw, OPEN, "approach", j, tol=0.02)
        yield from hand.move(grip + [0, 0, 0.08], yaw, OPEN, "approach", j, tol=0.02)
        yield from hand.move(grip, yaw, OPEN, "approach", j, tol=0.006, steps=50)
        yield from hand.hold(CLOSE, 12, "grasp", j)
        for _ in range(8):
            if self.env.tracker.goal_holds(s):
                break
            yield from hand.move(grip, hand.fingers_yaw() + sign * 0.35, CLOSE, "turn", j + 1, tol=0.01, steps=8)
        yield from hand.hold(OPEN, 8, "release", j + 1)
        yield from hand.move(hand.eef() + [0, 0, 0.08], None, OPEN, "retreat", j + 1, tol=0.02, steps=30)

    def drawer_handle(self, body: int, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """(opening direction (3,), handle centre (3,)) of a drawer, read from its joint and geoms."""
        scene = self.scene
        model, data = scene.model, scene.data
        far = open_end(model, joint)
        out = np.sign(far) * data.xaxis[joint]  # the opening end of the range is the far one
        handle = max(
            scene.collision_geoms(body, descendants=False), key=lambda g: data.geom_xpos[g] @ out
        )  # the part that sticks out furthest
        return out, geom_points(model, data, handle).mean(0)

    def push_drawer(self, s: Stage, j: int, body: int, joint: int):
        """Closed fingers spread across the drawer in front of its handle, then press it shut.

        The hand is tilted about the finger line so the fingertips lead: the forearm then stays
        clear of the cabinet front above a bottom drawer.
        """
        hand = self.hand
        out, bar = self.drawer_handle(body, joint)
        yaw = yaw_across(out)
        start = bar + out * 0.05
        yield from hand.move(start + [0, 0, 0.08], yaw, CLOSE, "approach", j, tol=0.02)
        rot = hand.pressing_frame(-out)
        yield from hand.move(start, None, CLOSE, "approach", j, tol=0.01, steps=40, rot=rot)
        for _ in range(12):
            if self.env.tracker.goal_holds(s):
                break
            yield from hand.move(hand.eef() - out * 0.04, None, CLOSE, "press", j + 1, steps=8, rot=rot)
        back = hand.eef() + out * 0.05 + [0, 0, 0.05]
        yield from hand.move(back, None, OPEN, "retreat", j + 1, tol=0.02, steps=30, rot=down_frame(np.pi / 2))

    def pull_drawer(self, s: Stage, j: int, body: int, joint: int):
        """Grip the handle bar with the hand pointing into the drawer, fingers spread vertically; pull."""
        hand = self.hand
        out, bar = self.drawer_handle(body, joint)
        fingers = np.array([0.0, 0.0, -1.0])
        rot = np.column_stack([fingers, np.cross(-out, fingers), -out])  # site axes: x fingers, z pointing
        # in front of the handle, still turning: the straight way in finishes the turn
        yield from hand.move(bar + out * 0.12, None, OPEN, "approach", j, tol=0.02, steps=120, rot=rot, turn_tol=0.2)
        yield from hand.move(bar - out * 0.002, None, OPEN, "approach", j, tol=0.004, steps=60, rot=rot)
        yield from hand.hold(CLOSE, 15, "grasp", j)
        for _ in range(12):
            if self.env.tracker.goal_holds(s):
                break
            yield from hand.move(hand.eef() + out * 0.03, None, CLOSE, "pull", j + 1, steps=8, rot=rot)
        yield from hand.hold(OPEN, 8, "release", j + 1)  # out of the handle; the next approach turns the hand down
        yield from hand.move(hand.eef() + out * 0.04 + [0, 0, 0.06], None, OPEN, "retreat", j + 1, steps=20, rot=rot)
