"""``StageTracker``: evaluates a task's stage predicates on the live simulator every step.

Two views of progress, both reported in ``info``:

* ``stages_reached``: one latched flag per stage, set the first time its predicate holds,
  in any order (RoboEval-style);
* ``stage``: the ordered prefix depth — stage ``k`` completes only once stages ``0..k-1`` have,
  and while it is the current one. Its fine instruction is the one in force.

Poses are read from the simulator at every call (fixtures jitter with the seed).
"""

from __future__ import annotations

import numpy as np

from mugil_envs.constants import ARTICULATED_JOINT_TYPES
from mugil_envs.tasks.stages import Stage, StagePlan

__all__ = ["REACH_KINDS", "REACH_MARGIN", "StageTracker"]

REACH_MARGIN = 0.03
"""Gripper-to-geometry distance (m) under which a reach stage holds."""
REACH_KINDS = ("reach", "reach_handle", "reach_door", "reach_knob")


class StageTracker:
    """Stage predicates of ``plan`` on ``scene`` (a :class:`mugil_envs.sim.scene.LiberoScene`)."""

    def __init__(self, plan: StagePlan, scene):
        self.plan = plan
        self.scene = scene
        self._geoms = {s.obj: self._geom_shapes(self._geoms_of(s)) for s in plan.stages if s.kind in REACH_KINDS}
        self._grasp_cache: dict[str, bool] = {}
        self.reset()

    def reset(self) -> None:
        """Forget progress (call after the scene is reset)."""
        self.depth = 0
        self.reached = [False] * self.plan.num_stages

    def update(self, success: bool = False) -> None:
        """Evaluate every stage predicate on the current state; latch flags, advance the depth.

        ``success`` (the task's BDDL goal holds) completes every stage: LIBERO counts an object
        as placed while the gripper may still hold it, which the ``place_*`` predicates do not.

        A predicate is evaluated only where its value can change what is reported: a stage not yet
        reached, and the stages from the current depth on while the depth advances. Stages below the
        depth are latched and are not evaluated again.
        """
        self._grasp_cache.clear()  # one contact scan per object per step
        stages, n = self.plan.stages, self.plan.num_stages
        if success:
            self.reached, self.depth = [True] * n, n
            return
        reached = self.reached
        holds: dict[int, bool] = {}
        for k in range(self.depth, n):
            if not reached[k]:
                holds[k] = reached[k] = self.holds(stages[k])
        while self.depth < n:
            k = self.depth
            if k not in holds:
                holds[k] = self.holds(stages[k])
            if not holds[k]:
                break
            self.depth += 1

    @property
    def progress(self) -> float:
        """Ordered stage progress in [0, 1]."""
        return self.depth / self.plan.num_stages

    def info(self) -> dict:
        """The stage fields of the env's ``info``."""
        n = self.plan.num_stages
        stage = self.plan.stages[min(self.depth, n - 1)]
        return {
            "stage": self.depth,
            "stage_name": "done" if self.depth >= n else stage.name,
            "num_stages": n,
            "stages_reached": list(self.reached),
            "stage_progress": self.progress,
            "instruction": self.plan.instruction(self.depth),
        }

    # --- predicates -------------------------------------------------------------------------

    def holds(self, s: Stage) -> bool:
        """Whether stage ``s``'s predicate holds now (a reach within the margin, a grasp, a carry, a goal atom)."""
        if s.kind in REACH_KINDS:
            return self._gripper_distance(s.obj) < REACH_MARGIN
        if s.kind == "grasp":
            return self.is_grasped(s.obj)
        if s.kind == "carry":
            return self.is_grasped(s.obj) and self._over(s.obj, s.target)
        if s.kind in ("place_on", "place_in"):
            return self.goal_holds(s) and not self.is_grasped(s.obj)
        return self.goal_holds(s)  # open, close, turn_on, turn_off, push

    def goal_holds(self, s: Stage) -> bool:
        """Whether stage ``s``'s BDDL goal atom holds now."""
        return self.scene.eval_predicate(s.goal)

    def is_grasped(self, obj: str) -> bool:
        """Whether the robot holds ``obj`` (one contact scan per object between two :meth:`update` calls)."""
        if obj not in self._grasp_cache:
            self._grasp_cache[obj] = self.scene.is_grasped(obj)
        return self._grasp_cache[obj]

    def _eef(self) -> np.ndarray:
        robot = self.scene.base.robots[0]
        return self.scene.sim.data.site_xpos[robot.eef_site_id]

    def _geom_shapes(self, geoms: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(ids, is_box, half_sizes, bounding radii)`` of ``geoms``, read once per tracker."""
        model = self.scene.model
        ids = np.asarray(geoms, dtype=np.int64)
        return ids, model.geom_type[ids] == 6, np.array(model.geom_size[ids]), np.array(model.geom_rbound[ids])  # BOX

    def _gripper_distance(self, obj: str) -> float:
        """Distance from the grip site to the nearest geom's box (boxes) or bounding sphere (others)."""
        data = self.scene.data
        ids, is_box, size, rbound = self._geoms[obj]
        if not len(ids):
            return np.inf
        offset = self._eef() - data.geom_xpos[ids]  # (k, 3), in each geom's frame below: R^T (eef - p)
        local = np.einsum("kji,kj->ki", data.geom_xmat[ids].reshape(-1, 3, 3), offset)
        box = np.linalg.norm(np.maximum(np.abs(local) - size, 0.0), axis=1)
        sphere = np.maximum(np.linalg.norm(local, axis=1) - rbound, 0.0)
        return float(np.min(np.where(is_box, box, sphere)))

    def _over(self, obj: str, target: str) -> bool:
        """Whether ``obj`` is above ``target``'s footprint (site box or object radius)."""
        base, data = self.scene.base, self.scene.sim.data
        pos = data.body_xpos[base.obj_body_id[obj]]
        if target in base.object_sites_dict:
            site = base.object_sites_dict[target]
            centre = data.get_site_xpos(target)
            local = data.get_site_xmat(target).T @ (pos - centre)
            return bool(np.all(np.abs(local[:2]) < np.abs(np.asarray(site.size[:2]))) and local[2] > 0)
        centre = data.body_xpos[base.obj_body_id[target]]
        radius = base.get_object(target).horizontal_radius
        return bool(np.linalg.norm(pos[:2] - centre[:2]) < radius and pos[2] > centre[2])

    def _geoms_of(self, s: Stage) -> list[int]:
        """Geoms a reach stage approaches: the object's, or the moving part of a fixture."""
        # reach: a movable object; reach_handle / _door / _knob: the body the fixture's joint moves
        root = self.scene.base.obj_body_id[s.obj] if s.kind == "reach" else self.moving_body(s.obj)
        return self.scene.collision_geoms(root)

    def moving_body(self, name: str) -> int:
        """The body that fixture ``name``'s (first) slide or hinge joint moves: a drawer, door or knob."""
        base, names, model = self.scene.base, self.scene.sim.model, self.scene.model
        holder = base.object_sites_dict.get(name) or base.get_object(name)
        joints = [j for j in holder.joints if model.jnt_type[names.joint_name2id(j)] in ARTICULATED_JOINT_TYPES]
        if not joints:
            raise ValueError(f"{name} has no slide or hinge joint to act on")
        return int(model.jnt_bodyid[names.joint_name2id(joints[0])])
