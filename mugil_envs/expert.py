"""A privileged-state scripted expert that executes a task's stage plan with primitive controllers.

The expert reads poses from the simulator (never from observations) and drives LIBERO's OSC
controller: each step's action is a clipped proportional move of the grip site towards a
way-point plus a finger-yaw correction, inside [-1, 1]. Primitives:

* ``approach``: above the object's grasp point, then down to it. The grasp point comes from
  the object's collision geometry: boxes, cans and bottles below their top with the fingers
  across their narrow side (read in the object's own frame), shifted within the grip's slack
  away from neighbours; wide bowls, plates and mugs at a rim point read from their top
  centimetre, on the side nearest the robot that leaves the open gripper clear of neighbours;
  tall objects wider than the grip (moka pots) by their handle. The approach height clears the
  neighbours, and after a place the hand never travels lower than where it left. Under an
  overhang (an open drawer over a bowl) the hand comes down beside it and moves in below it;
  a hand that tilts on the way (after a drawer pull, or on a long reach) is turned back down;
* ``grasp``: close; if no finger-pad grasp results, open, rise 4 cm and approach again from
  there (2 retries; a rim's retries centre the fingers on its wall, for a bowl that cannot slide
  into the grip);
* ``lift`` / ``transport``: out from under an overhang, then up over the target's walls and the
  movable objects on the way (an object that stays behind is reached and grasped again), above
  the target: an object's body origin (what LIBERO's predicates compare), or a free spot of a
  region (clear of what already stands there; inside a container, the whole object within the
  region); objects bound for one surface region get side-by-side slots. A box open at a side (a
  microwave) is entered sideways: the object, held by its handle, is turned to face in, put on
  the region's centre line, lowered to the floor and slid in with the hand outside;
* ``release``: down to a height from the target's geometry, open, back up over the walls;
* ``push``: behind the object, fingers closed, sweep it to the target region;
* ``turn``: pinch a knob's handle bar, turn the wrist about the knob's axis;
* ``pull`` (open a drawer): the hand pointing into the drawer, fingers around the handle bar;
* ``press`` (close a drawer or a door): along the closing direction (doors at their far edge,
  following the arc), the hand tilted so the fingertips lead and the forearm clears what is
  above.

Every move ends early when the hand is blocked. Rays (``mj_ray``) find side openings.

``python -m mugil_envs.expert eval --suite LIBERO-10`` prints per-task success over init states.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from mugil_envs.stages import Stage
from mugil_envs.tracker import descends

__all__ = ["PRIMITIVES", "ScriptedExpert", "evaluate"]

PRIMITIVES = ("approach", "grasp", "lift", "transport", "release", "push", "turn", "press", "pull", "retreat")
_OPEN, _CLOSE = -1.0, 1.0
_SAFE_Z = 0.12  # transport clearance above the table's objects (m)
_GAIN = 15.0  # action per metre of error (OSC: action 1 = 5 cm per step)
_MAX_SPEED = 0.8
_MAX_TURN = 0.5  # rotation action limit
# rad: a hand approaching a grasp that tilts more is turned back to pointing down; on the way
# over the object, and on a first attempt's way down to it
_TILT_OVER, _TILT_DOWN = 0.2, 0.1
_STALL_STEPS = 8  # steps without motion after which a move gives up (see ``_move``)
_PRESS_TILT = 0.5  # rad: the hand's tilt when pressing a drawer shut
_GRIP_OPEN = 0.08  # distance between the open finger pads (m)
_GRIPPER_REACH = 0.065  # m: how far the open fingers reach from the grip site, at any yaw
# the open gripper seen from above, in the grip frame: (offset along the finger line, half extent
# along it, half extent across it, bottom z), for the two fingers and the hand
_GRIPPER_PARTS = ((-0.052, 0.013, 0.011, -0.01), (0.052, 0.013, 0.011, -0.01), (0.0, 0.1, 0.032, 0.03))


@dataclass
class _Geometry:
    centre: np.ndarray  # (3,) world AABB centre of the collision geoms
    half: np.ndarray  # (3,) world AABB half extents
    narrow_yaw: float  # world yaw of the narrow horizontal axis of the body frame
    width: float  # extent along that axis (m): what the fingers must span
    length: float  # extent along the other horizontal body axis (m)

    @property
    def top(self) -> float:
        return float(self.centre[2] + self.half[2])


class ScriptedExpert:
    """Acts in an unwrapped :class:`mugil_envs.env.LiberoEnv` after its ``reset``.

    ``act()`` returns ``(action float32 (7,), primitive name)``; ``stage_index`` is the plan stage
    whose primitive produced it (ground truth for annotation); it steps back to the reach when
    an object slipped out of the grip and is picked again.
    """

    def __init__(self, env, max_retries: int = 2):
        self.env = env
        self.max_retries = max_retries
        self._steps: Iterator[tuple[np.ndarray, str, int]] | None = None
        self.stage_index = 0

    def reset(self) -> None:
        """Start the plan from its first stage (call after ``env.reset``)."""
        self._steps = self._run()
        self._rest_shift: dict[str, np.ndarray] = {}  # per picked object: box centre - body origin (2,), at rest

    def act(self) -> tuple[np.ndarray, str]:
        """The next action and the primitive that produced it (zeros/"retreat" once done)."""
        if self._steps is None:
            self.reset()
        try:
            action, primitive, self.stage_index = next(self._steps)
        except StopIteration:
            action, primitive = np.array([0, 0, 0, 0, 0, 0, self._gripper], np.float32), "retreat"
        return action, primitive

    # --- the plan ------------------------------------------------------------------------

    def _run(self):
        self._gripper = _OPEN
        plan = self.env._tracker.plan
        stages = list(plan.stages)
        j, repicks = 0, []
        while j < len(stages):
            s = stages[j]
            if s.kind == "reach" and j + 1 < len(stages) and stages[j + 1].kind == "push":
                yield from self._push(stages[j + 1], j)
                j += 2  # reach + push
            elif s.kind == "reach":
                place = stages[j + 3] if j + 3 < len(stages) else None
                side = self._side_opening(place.target) if place is not None and place.kind == "place_in" else None
                yield from self._pick(s.obj, j, by_handle=side is not None)
                j += 2  # reach + grasp
            elif s.kind == "carry":
                place = stages[j + 1]
                side = self._side_opening(place.target) if place.kind == "place_in" else None
                held = yield from (self._place(place, j) if side is None else self._slide_in(place, j, side))
                if held is False and repicks.count(s.obj) < self.max_retries:  # it slipped out as it rose
                    repicks.append(s.obj)
                    j -= 2  # reach + grasp again
                    continue
                j += 2  # carry + place
            elif s.kind in ("reach_knob", "reach_handle", "reach_door"):
                yield from self._articulate(stages[j + 1], j)
                j += 2
            else:
                j += 1

    # --- pick and place --------------------------------------------------------------------

    def _pick(self, obj: str, j: int, by_handle: bool = False):
        """``by_handle``: hold it by its handle (to slide it into a box open at the side)."""
        self._rest_shift[obj] = self._geometry(obj).centre[:2] - self._origin(obj)[:2]  # upright, at rest
        for attempt in range(self.max_retries + 1):
            grasp, yaw = self._handle_pose(obj) if by_handle else self._grasp_pose(obj, attempt)
            if attempt > 0:  # a retry: from just over the failed grasp, the fingers above the rim
                above = max(self._eef()[2], grasp[2] + 0.03)
            else:
                above = max(grasp[2] + 0.1, max((o.top for o in self._neighbours(obj, grasp)), default=0) + 0.04)
                if j > 0:  # leaving a placed object: not lower on the way, and over what stands on it
                    above = max(above, min(self._eef()[2], above + 0.06))
                    on_path = self._top_on_path(self._eef()[:2], grasp[:2], np.full(2, _GRIPPER_REACH), obj)
                    above = max(above, on_path + 0.03)  # the fingertips 2 cm over it
            side, low = np.zeros(2), self._geometry(obj).top + 0.015  # low: the fingertips just over the object
            if attempt == 0:
                parts = [(c, h) for c, h, _ in _gripper_boxes(grasp, yaw)]
                side = self._overhang_escape(obj, parts, low - 0.01, low + 0.03, above - low)
            beside = grasp[:2] + side
            yield from self._move(np.array([*beside, above]), yaw, _OPEN, "approach", j, tol=0.02, max_tilt=_TILT_OVER)
            if np.any(side):  # under an overhang (an open drawer): down beside it, then in below it
                for xy in (beside, grasp[:2]):
                    yield from self._move(
                        np.array([*xy, low]), yaw, _OPEN, "approach", j, tol=0.01, max_tilt=_TILT_DOWN
                    )
            grasp, yaw = self._handle_pose(obj) if by_handle else self._grasp_pose(obj, attempt)
            if attempt == 0:
                yield from self._move(grasp, yaw, _OPEN, "approach", j, tol=0.008, steps=60, max_tilt=_TILT_DOWN)
                yield from self._hold(_CLOSE, 12, "grasp", j + 1)
            else:  # a retry centres the fingers closely and holds the point against them while closing
                yield from self._move(grasp, yaw, _OPEN, "approach", j, tol=0.003, steps=60)
                yield from self._move(grasp, yaw, _CLOSE, "grasp", j + 1, tol=0.0, steps=12)
            if self.env._tracker._grasped(obj):
                return
            yield from self._hold(_OPEN, 8, "grasp", j + 1)
            yield from self._move(self._eef() + [0, 0, 0.04], None, _OPEN, "lift", j + 1, tol=0.01)

    def _place(self, place: Stage, j: int):
        """Lift, carry and release ``place.obj`` over its target; returns False (before carrying) if it slipped out."""
        obj, target = place.obj, place.target
        eef, g = self._eef(), self._geometry(obj)
        below = eef[2] - (g.centre[2] - g.half[2])  # grip to object bottom
        mates = [m.obj for m in self.env._tracker.plan.stages if m.kind == place.kind and m.target == target]
        xy, top, clear = self._target_point(obj, target, place.kind == "place_in", mates)
        on_path = self._top_on_path(g.centre[:2], xy, g.half[:2], obj)
        lift = max(eef[2] + _SAFE_Z, clear + below + 0.04, on_path + below + 0.02)
        parts = [(g.centre[:2], g.half[:2])] + [(c, h) for c, h, _ in _gripper_boxes(eef, self._fingers_yaw())]
        shift = self._overhang_escape(obj, parts, g.centre[2] - g.half[2], g.top, lift - eef[2])
        if shift.any():  # out from under an overhang (an open drawer over the bowl) before rising
            yield from self._move(eef + [*shift, 0.01], None, _CLOSE, "lift", j, tol=0.01, steps=30)
        rest, start = self._origin(obj)[2], self._eef()[2]
        up = np.array([*self._eef()[:2], lift])
        yield from self._move(up, None, _CLOSE, "lift", j, tol=0.02, until=lambda: self._eef()[2] > start + 0.03)
        if self._slipped(obj, rest, start):  # checked early too: a flat box often stays where it lay
            return False
        yield from self._move(up, None, _CLOSE, "lift", j, tol=0.02)
        if self._slipped(obj, rest, start):
            return False
        for k in range(3):  # later passes correct for the object's swing, or turn, in the grip
            box = self._geometry(obj).centre[:2]
            offset = box - self._eef()[:2]  # the object's box centre, not the hand, over xy
            if k == 2 and np.linalg.norm(box - xy) < 0.01:
                break
            yield from self._move(np.array([*(xy - offset), lift]), None, _CLOSE, "transport", j, tol=0.01, steps=120)
        yield from self._move(np.array([*(xy - offset), top + below + 0.015]), None, _CLOSE, "release", j + 1, tol=0.01)
        yield from self._hold(_OPEN, 10, "release", j + 1)
        up = max(self._eef()[2] + 0.08, clear + 0.06)  # fingertips clear of the container's walls
        yield from self._move(np.array([*self._eef()[:2], up]), None, _OPEN, "retreat", j + 1, tol=0.02, steps=30)

    def _top_on_path(self, start: np.ndarray, end: np.ndarray, half: np.ndarray, skip: str) -> float:
        """The highest top (z) of the movable objects but ``skip`` that a box moved straight would meet.

        The box (half extents ``half`` (2,)) goes from ``start`` to ``end`` (2,), sampled every
        centimetre, against the objects' world AABBs. Fixtures do not count (a lift clears the
        target's; a wine rack's box is far larger than its bars). -inf when none is in the way.
        """
        path = np.linspace(start, end, int(np.linalg.norm(end - start) / 0.01) + 2)  # (steps, 2)
        others = (self._geometry(o) for o in self.env._scene.base.objects_dict if o != skip)
        tops = [o.top for o in others if (np.abs(path - o.centre[:2]) < o.half[:2] + half).all(1).any()]
        return max(tops, default=-np.inf)

    def _slipped(self, obj: str, rest: float, start: float) -> bool:
        """Whether ``obj``, at height ``rest`` when the hand left ``start`` (z, m), stayed behind as it rose.

        Held, it rises with the hand (a bowl held at its rim tilts, hanging a few cm lower).
        """
        rise = self._eef()[2] - start
        return bool(self._origin(obj)[2] - rest < max(0.005, rise / 2 - 0.015))

    def _overhang_escape(
        self, obj: str, parts: list[tuple[np.ndarray, np.ndarray]], bottom: float, top: float, rise: float
    ) -> np.ndarray:
        """(2,) the shortest horizontal shift that takes ``parts`` from under an overhang.

        ``parts``: world AABBs (centre (2,), half (2,)) spanning z ``bottom``..``top``; the overhang:
        what lies above them within ``rise`` (m). Zero when nothing overhangs them, or when no shift
        of up to 15 cm clears it; the shift's path must not run into what stands beside them at
        their height (a drawer's walls). ``obj`` and the robot do not count. From per-geom world
        AABBs, 5 mm margins.
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        parts = [(c, h + 0.005) for c, h in parts]
        robot = self._robot_body()
        held = scene.base.obj_body_id[obj]
        above, beside = [], []
        for k in range(model.ngeom):
            b = int(model.geom_bodyid[k])
            if not _collides(model, k) or descends(model, b, held) or descends(model, b, robot):
                continue
            p = _geom_points(model, data, k)
            lo, hi = p.min(0), p.max(0)
            if hi[2] < bottom + 0.015 or lo[2] > top + rise:  # what it stands on, or out of reach above
                continue
            (above if lo[2] > top else beside).append(((lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2))

        def hits(shift: np.ndarray, boxes: list) -> bool:
            return any(_overlap(c + shift, h, box) for c, h in parts for box in boxes)

        if not hits(np.zeros(2), above):
            return np.zeros(2)
        beside = [box for box in beside if not hits(np.zeros(2), [box])]  # already touching: not in the way
        best, length = np.zeros(2), np.inf  # the shortest shift so far (1 cm margin included) and its length
        for a in np.linspace(0, 2 * np.pi, 16, endpoint=False):
            u = np.array([np.cos(a), np.sin(a)])
            for d in np.arange(0.005, 0.15, 0.005):
                if hits(u * d, beside) or d >= length:
                    break
                if not hits(u * d, above):
                    best = u * (d + 0.01)
                    length = float(np.linalg.norm(best))
                    break
        return best

    def _side_opening(self, target: str) -> np.ndarray | None:
        """Unit horizontal direction (3,) out of a region closed above but open at a side (a microwave).

        From rays cast from its centre; None for a region open above, or not a site.
        """
        if target not in self.env._scene.base.object_sites_dict:
            return None
        model, data = self.env._scene.sim.model._model, self.env._scene.sim.data._data
        centre = self.env._scene.sim.data.get_site_xpos(target).copy()
        if not 0 <= _ray(model, data, centre, np.array([0.0, 0.0, 1.0])) < 0.3:
            return None
        ways = [np.array([np.cos(a), np.sin(a), 0.0]) for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)]
        free = [w for w in ways if not 0 <= _ray(model, data, centre, w) < 0.5]
        if not free:
            return None
        frame = data.xmat[model.site_bodyid[model.site(target).id]].reshape(3, 3)
        faces = [sign * frame[:, k] for k in (0, 1) for sign in (1, -1)]  # the box's side normals
        return max(faces, key=lambda f: f @ np.mean(free, axis=0))  # facing the middle of the open arc

    def _slide_in(self, place: Stage, j: int, out: np.ndarray):
        """Slide an object held by its handle into a box open along ``out`` (3,), the hand outside.

        Carry it in front of the opening, turn it to face in, lower it to the floor, slide it in,
        release and back out.
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        centre = scene.sim.data.get_site_xpos(place.target).copy()
        floor = centre[2] - _ray(model, data, centre, np.array([0.0, 0.0, -1.0]))
        owner = int(model.site_bodyid[model.site(place.target).id])
        box = self._body_geometry(owner, near=centre)
        front = float((box.centre - centre) @ out + np.abs(out) @ box.half)  # the opening's plane along ``out``
        g = self._geometry(place.obj)
        below = self._eef()[2] - (g.centre[2] - g.half[2])
        lift = max(self._eef()[2] + _SAFE_Z, box.top + below + 0.04)
        yield from self._move(np.array([*self._eef()[:2], lift]), None, _CLOSE, "lift", j, tol=0.02)
        reach = self._origin(place.obj) - self._eef()
        turn = np.arctan2(-out[1], -out[0]) - np.arctan2(reach[1], reach[0])  # the object ahead of the hand
        turn = (turn + np.pi) % (2 * np.pi) - np.pi
        chunks = int(np.ceil(abs(turn) / 1.2))  # under a quarter turn each: the move folds yaw errors by half turns
        for _ in range(chunks):
            yaw = self._fingers_yaw() + turn / chunks
            yield from self._move(self._eef(), yaw, _CLOSE, "transport", j, tol=0.02, steps=30)
        ahead = self._origin(place.obj) - self._eef()
        length = float(np.linalg.norm(ahead[:2]))
        grip = centre + out * max(length, front + 0.04)  # the hand stays 4 cm outside the opening
        side = np.array([-out[1], out[0], 0.0])
        grip -= side * (ahead @ side)  # the object, not the hand, on the region's centre line
        grip[2] = floor + below + 0.012
        yaw = self._fingers_yaw()
        yield from self._move(np.array([*(grip + out * 0.12)[:2], lift]), yaw, _CLOSE, "transport", j, steps=120)
        yield from self._move(grip + out * 0.12, yaw, _CLOSE, "transport", j, tol=0.01)
        yield from self._move(grip, yaw, _CLOSE, "release", j + 1, tol=0.01, steps=60)
        yield from self._hold(_OPEN, 10, "release", j + 1)
        yield from self._move(self._eef() + out * 0.12, None, _OPEN, "retreat", j + 1, tol=0.02, steps=40)
        yield from self._move(self._eef() + [0, 0, 0.08], None, _OPEN, "retreat", j + 1, tol=0.02, steps=30)

    def _grasp_pose(self, obj: str, attempt: int = 0) -> tuple[np.ndarray, float]:
        """(grip site point, finger yaw); a wide object's retries centre the fingers on its rim's wall."""
        g = self._geometry(obj)
        top = g.centre[2] + g.half[2]
        height = 2 * g.half[2]
        if g.width > 0.07 and height > g.width:  # tall and wider than the grip (a moka pot): its handle
            return self._handle_pose(obj)
        if g.width > 0.07:  # wider than the open gripper (bowls, plates, mugs): a rim point clear of neighbours
            depth = min(0.02, 0.5 * height)
            rims = self._rim_poses(obj, top - depth)
            point, yaw = self._clearest(obj, rims, margin=-0.005)  # the near side unless blocked
            if attempt == 0:  # 15 mm inside: the outer finger clears nearby walls, the object slides into the grip
                return point, yaw
            return self._wall_point(obj, point + [0, 0, depth], depth), yaw
        point = np.array([g.centre[0], g.centre[1], top - min(0.03, 0.5 * height)])
        return point + self._clearance_shift(obj, point, g), g.narrow_yaw

    def _rim_poses(self, obj: str, z: float) -> list[tuple[np.ndarray, float]]:
        """Grasp poses on the rim at height ``z``, fingers radial; the side nearest the robot first.

        The rim is read from the collision points in the object's top centimetre, so a mug's
        handle neither shifts the centre nor counts as rim.
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        body = scene.base.obj_body_id[obj]
        points = np.concatenate([_geom_points(model, data, g) for g in self._collision_geoms(body, descendants=False)])
        rim = _top_centimetre(points)[:, :2]
        centre = (rim.min(0) + rim.max(0)) / 2
        poses = []
        for a in np.pi + np.radians([0, 30, -30, 60, -60, 90, -90, 120, -120, 180]):
            u = np.array([np.cos(a), np.sin(a)])
            along, across = (rim - centre) @ u, (rim - centre) @ [-u[1], u[0]]
            if (np.abs(across) < 0.02).any():
                reach = float(along[np.abs(across) < 0.02].max())
                poses.append((np.array([*(centre + (reach - 0.015) * u), z]), float(a)))
        return poses

    def _handle_pose(self, obj: str) -> tuple[np.ndarray, float]:
        """(grasp point (3,), finger yaw) at the tallest part standing out of the object's core.

        The core's footprint is the wider of its largest collision geom's (a moka pot's body) and
        its top centimetre's (a mug's rim); the finger line is perpendicular to the way the part
        stands out, so the hand stays beside the core.
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        body = scene.base.obj_body_id[obj]
        frame, origin = data.xmat[body].reshape(3, 3), data.xpos[body]
        parts = [
            (_geom_points(model, data, g) - origin) @ frame for g in self._collision_geoms(body, descendants=False)
        ]
        points = np.concatenate(parts)
        largest = max(parts, key=lambda p: np.prod(np.ptp(p, axis=0)))
        core = max(largest[:, :2], _top_centimetre(points)[:, :2], key=lambda p: np.ptp(p, axis=0).max())
        centre, radius = (core.min(0) + core.max(0)) / 2, float(np.ptp(core, axis=0).max() / 2)

        def gap(p: np.ndarray) -> float:  # from the core's axis to the part's nearest side
            return float(np.linalg.norm(np.clip(centre, p[:, :2].min(0), p[:, :2].max(0)) - centre))

        outside = [p for p in parts if gap(p) > radius + 0.01] or [largest]
        handle = max(outside, key=lambda p: np.ptp(p[:, 2]))
        middle = (handle.min(0) + handle.max(0)) / 2
        radial = frame @ [*(middle[:2] - centre), 0.0]
        return origin + frame @ middle, _yaw_across(radial[:2])

    def _neighbours(self, obj: str, point: np.ndarray, radius: float = 0.2) -> list[_Geometry]:
        """Geometry of the other objects whose centres lie within ``radius`` (m) of ``point`` horizontally."""
        others = (self._geometry(o) for o in self.env._scene.base.obj_body_id if o != obj)
        return [o for o in others if np.linalg.norm((o.centre - point)[:2]) < radius]

    def _clearance_shift(self, obj: str, point: np.ndarray, g: _Geometry) -> np.ndarray:
        """(3,) horizontal shift of the grasp point that keeps the open gripper clear of neighbours.

        The shift stays within the grip's slack across the object and its length along it (a flat
        box beside a milk carton); zero when the centred grasp is already clear.
        """
        line = np.array([np.cos(g.narrow_yaw), np.sin(g.narrow_yaw)])
        perp = np.array([-line[1], line[0]])
        across = max(0.0, (_GRIP_OPEN - g.width) / 2 - 0.008)
        along = max(0.0, g.length / 2 - 0.012) if g.length > g.width + 0.02 else 0.0  # round: centred
        shifts = [line * a + perp * b for a in np.linspace(-across, across, 5) for b in np.linspace(-along, along, 7)]
        shifts.sort(key=np.linalg.norm)
        best = self._clearest(obj, [(point + [*sh, 0.0], g.narrow_yaw) for sh in shifts])
        return best[0] - point

    def _clearest(
        self, obj: str, poses: list[tuple[np.ndarray, float]], margin: float = 0.015
    ) -> tuple[np.ndarray, float]:
        """The first grasp pose ``(point (3,), finger yaw)`` that keeps the open gripper ``margin`` (m) clear.

        Clear of the neighbours of ``obj`` except what it rests on or in (a stove under a bowl);
        if none does, the pose that clears them most.
        """
        own = self._geometry(obj).centre[:2]
        others = [o for o in self._neighbours(obj, poses[0][0]) if (np.abs(own - o.centre[:2]) > o.half[:2]).any()]

        def clearance(point: np.ndarray, yaw: float) -> float:
            gaps = [np.inf]
            for centre, half, bottom in _gripper_boxes(point, yaw):
                gaps += [
                    np.linalg.norm(np.maximum(np.abs(centre - o.centre[:2]) - half - o.half[:2], 0))
                    for o in others
                    if o.top > bottom
                ]
            return float(min(gaps))

        return next((p for p in poses if clearance(*p) >= margin), max(poses, key=lambda p: clearance(*p)))

    def _wall_point(self, obj: str, guess: np.ndarray, depth: float) -> np.ndarray:
        """The centre of the collision geom nearest ``guess``, ``depth`` below that geom's top.

        The fingers close on a rim's wall only when centred on it: a bowl resting tilted or sunk
        in a burner cannot slide into the grip, and its rim top varies around the circle.
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        geoms = self._collision_geoms(scene.base.obj_body_id[obj])
        wall = min(geoms, key=lambda k: np.linalg.norm(data.geom_xpos[k] - guess))
        return np.array([*data.geom_xpos[wall][:2], _geom_points(model, data, wall)[:, 2].max() - depth])

    def _target_point(self, obj: str, target: str, inside: bool, mates: list[str]) -> tuple[np.ndarray, float, float]:
        """(xy of the object's box centre, release surface z, clearance z) for ``obj`` released over ``target``.

        ``mates``: every object the plan places there, in plan order (``obj`` among them).
        """
        base, data, model = self.env._scene.base, self.env._scene.sim.data, self.env._scene.sim.model
        if target in base.object_sites_dict:  # a region: release at a free spot (inside: at its floor)
            centre = data.get_site_xpos(target)
            size = np.abs(np.asarray(base.object_sites_dict[target].size, float))
            surface = float(centre[2] - (size[2] if inside and len(size) > 2 else 0.0))
            owner = int(model._model.site_bodyid[model.site_name2id(target)])
            clear = surface
            if owner and inside:  # a container: clear its walls
                clear = max(surface, float(self._body_geometry(owner, near=centre).top))
            slot = centre[:2] if inside else self._slot(obj, mates, centre[:2], size[:2])
            return self._free_spot(obj, centre[:2], size[:2], surface, inside, slot), surface, clear
        g = self._geometry(target)
        top = float(g.centre[2] + g.half[2])
        xy = self._origin(target)[:2] + self._rest_shift.get(obj, 0.0)  # LIBERO's predicates compare body origins
        return xy, (top if not inside else float(g.centre[2] - g.half[2] + 0.02)), top

    def _slot(self, obj: str, mates: list[str], centre: np.ndarray, half: np.ndarray) -> np.ndarray:
        """(2,) where ``obj``'s box centre goes on a surface region (``centre``, ``half`` (2,)) shared with ``mates``.

        The mates stand side by side, 2 cm apart, centred on the region, along its axis where their
        summed extents fit best; the first placed is the nearest to the robot. Alone: the region's
        centre. (Not for containers, where the free spot alone decides: slots in the basket of
        LIBERO-10 task 7 solved 1 of its 8 failed episodes, not worth the change untested elsewhere.)
        """
        if len(mates) < 2:
            return centre
        sizes = np.array([2 * self._geometry(m).half[:2] + 0.02 for m in mates])  # (n, 2) with the gap
        axis = int(np.argmin(sizes.sum(0) / half))
        base = self.env._scene.sim.data._data.xpos[self._robot_body()]
        away = 1.0 if centre[axis] >= base[axis] else -1.0
        k = mates.index(obj)
        offset = sizes[:k, axis].sum() + sizes[k, axis] / 2 - sizes[:, axis].sum() / 2  # the first: the near end
        slot = centre.copy()
        slot[axis] += away * offset
        return slot

    def _free_spot(
        self, obj: str, centre: np.ndarray, half: np.ndarray, surface: float, inside: bool, slot: np.ndarray
    ) -> np.ndarray:
        """(2,) the point of a region nearest ``slot`` (2,) where ``obj`` clears what stands on it.

        ``centre``, ``half`` (2,): the region's centre and half size; ``inside``: keep all of ``obj``
        within it (a basket), else only its centre. Objects whose bottom lies above ``surface`` stand
        on it (the first moka pot, when the second is placed), unless they are larger than the region
        (the basket).
        """
        size = self._geometry(obj).half[:2]
        others = self._neighbours(obj, np.array([*centre, 0.0]), radius=0.3)
        others = [o for o in others if o.centre[2] - o.half[2] > surface - 0.02 and (o.half[:2] < half).any()]

        def clearance(xy: np.ndarray) -> float:  # box separation; negative: overlap depth
            return min((float(np.max(np.abs(xy - o.centre[:2]) - o.half[:2] - size)) for o in others), default=np.inf)

        if inside:
            reach = np.maximum(half - size, 0.005)
        else:  # the body origin within the region (what LIBERO's predicates compare), the box centre shifted
            reach, centre = 0.9 * half, centre + self._rest_shift.get(obj, 0.0)
        ticks = np.linspace(-1.0, 1.0, 7)
        slot = np.clip(slot, centre - reach, centre + reach)
        spots = sorted(
            [slot] + [centre + reach * [a, b] for a in ticks for b in ticks], key=lambda p: np.linalg.norm(p - slot)
        )
        return next((p for p in spots if clearance(p) >= 0.01), max(spots, key=clearance))

    # --- push, knobs, drawers and doors ------------------------------------------------------

    def _push(self, s: Stage, j: int):
        """Closed fingers behind the object, then advance it towards the target, re-aiming every few steps."""
        g = self._geometry(s.obj)
        goal = self.env._scene.sim.data.get_site_xpos(s.target)[:2]
        radius, z = float(np.max(g.half[:2])), float(g.centre[2] - g.half[2]) + 0.008  # low: do not tip it
        direction = (goal - g.centre[:2]) / (np.linalg.norm(goal - g.centre[:2]) + 1e-9)
        start = g.centre[:2] - direction * (radius + 0.03)
        yaw = _yaw_across(direction)  # fingers across the push: a paddle
        yield from self._move(np.array([*start, z + 0.08]), yaw, _CLOSE, "approach", j, tol=0.02)
        yield from self._move(np.array([*start, z]), yaw, _CLOSE, "approach", j, tol=0.01, steps=40)
        for _ in range(40):
            if self.env._tracker._goal(s):
                break
            centre = self._geometry(s.obj).centre[:2]
            error = goal - centre
            direction = error / (np.linalg.norm(error) + 1e-9)
            yaw = _yaw_across(direction)
            target = centre - direction * (radius + 0.005) + direction * min(0.04, float(np.linalg.norm(error)))
            yield from self._move(np.array([*target, z]), yaw, _CLOSE, "push", j + 1, tol=0.005, steps=8)
        yield from self._move(self._eef() + [0, 0, 0.1], None, _CLOSE, "retreat", j + 1, tol=0.02, steps=30)

    def _articulate(self, s: Stage, j: int):
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        body = self.env._tracker._moving_body(s.obj)
        joint = next(int(i) for i in range(model.njnt) if model.jnt_bodyid[i] == body)
        g = self._body_geometry(body)
        anchor, axis = data.xanchor[joint].copy(), data.xaxis[joint].copy()
        if model.jnt_type[joint] == 2 and s.kind == "open":
            yield from self._pull_drawer(s, j, body, joint)
        elif model.jnt_type[joint] == 2:
            yield from self._push_drawer(s, j, body, joint)
        elif abs(axis[2]) > 0.9 and np.linalg.norm((g.centre - anchor)[:2]) < 0.03 and g.half[:2].max() < 0.07:  # knob
            yield from self._turn_knob(s, j, body, joint)
        else:
            yield from self._swing_door(s, j, body, joint)

    def _swing_door(self, s: Stage, j: int, body: int, joint: int):
        """Push a hinged door at its far edge along the arc, re-aiming at the edge as it swings.

        The hand is tilted, fingertips leading, so it clears the frame above the door as it shuts.
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        geoms = self._collision_geoms(body)
        far = _open_end(model, joint)
        turn = np.sign(far) * (1.0 if s.kind == "open" else -1.0)  # about the joint axis

        def edge() -> tuple[np.ndarray, np.ndarray]:
            points = np.concatenate([_geom_points(model, data, g) for g in geoms])
            anchor, axis = data.xanchor[joint], data.xaxis[joint]
            radial = points - anchor
            radial -= np.outer(radial @ axis, axis)
            r = radial[int(np.argmax(np.linalg.norm(radial, axis=1)))]
            tangent = np.cross(axis, r / np.linalg.norm(r)) * turn
            point = anchor + r * (1 - 0.03 / np.linalg.norm(r))
            return np.array([*point[:2], points[:, 2].mean()]), tangent

        point, tangent = edge()
        start = point - tangent * 0.05
        top = max(float(_geom_points(model, data, g)[:, 2].max()) for g in geoms)
        high = max(start[2] + 0.08, top + 0.04, self._eef()[2])  # over the door, not through it
        yield from self._move(np.array([*start[:2], high]), _yaw_across(tangent), _CLOSE, "approach", j, tol=0.02)
        yield from self._move(start, None, _CLOSE, "approach", j, tol=0.01, steps=40, rot=self._pressing_frame(tangent))
        for _ in range(25):
            if self.env._tracker._goal(s):
                break
            point, tangent = edge()
            rot = self._pressing_frame(tangent)
            yield from self._move(point + tangent * 0.03, None, _CLOSE, "press", j + 1, steps=8, rot=rot)
        yield from self._move(self._eef() - tangent * 0.05 + [0, 0, 0.05], None, _OPEN, "retreat", j + 1, steps=30)

    def _turn_knob(self, s: Stage, j: int, body: int, joint: int):
        """Pinch the knob's handle bar across its width, then turn the wrist about the knob's axis."""
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        parts = [_geom_points(model, data, g) for g in self._collision_geoms(body, descendants=False)]
        top = max(float(p[:, 2].max()) for p in parts)
        bar = np.concatenate([p for p in parts if p[:, 2].max() > top - 0.02])  # the handle above the base
        flat = bar[:, :2] - bar[:, :2].mean(0)
        long = np.linalg.eigh(flat.T @ flat)[1][:, -1]
        yaw = _yaw_across(long)  # fingers across the bar
        grip = np.array([*data.xanchor[joint][:2], top - 0.02])
        sign = 1.0 if s.kind == "turn_on" else -1.0
        sign *= np.sign(data.xaxis[joint][2])  # the hand turns about +z
        yield from self._move(grip + [0, 0, 0.08], yaw, _OPEN, "approach", j, tol=0.02)
        yield from self._move(grip, yaw, _OPEN, "approach", j, tol=0.006, steps=50)
        yield from self._hold(_CLOSE, 12, "grasp", j)
        for _ in range(8):
            if self.env._tracker._goal(s):
                break
            yield from self._move(grip, self._fingers_yaw() + sign * 0.35, _CLOSE, "turn", j + 1, tol=0.01, steps=8)
        yield from self._hold(_OPEN, 8, "release", j + 1)
        yield from self._move(self._eef() + [0, 0, 0.08], None, _OPEN, "retreat", j + 1, tol=0.02, steps=30)

    def _drawer_handle(self, body: int, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """(opening direction (3,), handle centre (3,)) of a drawer, read from its joint and geoms."""
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        far = _open_end(model, joint)
        out = np.sign(far) * data.xaxis[joint]  # the opening end of the range is the far one
        handle = max(
            self._collision_geoms(body, descendants=False), key=lambda g: data.geom_xpos[g] @ out
        )  # the part that sticks out furthest
        return out, _geom_points(model, data, handle).mean(0)

    def _push_drawer(self, s: Stage, j: int, body: int, joint: int):
        """Closed fingers spread across the drawer in front of its handle, then press it shut.

        The hand is tilted about the finger line so the fingertips lead: the forearm then stays
        clear of the cabinet front above a bottom drawer.
        """
        out, bar = self._drawer_handle(body, joint)
        yaw = _yaw_across(out)
        start = bar + out * 0.05
        yield from self._move(start + [0, 0, 0.08], yaw, _CLOSE, "approach", j, tol=0.02)
        rot = self._pressing_frame(-out)
        yield from self._move(start, None, _CLOSE, "approach", j, tol=0.01, steps=40, rot=rot)
        for _ in range(12):
            if self.env._tracker._goal(s):
                break
            yield from self._move(self._eef() - out * 0.04, None, _CLOSE, "press", j + 1, steps=8, rot=rot)
        back = self._eef() + out * 0.05 + [0, 0, 0.05]
        yield from self._move(back, None, _OPEN, "retreat", j + 1, tol=0.02, steps=30, rot=_down_frame(np.pi / 2))

    def _pull_drawer(self, s: Stage, j: int, body: int, joint: int):
        """Grip the handle bar with the hand pointing into the drawer, fingers spread vertically; pull."""
        out, bar = self._drawer_handle(body, joint)
        fingers = np.array([0.0, 0.0, -1.0])
        rot = np.column_stack([fingers, np.cross(-out, fingers), -out])  # site axes: x fingers, z pointing
        yield from self._move(bar + out * 0.12, None, _OPEN, "approach", j, tol=0.01, steps=120, rot=rot)
        yield from self._move(bar - out * 0.002, None, _OPEN, "approach", j, tol=0.004, steps=60, rot=rot)
        yield from self._hold(_CLOSE, 15, "grasp", j)
        for _ in range(12):
            if self.env._tracker._goal(s):
                break
            yield from self._move(self._eef() + out * 0.03, None, _CLOSE, "pull", j + 1, steps=8, rot=rot)
        yield from self._hold(_OPEN, 8, "release", j + 1)  # out of the handle; the next approach turns the hand down
        yield from self._move(self._eef() + out * 0.04 + [0, 0, 0.06], None, _OPEN, "retreat", j + 1, steps=20, rot=rot)

    # --- low level ------------------------------------------------------------------------

    def _move(self, target, yaw, gripper, primitive, j, tol=0.01, steps=80, rot=None, until=None, max_tilt=None):
        """Way-point move; ``yaw``: finger yaw to hold, or ``rot``: a full (3, 3) target site frame.

        ``max_tilt`` (rad, with ``yaw``): once the hand tilts more (after a drawer pull, or drifting
        on a long reach), it is turned back to pointing down for the rest of the move.

        Ends early once the hand, over 5 mm off, has neither moved 2 mm nor turned 2 mrad in
        ``_STALL_STEPS`` steps (blocked by a fixture), or once ``until()`` holds.
        """
        self._gripper = gripper
        target = np.asarray(target, float)
        trail = []  # (grip position, rotation error), to stop a move that is blocked
        for _ in range(steps):
            if until is not None and until():
                return
            error = target - self._eef()
            if max_tilt is not None and rot is None and self._eef_frame()[2, 2] > -np.cos(max_tilt):
                rot = min((_down_frame(yaw + k * np.pi) for k in (0, 1)), key=self._turn_to)
            turn = np.zeros(3)
            if rot is not None:
                turn = _rotation_error(rot, self._eef_frame())
            elif yaw is not None:
                turn[2] = _wrap(yaw - self._fingers_yaw())
            trail.append(np.concatenate([error, turn]))
            stalled = len(trail) > _STALL_STEPS and np.abs(trail[-1] - trail[-1 - _STALL_STEPS]).max() < 0.002
            if stalled and np.linalg.norm(error) > 0.005:  # blocked; not a fine convergence, nor a hold
                return
            if np.linalg.norm(error) < tol and np.linalg.norm(turn) < 0.05:
                return
            action = np.zeros(7, np.float32)
            action[:3] = np.clip(error * _GAIN, -_MAX_SPEED, _MAX_SPEED)
            action[3:6] = np.clip(2.0 * turn, -_MAX_TURN, _MAX_TURN)
            action[6] = gripper
            yield action, primitive, j

    def _hold(self, gripper, steps, primitive, j):
        self._gripper = gripper
        for _ in range(steps):
            yield np.array([0, 0, 0, 0, 0, 0, gripper], np.float32), primitive, j

    def _pressing_frame(self, lead: np.ndarray) -> np.ndarray:
        """(3, 3) site frame for pressing along horizontal ``lead``.

        The hand points down, tilted by ``_PRESS_TILT`` so the fingertips lead (the wrist and
        forearm trail, clear of what is above the part pressed); the finger line lies across
        ``lead``, on the side of the current one.
        """
        lead = _unit([lead[0], lead[1], 0.0])
        fingers = np.array([-lead[1], lead[0], 0.0])
        fingers *= np.sign(fingers @ self._eef_frame()[:, 0]) or 1.0
        pointing = np.array([0.0, 0.0, -np.cos(_PRESS_TILT)]) + lead * np.sin(_PRESS_TILT)
        return np.column_stack([fingers, np.cross(pointing, fingers), pointing])

    def _turn_to(self, frame: np.ndarray) -> float:
        """The angle (rad) from the hand's site frame to ``frame`` (3, 3)."""
        return float(np.linalg.norm(_rotation_error(frame, self._eef_frame())))

    def _robot_body(self) -> int:
        """The body id of the robot's root (its base)."""
        scene = self.env._scene
        return scene.sim.model._model.body(scene.base.robots[0].robot_model.root_body).id

    def _eef(self) -> np.ndarray:
        scene = self.env._scene
        return scene.sim.data.site_xpos[scene.base.robots[0].eef_site_id].copy()

    def _eef_frame(self) -> np.ndarray:
        scene = self.env._scene
        return scene.sim.data.site_xmat[scene.base.robots[0].eef_site_id].reshape(3, 3).copy()

    def _fingers_yaw(self) -> float:
        scene = self.env._scene
        gripper, data = scene.base.robots[0].gripper, scene.sim.data
        left, right = (data.get_geom_xpos(gripper.important_geoms[k][0]) for k in ("left_fingerpad", "right_fingerpad"))
        d = left - right
        return float(np.arctan2(d[1], d[0]))

    def _origin(self, obj: str) -> np.ndarray:
        """(3,) world position of the object's body: what LIBERO's on/in predicates compare."""
        scene = self.env._scene
        return scene.sim.data._data.xpos[scene.base.obj_body_id[obj]].copy()

    def _geometry(self, obj: str) -> _Geometry:
        return self._body_geometry(self.env._scene.base.obj_body_id[obj])

    def _collision_geoms(self, body: int, descendants: bool = True) -> list[int]:
        """The colliding geoms of ``body`` (and of its descendants)."""
        model = self.env._scene.sim.model._model
        bodies = {body} | ({b for b in range(model.nbody) if descends(model, b, body)} if descendants else set())
        return [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and _collides(model, g)]

    def _body_geometry(self, body: int, near: np.ndarray | None = None) -> _Geometry:
        """World AABB of the collision geoms of ``body`` and its descendants, and the narrow yaw.

        ``near``: only geoms whose horizontal centre lies within 0.15 m of this point (a region
        of a large fixture: the walls around a drawer, not the whole cabinet).
        """
        scene = self.env._scene
        model, data = scene.sim.model._model, scene.sim.data._data
        points = [
            _geom_points(model, data, g)
            for g in self._collision_geoms(body)
            if near is None or np.linalg.norm(data.geom_xpos[g][:2] - near[:2]) <= 0.15
        ]
        if not points and near is not None:  # nothing close to ``near``: the whole body
            return self._body_geometry(body)
        pts = np.concatenate(points) if points else data.xpos[body][None]  # no collision geoms: its origin
        lo, hi = pts.min(0), pts.max(0)
        frame = data.xmat[body].reshape(3, 3)
        local = (pts - data.xpos[body]) @ frame
        extent = np.ptp(local[:, :2], axis=0)
        axis = frame[:, int(np.argmin(extent))]
        yaw = float(np.arctan2(axis[1], axis[0]))
        return _Geometry((lo + hi) / 2, (hi - lo) / 2, yaw, float(extent.min()), float(extent.max()))


