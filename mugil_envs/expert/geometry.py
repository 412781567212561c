"""What the expert reads of the scene's shapes: bounding boxes, the open gripper, rays and frames.

Pure helpers take arrays (and the raw ``mujoco`` model/data); scene queries take a
:class:`mugil_envs.sim.scene.LiberoScene` and read it afresh at every call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mugil_envs.sim.scene import descends, is_collision_geom

__all__ = [
    "GRIPPER_PARTS",
    "GRIPPER_REACH",
    "GRIP_OPEN",
    "Geometry",
    "body_geometry",
    "down_frame",
    "geom_points",
    "gripper_boxes",
    "neighbours",
    "object_geometry",
    "open_end",
    "origin",
    "overhang_escape",
    "overlap",
    "ray",
    "robot_body",
    "supported",
    "rotation_error",
    "side_opening",
    "top_centimetre",
    "top_on_path",
    "unit",
    "wrap",
    "wrap_turn",
    "yaw_across",
]

GRIP_OPEN = 0.08  # distance between the open finger pads (m)
GRIPPER_REACH = 0.065  # m: how far the open fingers reach from the grip site, at any yaw
# the open gripper seen from above, in the grip frame: (offset along the finger line, half extent
# along it, half extent across it, bottom z), for the two fingers and the hand
GRIPPER_PARTS = ((-0.052, 0.013, 0.011, -0.01), (0.052, 0.013, 0.011, -0.01), (0.0, 0.1, 0.032, 0.03))


@dataclass
class Geometry:
    """A body's collision geometry: its world AABB and its narrow horizontal axis."""

    centre: np.ndarray  # (3,) world AABB centre of the collision geoms
    half: np.ndarray  # (3,) world AABB half extents
    narrow_yaw: float  # world yaw of the narrow horizontal axis of the body frame
    width: float  # extent along that axis (m): what the fingers must span
    length: float  # extent along the other horizontal body axis (m)

    @property
    def top(self) -> float:
        """The AABB's top (world z)."""
        return float(self.centre[2] + self.half[2])


# --- pure helpers ---------------------------------------------------------------------------


def gripper_boxes(point: np.ndarray, yaw: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The open gripper's parts seen from above with the grip site at ``point`` (3,), fingers at ``yaw``.

    Per part (fingers, hand): (world AABB centre (2,), half extents (2,), bottom z).
    """
    line = np.array([np.cos(yaw), np.sin(yaw)])
    perp = np.array([-line[1], line[0]])
    return [
        (point[:2] + line * offset, np.abs(line) * half_line + np.abs(perp) * half_perp, float(point[2] + bottom))
        for offset, half_line, half_perp, bottom in GRIPPER_PARTS
    ]


def overlap(centre: np.ndarray, half: np.ndarray, box: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether the (2,) AABB ``centre`` ± ``half`` overlaps ``box`` (centre, half) horizontally."""
    return bool((np.abs(centre - box[0]) < half + box[1]).all())


def geom_points(model, data, g: int) -> np.ndarray:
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


def top_centimetre(points: np.ndarray) -> np.ndarray:
    """The rows of ``points`` (N, 3) within 1 cm of their highest z: an object's rim."""
    return points[points[:, 2] > points[:, 2].max() - 0.01]


def unit(v) -> np.ndarray:
    """``v`` scaled to length 1."""
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def ray(model, data, start: np.ndarray, direction: np.ndarray) -> float:
    """Distance (m) along ``direction`` to the first collision geom from ``start``; -1 if none."""
    import mujoco

    group = np.array([1, 1, 1, 1, 1, 1], np.uint8)
    return float(mujoco.mj_ray(model, data, start, direction, group, 1, -1, np.zeros(1, np.int32)))


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """(3,) world axis-angle rotating frame ``current`` onto ``target`` (both (3, 3))."""
    r = target @ current.T
    angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))
    if angle < 1e-6:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def down_frame(yaw: float) -> np.ndarray:
    """(3, 3) site frame of the hand pointing down with the finger line at ``yaw`` (pi/2: the start frame)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def yaw_across(direction: np.ndarray) -> float:
    """Finger yaw perpendicular to horizontal ``direction``: the hand's wide side faces it."""
    return float(np.arctan2(direction[1], direction[0])) + np.pi / 2


def open_end(model, joint: int) -> float:
    """The joint's open position: LIBERO's articulated parts close near 0, so the far end of the range."""
    low, high = model.jnt_range[joint]
    return float(low if abs(low) >= abs(high) else high)


def wrap(angle: float) -> float:
    """``angle`` folded into (-pi/2, pi/2]: the fingers are symmetric under a half turn."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)


def wrap_turn(angle: float) -> float:
    """``angle`` folded into (-pi, pi]: the same turn, at most half a turn either way."""
    return float(np.pi - (np.pi - angle) % (2 * np.pi))


# --- scene queries --------------------------------------------------------------------------


def body_geometry(scene, body: int, near: np.ndarray | None = None) -> Geometry:
    """World AABB of the collision geoms of ``body`` and its descendants, and the narrow yaw.

    ``near``: only geoms whose horizontal centre lies within 0.15 m of this point (a region
    of a large fixture: the walls around a drawer, not the whole cabinet).
    """
    model, data = scene.model, scene.data
    points = [
        geom_points(model, data, g)
        for g in scene.collision_geoms(body)
        if near is None or np.linalg.norm(data.geom_xpos[g][:2] - near[:2]) <= 0.15
    ]
    if not points and near is not None:  # nothing close to ``near``: the whole body
        return body_geometry(scene, body)
    pts = np.concatenate(points) if points else data.xpos[body][None]  # no collision geoms: its origin
    lo, hi = pts.min(0), pts.max(0)
    frame = data.xmat[body].reshape(3, 3)
    local = (pts - data.xpos[body]) @ frame
    extent = np.ptp(local[:, :2], axis=0)
    axis = frame[:, int(np.argmin(extent))]
    yaw = float(np.arctan2(axis[1], axis[0]))
    return Geometry((lo + hi) / 2, (hi - lo) / 2, yaw, float(extent.min()), float(extent.max()))


def object_geometry(scene, obj: str) -> Geometry:
    """:func:`body_geometry` of the movable object ``obj``."""
    return body_geometry(scene, scene.base.obj_body_id[obj])


def origin(scene, obj: str) -> np.ndarray:
    """(3,) world position of the object's body: what LIBERO's on/in predicates compare."""
    return scene.data.xpos[scene.base.obj_body_id[obj]].copy()


def robot_body(scene) -> int:
    """The body id of the robot's root (its base)."""
    return scene.model.body(scene.base.robots[0].robot_model.root_body).id


