"""Picking a movable object up and putting it down: grasp poses, lifts, transports and releases."""

from __future__ import annotations

import numpy as np

from mugil_envs.expert.geometry import (
    GRIP_OPEN,
    GRIPPER_REACH,
    Geometry,
    body_geometry,
    geom_points,
    gripper_boxes,
    neighbours,
    object_geometry,
    origin,
    overhang_escape,
    ray,
    robot_body,
    supported,
    top_centimetre,
    top_on_path,
    wrap_turn,
    yaw_across,
)
from mugil_envs.expert.motion import CLOSE, OPEN, TILT_DOWN, TILT_OVER, Hand
from mugil_envs.tasks.stages import Stage

__all__ = ["SAFE_Z", "PickPlace"]

SAFE_Z = 0.12  # transport clearance above the table's objects (m)
ESCAPE_CLIMB = 0.03  # m: a held object rises this much before it shifts out from under an overhang


class PickPlace:
    """The reach/grasp and carry/place stages of one episode, driving ``hand``.

    ``rest_shift``: per object picked, its box centre minus its body origin (2,), read upright at
    rest when the pick begins (where it is released, the body origin is what LIBERO compares).
    """

    def __init__(self, env, hand: Hand, max_retries: int = 2):
        self.env = env
        self.hand = hand
        self.max_retries = max_retries
        self.rest_shift: dict[str, np.ndarray] = {}

    @property
    def scene(self):
        """The env's current :class:`~mugil_envs.sim.scene.LiberoScene`."""
        return self.env.scene

    def reset(self) -> None:
        """Forget the objects picked (a new episode)."""
        self.rest_shift = {}

    # --- pick --------------------------------------------------------------------------------

    def pick(self, obj: str, j: int, by_handle: bool = False):
        """Approach and grasp ``obj`` (stages ``j``, ``j + 1``), retrying a failed grasp.

        ``by_handle``: hold it by its handle (to slide it into a box open at the side).
        An object that slipped out of the grip as it rose is picked the same way again: a retry's wall-centred
        grasp as the first try carried a plate held at its rim tilted (LIBERO-Goal-lan task 5: 2 of 10, against 7).
        """
        hand = self.hand
        line = {"finger_line": True}  # the grasp yaw is a finger line: either way round
        self.rest_shift[obj] = object_geometry(self.scene, obj).centre[:2] - origin(self.scene, obj)[:2]  # at rest
        for attempt in range(self.max_retries + 1):
            grasp, yaw = self.handle_pose(obj) if by_handle else self.grasp_pose(obj, attempt)
            if attempt > 0:  # a retry: from just over the failed grasp, the fingers above the rim
                above = max(hand.eef()[2], grasp[2] + 0.03)
            else:
                above = max(grasp[2] + 0.1, max((o.top for o in neighbours(self.scene, obj, grasp)), default=0) + 0.04)
                if j > 0:  # leaving a placed object: not lower on the way, and over what stands on it
                    above = max(above, min(hand.eef()[2], above + 0.06))
                    on_path = top_on_path(self.scene, hand.eef()[:2], grasp[:2], np.full(2, GRIPPER_REACH), obj)
                    above = max(above, on_path + 0.03)  # the fingertips 2 cm over it
            side, low = np.zeros(2), object_geometry(self.scene, obj).top + 0.015  # the fingertips just over it
            if attempt == 0:
                parts = [(c, h) for c, h, _ in gripper_boxes(grasp, yaw)]
                side = overhang_escape(self.scene, obj, parts, low - 0.01, low + 0.03, above - low)
            beside = grasp[:2] + side
            over = np.array([*beside, above])
            yield from hand.move(over, yaw, OPEN, "approach", j, tol=0.02, max_tilt=TILT_OVER, **line)
            if np.any(side):  # under an overhang (an open drawer): down beside it, then in below it
                for xy in (beside, grasp[:2]):
                    down = np.array([*xy, low])
                    yield from hand.move(down, yaw, OPEN, "approach", j, tol=0.01, max_tilt=TILT_DOWN, **line)
            grasp, yaw = self.handle_pose(obj) if by_handle else self.grasp_pose(obj, attempt)
            if attempt == 0:
                yield from hand.move(grasp, yaw, OPEN, "approach", j, tol=0.008, steps=60, max_tilt=TILT_DOWN, **line)
                yield from hand.hold(CLOSE, 12, "grasp", j + 1)
            else:  # a retry centres the fingers closely and holds the point against them while closing
                yield from hand.move(grasp, yaw, OPEN, "approach", j, tol=0.003, steps=60, **line)
                yield from hand.move(grasp, yaw, CLOSE, "grasp", j + 1, tol=0.0, steps=12, **line)
            if self.holds(obj):
                return
            yield from hand.hold(OPEN, 8, "grasp", j + 1)
            yield from hand.move(hand.eef() + [0, 0, 0.04], None, OPEN, "lift", j + 1, tol=0.01)

    def holds(self, obj: str) -> bool:
        """Whether the fingers hold ``obj``: by the pads, or by the fingers below them."""
        return self.env.tracker.is_grasped(obj) or self.scene.is_pinched(obj)

    def grasp_pose(self, obj: str, attempt: int = 0) -> tuple[np.ndarray, float]:
        """(grip site point, finger yaw); a wide object's retries centre the fingers on its rim's wall."""
        g = object_geometry(self.scene, obj)
        top = g.centre[2] + g.half[2]
        height = 2 * g.half[2]
        if g.width > 0.07 and height > g.width:  # tall and wider than the grip (a moka pot): its handle
            return self.handle_pose(obj)
        if g.width > 0.07:  # wider than the open gripper
            if (bar := self.handle_bar(obj)) is not None:  # with a long handle sticking out (a frying pan)
                return bar
            # bowls, plates, mugs: a rim point clear of neighbours
            depth = min(0.02, 0.5 * height)
            rims = self.rim_poses(obj, top - depth)
            point, yaw = self.clearest(obj, rims, margin=-0.005)  # the near side unless blocked
            if attempt == 0:  # 15 mm inside: the outer finger clears nearby walls, the object slides into the grip
                return point, yaw
            return self.wall_point(obj, point + [0, 0, depth], depth), yaw
        point = np.array([g.centre[0], g.centre[1], top - min(0.03, 0.5 * height)])
        return point + self.clearance_shift(obj, point, g), g.narrow_yaw

    def handle_bar(self, obj: str) -> tuple[np.ndarray, float] | None:
        """(grasp point, finger yaw) on a long handle that sticks out of the object, else ``None``.

        A handle bar is one collision geom narrower than the open fingers (4 cm), at least 6 cm
        long, reaching 5 cm or more beyond the footprint of the object's other geoms: a frying
        pan's. The fingers close across it 3 cm out from where it leaves that footprint, where
        the held weight twists the grip least, at its centre line. A mug's handle is shorter.
        """
        scene = self.scene
        model, data = scene.model, scene.data
        geoms = scene.collision_geoms(scene.base.obj_body_id[obj], descendants=False)
        parts = [geom_points(model, data, g) for g in geoms]
        if len(parts) < 2:  # a lone geom has nothing to stick out of
            return None
        for k, bar in enumerate(parts):
            rest = [p for i, p in enumerate(parts) if i != k]
            middle = bar[:, :2].mean(0)
            axis = np.linalg.svd(bar[:, :2] - middle, full_matrices=False)[2][0]  # the long horizontal axis
            along, across = (bar[:, :2] - middle) @ axis, (bar[:, :2] - middle) @ [-axis[1], axis[0]]
            if np.ptp(along) < 0.06 or np.ptp(across) > 0.04:
                continue
            others = (np.concatenate(rest)[:, :2] - middle) @ axis
            for sign in (1.0, -1.0):  # the bar's two directions: does it leave the others' footprint that way?
                edge = float((sign * others).max())
                if float((sign * along).max()) - edge >= 0.05:
                    at = sign * (edge + 0.03)
                    slope, height = np.polyfit(along, bar[:, 2], 1)  # its centre line, rising or level
                    return np.array([*(middle + at * axis), slope * at + height]), yaw_across(axis)
        return None

    def rim_poses(self, obj: str, z: float) -> list[tuple[np.ndarray, float]]:
        """Grasp poses on the rim at height ``z``, fingers radial; the side nearest the robot first.

        The rim is read from the collision points in the object's top centimetre, so a mug's
        handle neither shifts the centre nor counts as rim.
        """
        scene = self.scene
        model, data = scene.model, scene.data
        body = scene.base.obj_body_id[obj]
        points = np.concatenate([geom_points(model, data, g) for g in scene.collision_geoms(body, descendants=False)])
        rim = top_centimetre(points)[:, :2]
        centre = (rim.min(0) + rim.max(0)) / 2
        poses = []
        for a in np.pi + np.radians([0, 30, -30, 60, -60, 90, -90, 120, -120, 180]):
            u = np.array([np.cos(a), np.sin(a)])
            along, across = (rim - centre) @ u, (rim - centre) @ [-u[1], u[0]]
            if (np.abs(across) < 0.02).any():
                reach = float(along[np.abs(across) < 0.02].max())
                poses.append((np.array([*(centre + (reach - 0.015) * u), z]), float(a)))
        return poses

    def handle_pose(self, obj: str) -> tuple[np.ndarray, float]:
        """(grasp point (3,), finger yaw) at the tallest part standing out of the object's core.

        The core's footprint is the wider of its largest collision geom's (a moka pot's body) and
        its top centimetre's (a mug's rim); the finger line is perpendicular to the way the part
        stands out, so the hand stays beside the core.
        """
        scene = self.scene
        model, data = scene.model, scene.data
        body = scene.base.obj_body_id[obj]
        frame, at = data.xmat[body].reshape(3, 3), data.xpos[body]
        parts = [(geom_points(model, data, g) - at) @ frame for g in scene.collision_geoms(body, descendants=False)]
        points = np.concatenate(parts)
        largest = max(parts, key=lambda p: np.prod(np.ptp(p, axis=0)))
        core = max(largest[:, :2], top_centimetre(points)[:, :2], key=lambda p: np.ptp(p, axis=0).max())
        centre, radius = (core.min(0) + core.max(0)) / 2, float(np.ptp(core, axis=0).max() / 2)

        def gap(p: np.ndarray) -> float:  # from the core's axis to the part's nearest side
            return float(np.linalg.norm(np.clip(centre, p[:, :2].min(0), p[:, :2].max(0)) - centre))

        outside = [p for p in parts if gap(p) > radius + 0.01] or [largest]
        handle = max(outside, key=lambda p: np.ptp(p[:, 2]))
        middle = (handle.min(0) + handle.max(0)) / 2
        radial = frame @ [*(middle[:2] - centre), 0.0]
        return at + frame @ middle, yaw_across(radial[:2])

    def clearance_shift(self, obj: str, point: np.ndarray, g: Geometry) -> np.ndarray:
        """(3,) horizontal shift of the grasp point that keeps the open gripper clear of neighbours.

        The shift stays within the grip's slack across the object and its length along it (a flat
        box beside a milk carton); zero when the centred grasp is already clear.
        """
        line = np.array([np.cos(g.narrow_yaw), np.sin(g.narrow_yaw)])
        perp = np.array([-line[1], line[0]])
        across = max(0.0, (GRIP_OPEN - g.width) / 2 - 0.008)
        along = max(0.0, g.length / 2 - 0.012) if g.length > g.width + 0.02 else 0.0  # round: centred
        shifts = [line * a + perp * b for a in np.linspace(-across, across, 5) for b in np.linspace(-along, along, 7)]
        shifts.sort(key=np.linalg.norm)
        best = self.clearest(obj, [(point + [*sh, 0.0], g.narrow_yaw) for sh in shifts])
        return best[0] - point

    def clearest(
        self, obj: str, poses: list[tuple[np.ndarray, float]], margin: float = 0.015
    ) -> tuple[np.ndarray, float]:
        """The first grasp pose ``(point (3,), finger yaw)`` that keeps the open gripper ``margin`` (m) clear.

        Clear of the neighbours of ``obj`` except what it rests on or in (a stove under a bowl);
        if none does, the pose that clears them most.
        """
        own = object_geometry(self.scene, obj).centre[:2]
        near = neighbours(self.scene, obj, poses[0][0])
        others = [o for o in near if (np.abs(own - o.centre[:2]) > o.half[:2]).any()]

        def clearance(point: np.ndarray, yaw: float) -> float:
            gaps = [np.inf]
            for centre, half, bottom in gripper_boxes(point, yaw):
                gaps += [
                    np.linalg.norm(np.maximum(np.abs(centre - o.centre[:2]) - half - o.half[:2], 0))
                    for o in others
                    if o.top > bottom
                ]
            return float(min(gaps))

        return next((p for p in poses if clearance(*p) >= margin), max(poses, key=lambda p: clearance(*p)))

    def wall_point(self, obj: str, guess: np.ndarray, depth: float) -> np.ndarray:
        """The centre of the collision geom nearest ``guess``, ``depth`` below that geom's top.

        The fingers close on a rim's wall only when centred on it: a bowl resting tilted or sunk
        in a burner cannot slide into the grip, and its rim top varies around the circle.
        """
        scene = self.scene
        model, data = scene.model, scene.data
        geoms = scene.collision_geoms(scene.base.obj_body_id[obj])
        wall = min(geoms, key=lambda k: np.linalg.norm(data.geom_xpos[k] - guess))
        return np.array([*data.geom_xpos[wall][:2], geom_points(model, data, wall)[:, 2].max() - depth])

    # --- place -------------------------------------------------------------------------------

    def place(self, place: Stage, j: int):
        """Lift, carry and release ``place.obj`` over its target; returns False if it slipped out (rising, carried)."""
        hand, scene = self.hand, self.scene
        obj, target = place.obj, place.target
        eef, g = hand.eef(), object_geometry(scene, obj)
        below = eef[2] - (g.centre[2] - g.half[2])  # grip to object bottom
        mates = [m.obj for m in self.env.tracker.plan.stages if m.kind == place.kind and m.target == target]
        xy, top, clear = self.target_point(obj, target, place.kind == "place_in", mates)
        on_path = top_on_path(scene, g.centre[:2], xy, g.half[:2], obj)
        lift = max(eef[2] + SAFE_Z, clear + below + 0.04, on_path + below + 0.02)
        parts = [(g.centre[:2], g.half[:2])] + [(c, h) for c, h, _ in gripper_boxes(eef, hand.fingers_yaw())]
        shift = overhang_escape(scene, obj, parts, g.centre[2] - g.half[2], g.top, lift - eef[2], climb=ESCAPE_CLIMB)
        if shift.any():  # out from under an overhang (an open drawer over the bowl) before rising, over flat neighbours
            yield from hand.move(eef + [0, 0, ESCAPE_CLIMB], None, CLOSE, "lift", j, tol=0.01, steps=15)
            yield from hand.move(hand.eef() + [*shift, 0.0], None, CLOSE, "lift", j, tol=0.01, steps=30)
        rest, start = origin(self.scene, obj)[2], hand.eef()[2]
        up = np.array([*hand.eef()[:2], lift])
        yield from hand.move(up, None, CLOSE, "lift", j, tol=0.02, until=lambda: hand.eef()[2] > start + 0.03)
        if self.slipped(obj, rest, start):  # checked early too: a flat box often stays where it lay
            return False
        yield from hand.move(up, None, CLOSE, "lift", j, tol=0.02, until=lambda: not self.holds(obj))
        if not self.holds(obj):  # out of the fingers: still, while it falls (or stays, if the loss was brief)
            yield from hand.hold(CLOSE, 3, "lift", j)
            if self.slipped(obj, rest, start):
                return False
            yield from hand.move(up, None, CLOSE, "lift", j, tol=0.02)
        if self.slipped(obj, rest, start):
            return False

        def dropped() -> bool:  # neither held nor riding up with the hand
            return not self.holds(obj) and self.slipped(obj, rest, start)

        for k in range(3):  # later passes correct for the object's swing, or turn, in the grip
            box = object_geometry(self.scene, obj).centre[:2]
            offset = box - hand.eef()[:2]  # the object's box centre, not the hand, over xy
            if k == 2 and np.linalg.norm(box - xy) < 0.01:
                break
            yield from hand.move(
                np.array([*(xy - offset), lift]), None, CLOSE, "transport", j, tol=0.01, steps=120, until=dropped
            )
            if dropped():  # out of the fingers on the way (a plate pinched at its rim): still, then picked again
                yield from hand.hold(CLOSE, 3, "transport", j)
                if dropped():
                    return False
        down = np.array([*(xy - offset), top + below + 0.015])
        yield from hand.move(down, None, CLOSE, "release", j + 1, tol=0.01, until=lambda: supported(self.scene, obj))
        yield from hand.hold(OPEN, 10, "release", j + 1)
        up = max(hand.eef()[2] + 0.08, clear + 0.06)  # fingertips clear of the container's walls
        yield from hand.move(np.array([*hand.eef()[:2], up]), None, OPEN, "retreat", j + 1, tol=0.02, steps=30)

    def slipped(self, obj: str, rest: float, start: float) -> bool:
        """Whether ``obj``, at height ``rest`` when the hand left ``start`` (z, m), stayed behind as it rose.

        Held, it rises with the hand (a bowl held at its rim tilts, hanging a few cm lower).
        """
        rise = self.hand.eef()[2] - start
        return bool(origin(self.scene, obj)[2] - rest < max(0.005, rise / 2 - 0.015))

    def slide_in(self, place: Stage, j: int, out: np.ndarray):
        """Slide an object held by its handle into a box open along ``out`` (3,), the hand outside.

        Carry it in front of the opening, turn it to face in, lower it to the floor, slide it in,
        release and back out.
        """
        hand, scene = self.hand, self.scene
        model, data = scene.model, scene.data
        centre = scene.sim.data.get_site_xpos(place.target).copy()
        floor = centre[2] - ray(model, data, centre, np.array([0.0, 0.0, -1.0]))
        owner = int(model.site_bodyid[model.site(place.target).id])
        box = body_geometry(scene, owner, near=centre)
        front = float((box.centre - centre) @ out + np.abs(out) @ box.half)  # the opening's plane along ``out``
        g = object_geometry(scene, place.obj)
        below = hand.eef()[2] - (g.centre[2] - g.half[2])
        lift = max(hand.eef()[2] + SAFE_Z, box.top + below + 0.04)
        yield from hand.move(np.array([*hand.eef()[:2], lift]), None, CLOSE, "lift", j, tol=0.02)
        reach = origin(self.scene, place.obj) - hand.eef()
        turn = np.arctan2(-out[1], -out[0]) - np.arctan2(reach[1], reach[0])  # the object ahead of the hand
        turn = wrap_turn(turn)
        chunks = int(np.ceil(abs(turn) / 1.2))  # under a quarter turn each: the move folds yaw errors by half turns
        for _ in range(chunks):
            yaw = hand.fingers_yaw() + turn / chunks
            yield from hand.move(hand.eef(), yaw, CLOSE, "transport", j, tol=0.02, steps=30)
        ahead = origin(self.scene, place.obj) - hand.eef()
        length = float(np.linalg.norm(ahead[:2]))
        grip = centre + out * max(length, front + 0.04)  # the hand stays 4 cm outside the opening
        side = np.array([-out[1], out[0], 0.0])
        grip -= side * (ahead @ side)  # the object, not the hand, on the region's centre line
        grip[2] = floor + below + 0.012
        yaw = hand.fingers_yaw()
        yield from hand.move(np.array([*(grip + out * 0.12)[:2], lift]), yaw, CLOSE, "transport", j, steps=120)
        yield from hand.move(grip + out * 0.12, yaw, CLOSE, "transport", j, tol=0.01)
        yield from hand.move(grip, yaw, CLOSE, "release", j + 1, tol=0.01, steps=60)
        yield from hand.hold(OPEN, 10, "release", j + 1)
        yield from hand.move(hand.eef() + out * 0.12, None, OPEN, "retreat", j + 1, tol=0.02, steps=40)
        yield from hand.move(hand.eef() + [0, 0, 0.08], None, OPEN, "retreat", j + 1, tol=0.02, steps=30)

    # --- where to release ---------------------------------------------------------------------

    def target_point(self, obj: str, target: str, inside: bool, mates: list[str]) -> tuple[np.ndarray, float, float]:
        """(xy of the object's box centre, release surface z, clearance z) for ``obj`` released over ``target``.

        ``mates``: every object the plan places there, in plan order (``obj`` among them).
        """
        scene = self.scene
        base, data = scene.base, scene.sim.data
        if target in base.object_sites_dict:  # a region: release at a free spot (inside: at its floor)
            centre = data.get_site_xpos(target)
            size = np.abs(np.asarray(base.object_sites_dict[target].size, float))
            surface = float(centre[2] - (size[2] if inside and len(size) > 2 else 0.0))
            owner = int(scene.model.site_bodyid[scene.sim.model.site_name2id(target)])
            clear = surface
            if owner and inside:  # a container: clear its walls
                clear = max(surface, float(body_geometry(scene, owner, near=centre).top))
            slot = centre[:2] if inside else self.slot(obj, mates, centre[:2], size[:2])
            return self.free_spot(obj, centre[:2], size[:2], surface, inside, slot), surface, clear
        g = object_geometry(scene, target)
        top = float(g.centre[2] + g.half[2])
        xy = origin(scene, target)[:2] + self.rest_shift.get(obj, 0.0)  # LIBERO's predicates compare body origins
        return xy, (top if not inside else float(g.centre[2] - g.half[2] + 0.02)), top

    def slot(self, obj: str, mates: list[str], centre: np.ndarray, half: np.ndarray) -> np.ndarray:
        """(2,) where ``obj``'s box centre goes on a surface region (``centre``, ``half`` (2,)) shared with ``mates``.

        The mates stand side by side, 2 cm apart, centred on the region, along its axis where their
        summed extents fit best; the first placed is the nearest to the robot. Alone: the region's
        centre. (Not for containers, where the free spot alone decides: slots in the basket of
        LIBERO-10 task 7 solved 1 of its 8 failed episodes, not worth the change untested elsewhere.)
        """
        if len(mates) < 2:
            return centre
        sizes = np.array([2 * object_geometry(self.scene, m).half[:2] + 0.02 for m in mates])  # (n, 2) with the gap
        axis = int(np.argmin(sizes.sum(0) / half))
        base = self.scene.data.xpos[robot_body(self.scene)]
        away = 1.0 if centre[axis] >= base[axis] else -1.0
        k = mates.index(obj)
        offset = sizes[:k, axis].sum() + sizes[k, axis] / 2 - sizes[:, axis].sum() / 2  # the first: the near end
        slot = centre.copy()
        slot[axis] += away * offset
        return slot

    def free_spot(
        self, obj: str, centre: np.ndarray, half: np.ndarray, surface: float, inside: bool, slot: np.ndarray
    ) -> np.ndarray:
        """(2,) the point of a region nearest ``slot`` (2,) where ``obj`` clears what stands on it.

        ``centre``, ``half`` (2,): the region's centre and half size; ``inside``: keep all of ``obj``
        within it (a basket), else only its centre. Objects whose bottom lies above ``surface`` stand
        on it (the first moka pot, when the second is placed), unless they are larger than the region
        (the basket).
        """
        size = object_geometry(self.scene, obj).half[:2]
        others = neighbours(self.scene, obj, np.array([*centre, 0.0]), radius=0.3)
        others = [o for o in others if o.centre[2] - o.half[2] > surface - 0.02 and (o.half[:2] < half).any()]

        def clearance(xy: np.ndarray) -> float:  # box separation; negative: overlap depth
            return min((float(np.max(np.abs(xy - o.centre[:2]) - o.half[:2] - size)) for o in others), default=np.inf)

        if inside:
            reach = np.maximum(half - size, 0.005)
        else:  # the body origin within the region (what LIBERO's predicates compare), the box centre shifted
            reach, centre = 0.9 * half, centre + self.rest_shift.get(obj, 0.0)
        ticks = np.linspace(-1.0, 1.0, 7)
        slot = np.clip(slot, centre - reach, centre + reach)
        spots = sorted(
            [slot] + [centre + reach * [a, b] for a in ticks for b in ticks], key=lambda p: np.linalg.norm(p - slot)
        )
        return next((p for p in spots if clearance(p) >= 0.01), max(spots, key=clearance))