def _gripper_boxes(point: np.ndarray, yaw: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The open gripper's parts seen from above with the grip site at ``point`` (3,), fingers at ``yaw``.

    Per part (fingers, hand): (world AABB centre (2,), half extents (2,), bottom z).
    """
    line = np.array([np.cos(yaw), np.sin(yaw)])
    perp = np.array([-line[1], line[0]])
    return [
        (point[:2] + line * offset, np.abs(line) * half_line + np.abs(perp) * half_perp, float(point[2] + bottom))
        for offset, half_line, half_perp, bottom in _GRIPPER_PARTS
    ]


def _overlap(centre: np.ndarray, half: np.ndarray, box: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether the (2,) AABB ``centre`` ± ``half`` overlaps ``box`` (centre, half) horizontally."""
    return bool((np.abs(centre - box[0]) < half + box[1]).all())


def _collides(model, g: int) -> bool:
    """Whether geom ``g`` takes part in collisions (LIBERO sets contype or only conaffinity)."""
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _geom_points(model, data, g: int) -> np.ndarray:
    """World points spanning geom ``g`` (mesh vertices, or the corners of its local box)."""
    rot, pos = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
    if model.geom_type[g] == 7:  # mesh
        m = model.geom_dataid[g]
        start, count = model.mesh_vertadr[m], model.mesh_vertnum[m]
        local = model.mesh_vert[start : start + count]
    else:
        size = model.geom_size[g].copy()
        if model.geom_type[g] in (2,):  # sphere
            size[1:] = size[0]
        elif model.geom_type[g] in (3, 5):  # capsule, cylinder: radius, half-length
            size = np.array([size[0], size[0], size[1] + (size[0] if model.geom_type[g] == 3 else 0)])
        local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size
    return local @ rot.T + pos


def _top_centimetre(points: np.ndarray) -> np.ndarray:
    """The rows of ``points`` (N, 3) within 1 cm of their highest z: an object's rim."""
    return points[points[:, 2] > points[:, 2].max() - 0.01]


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _ray(model, data, start: np.ndarray, direction: np.ndarray) -> float:
    """Distance (m) along ``direction`` to the first collision geom from ``start``; -1 if none."""
    import mujoco

    group = np.array([1, 1, 1, 1, 1, 1], np.uint8)
    return float(mujoco.mj_ray(model, data, start, direction, group, 1, -1, np.zeros(1, np.int32)))


def _rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """(3,) world axis-angle rotating frame ``current`` onto ``target`` (both (3, 3))."""
    r = target @ current.T
    angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))
    if angle < 1e-6:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def _down_frame(yaw: float) -> np.ndarray:
    """(3, 3) site frame of the hand pointing down with the finger line at ``yaw`` (pi/2: the start frame)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def _yaw_across(direction: np.ndarray) -> float:
    """Finger yaw perpendicular to horizontal ``direction``: the hand's wide side faces it."""
    return float(np.arctan2(direction[1], direction[0])) + np.pi / 2