def supported(scene, obj: str) -> bool:
    """Whether ``obj`` touches anything but the robot (the surface it is lowered onto, a wall)."""
    model, data = scene.model, scene.data
    ncon = data.ncon
    if not ncon:
        return False
    held, robot = scene.base.obj_body_id[obj], robot_body(scene)
    mine = np.array([descends(model, b, held) for b in range(model.nbody)])
    theirs = np.array([descends(model, b, robot) for b in range(model.nbody)])
    b1, b2 = model.geom_bodyid[data.contact.geom1[:ncon]], model.geom_bodyid[data.contact.geom2[:ncon]]
    return bool(np.any((mine[b1] & ~theirs[b2] & ~mine[b2]) | (mine[b2] & ~theirs[b1] & ~mine[b1])))


def neighbours(scene, obj: str, point: np.ndarray, radius: float = 0.2) -> list[Geometry]:
    """Geometry of the other objects whose centres lie within ``radius`` (m) of ``point`` horizontally."""
    others = (object_geometry(scene, o) for o in scene.base.obj_body_id if o != obj)
    return [o for o in others if np.linalg.norm((o.centre - point)[:2]) < radius]


def top_on_path(scene, start: np.ndarray, end: np.ndarray, half: np.ndarray, skip: str) -> float:
    """The highest top (z) of the movable objects but ``skip`` that a box moved straight would meet.

    The box (half extents ``half`` (2,)) goes from ``start`` to ``end`` (2,), sampled every
    centimetre, against the objects' world AABBs. Fixtures do not count (a lift clears the
    target's; a wine rack's box is far larger than its bars). -inf when none is in the way.
    """
    path = np.linspace(start, end, int(np.linalg.norm(end - start) / 0.01) + 2)  # (steps, 2)
    others = (object_geometry(scene, o) for o in scene.base.objects_dict if o != skip)
    tops = [o.top for o in others if (np.abs(path - o.centre[:2]) < o.half[:2] + half).all(1).any()]
    return max(tops, default=-np.inf)


def overhang_escape(
    scene, obj: str, parts: list[tuple[np.ndarray, np.ndarray]], bottom: float, top: float, rise: float, climb=0.0
) -> np.ndarray:
    """(2,) the shortest horizontal shift that takes ``parts`` from under an overhang.

    ``parts``: world AABBs (centre (2,), half (2,)) spanning z ``bottom``..``top``; the overhang:
    what lies above them within ``rise`` (m). Zero when nothing overhangs them, or when no shift
    of up to 15 cm clears it; the shift's path must not run into what stands beside them at
    their height (a drawer's walls): what stands lower than 1.5 cm over their bottom does not
    count, nor, when they first rise by ``climb`` (m), what stays 5 mm under their raised bottom.
    ``obj`` and the robot do not count. From per-geom world AABBs, 5 mm margins.
    """
    model, data = scene.model, scene.data
    parts = [(c, h + 0.005) for c, h in parts]
    robot = robot_body(scene)
    held = scene.base.obj_body_id[obj]
    above, beside = [], []
    for k in range(model.ngeom):
        b = int(model.geom_bodyid[k])
        if not is_collision_geom(model, k) or descends(model, b, held) or descends(model, b, robot):
            continue
        p = geom_points(model, data, k)
        lo, hi = p.min(0), p.max(0)
        if hi[2] < bottom + max(0.015, climb - 0.005) or lo[2] > top + rise:  # under them, or out of reach above
            continue
        (above if lo[2] > top else beside).append(((lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2))

    def hits(shift: np.ndarray, boxes: list) -> bool:
        return any(overlap(c + shift, h, box) for c, h in parts for box in boxes)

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


def side_opening(scene, target: str) -> np.ndarray | None:
    """Unit horizontal direction (3,) out of a region closed above but open at a side (a microwave).

    From rays cast from its centre; None for a region open above, or not a site.
    """
    if target not in scene.base.object_sites_dict:
        return None
    model, data = scene.model, scene.data
    centre = scene.sim.data.get_site_xpos(target).copy()
    if not 0 <= ray(model, data, centre, np.array([0.0, 0.0, 1.0])) < 0.3:
        return None
    ways = [np.array([np.cos(a), np.sin(a), 0.0]) for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)]
    free = [w for w in ways if not 0 <= ray(model, data, centre, w) < 0.5]
    if not free:
        return None
    frame = data.xmat[model.site_bodyid[model.site(target).id]].reshape(3, 3)
    faces = [sign * frame[:, k] for k in (0, 1) for sign in (1, -1)]  # the box's side normals
    return max(faces, key=lambda f: f @ np.mean(free, axis=0))  # facing the middle of the open arc