def _open_end(model, joint: int) -> float:
    """The joint's open position: LIBERO's articulated parts close near 0, so the far end of the range."""
    low, high = model.jnt_range[joint]
    return float(low if abs(low) >= abs(high) else high)


def _wrap(angle: float) -> float:
    """``angle`` folded into (-pi/2, pi/2]: the fingers are symmetric under a half turn."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)


def run_episode(env, init_state: int, seed: int = 0, expert: ScriptedExpert | None = None):
    """Yields ``(obs, action, primitive, stage_index, info)`` for one expert episode to the time limit."""
    obs, info = env.reset(seed=seed, options={"init_state": init_state})
    expert = expert or ScriptedExpert(env.unwrapped)
    expert.reset()
    while True:
        action, primitive = expert.act()
        yield obs, action, primitive, expert.stage_index, info
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            yield obs, None, None, expert.stage_index, info
            return


def evaluate(suite: str, task_ids: list[int], init_states: list[int]) -> dict[int, list[tuple[bool, int, int]]]:
    """Per task, one expert episode per init state: ``(success, stages done in order, stages)``.

    State observations, no rendering.
    """
    import gymnasium as gym
    from tqdm import tqdm

    results = {}
    for task_id in tqdm(task_ids, desc=suite, leave=False):
        env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state")
        try:
            results[task_id] = []
            for i in init_states:
                *_, (*_, info) = run_episode(env, i)
                results[task_id].append((bool(info["is_success"]), int(info["stage"]), int(info["num_stages"])))
        finally:
            env.close()
    return results


def main(argv: list[str] | None = None) -> None:
    """``eval --suite S [--tasks ...] [--init-states N | --states ...]``: the expert's per-task table.

    Each row lists the init states that failed, with the stages they completed in order.
    """
    from mugil_envs.suites import EVAL_SUITES, check_suite, suite_tasks

    parser = argparse.ArgumentParser(prog="python -m mugil_envs.expert")
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("eval", help="success rate per task over init states")
    ev.add_argument("--suite", default="LIBERO-Object", help="a suite, or 'all' for the four evaluation suites")
    ev.add_argument("--tasks", type=int, nargs="*", help="task ids (default: all)")
    ev.add_argument("--init-states", type=int, default=50, help="evaluate init states 0..N-1")
    ev.add_argument("--states", type=int, nargs="+", help="evaluate these init states instead (e.g. failed ones)")
    args = parser.parse_args(argv)
    suites = EVAL_SUITES if args.suite == "all" else (args.suite,)
    states = args.states if args.states else list(range(args.init_states))
    print("| suite | task | success | failed: init state (stages done/stages) | instruction |\n|---|---|---|---|---|")
    total = []
    for suite in suites:
        tasks = suite_tasks(check_suite(suite))
        ids = args.tasks if args.tasks is not None else list(range(len(tasks)))
        for task_id, episodes in evaluate(suite, ids, states).items():
            total += [ok for ok, _, _ in episodes]
            failed = " ".join(f"{i} ({d}/{n})" for i, (ok, d, n) in zip(states, episodes, strict=True) if not ok)
            wins = f"{sum(ok for ok, _, _ in episodes)}/{len(episodes)}"
            print(f"| {suite} | {task_id} | {wins} | {failed} | {tasks[task_id].language} |", flush=True)
    print(f"\nmean success {np.mean(total):.1%} over {len(total)} episodes")


if __name__ == "__main__":
    main()
