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

from mugil_envs.scene import ARTICULATED_JOINT_TYPES
from mugil_envs.stages import Stage, StagePlan

__all__ = ["REACH_KINDS", "REACH_MARGIN", "StageTracker", "descends"]

REACH_MARGIN = 0.03
"""Gripper-to-geometry distance (m) under which a reach stage holds."""
REACH_KINDS = ("reach", "reach_handle", "reach_door", "reach_knob")


class StageTracker:
    """Stage predicates of ``plan`` on ``scene`` (a :class:`mugil_envs.scene.LiberoScene`)."""

    def __init__(self, plan: StagePlan, scene):
        self.plan = plan
        self.scene = scene
        self._geoms = {s.obj: self._geoms_of(s) for s in plan.stages if s.kind in REACH_KINDS}
        self._grasp_cache: dict[str, bool] = {}
        self.reset()

    @property
    def _model(self):
        """The raw MuJoCo model, read each time: a hard reset (sampled scenes) builds a new one."""
        return self.scene.sim.model._model

    def reset(self) -> None:
        """Forget progress (call after the scene is reset)."""
        self.depth = 0
        self.reached = [False] * self.plan.num_stages

    def update(self, success: bool = False) -> None:
        """Evaluate every stage predicate on the current state; latch flags, advance the depth.

        ``success`` (the task's BDDL goal holds) completes every stage: LIBERO counts an object
        as placed while the gripper may still hold it, which the ``place_*`` predicates do not.
        """
        self._grasp_cache.clear()  # one contact scan per object per step
        holds = [success or self._holds(s) for s in self.plan.stages]
        self.reached = [r or h for r, h in zip(self.reached, holds, strict=True)]
        while self.depth < self.plan.num_stages and holds[self.depth]:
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

    def _holds(self, s: Stage) -> bool:
        if s.kind in REACH_KINDS:
            return self._gripper_distance(s.obj) < REACH_MARGIN
        if s.kind == "grasp":
            return self._grasped(s.obj)
        if s.kind == "carry":
            return self._grasped(s.obj) and self._over(s.obj, s.target)
        if s.kind in ("place_on", "place_in"):
            return self._goal(s) and not self._grasped(s.obj)
        return self._goal(s)  # open, close, turn_on, turn_off, push

    def _goal(self, s: Stage) -> bool:
        return bool(self.scene.base._eval_predicate(list(s.goal)))

    def _grasped(self, obj: str) -> bool:
        if obj not in self._grasp_cache:
            base = self.scene.base
            grasp = base._check_grasp(gripper=base.robots[0].gripper, object_geoms=base.objects_dict[obj])
            self._grasp_cache[obj] = bool(grasp)
        return self._grasp_cache[obj]

    def _eef(self) -> np.ndarray:
        robot = self.scene.base.robots[0]
        return self.scene.sim.data.site_xpos[robot.eef_site_id]

    def _gripper_distance(self, obj: str) -> float:
        """Distance from the grip site to the nearest geom's box (boxes) or bounding sphere (others)."""
        data, model = self.scene.sim.data._data, self._model
        eef = self._eef()
        best = np.inf
        for g in self._geoms[obj]:
            local = data.geom_xmat[g].reshape(3, 3).T @ (eef - data.geom_xpos[g])
            if model.geom_type[g] == 6:  # mjGEOM_BOX
                best = min(best, float(np.linalg.norm(np.maximum(np.abs(local) - model.geom_size[g], 0.0))))
            else:
                best = min(best, max(0.0, float(np.linalg.norm(local)) - float(model.geom_rbound[g])))
        return best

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
        model = self._model
        # reach: a movable object; reach_handle / _door / _knob: the body the fixture's joint moves
        root = self.scene.base.obj_body_id[s.obj] if s.kind == "reach" else self._moving_body(s.obj)
        bodies = {root} | {b for b in range(model.nbody) if descends(model, b, root)}
        return [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and model.geom_contype[g]]

    def _moving_body(self, name: str) -> int:
        base, model = self.scene.base, self.scene.sim.model
        holder = base.object_sites_dict.get(name) or base.get_object(name)
        joints = [j for j in holder.joints if model._model.jnt_type[model.joint_name2id(j)] in ARTICULATED_JOINT_TYPES]
        if not joints:
            raise ValueError(f"{name} has no slide or hinge joint to act on")
        return int(model._model.jnt_bodyid[model.joint_name2id(joints[0])])


def descends(model, body: int, root: int) -> bool:
    """Whether ``body`` is ``root`` or below it in the kinematic tree (the world body never is)."""
    while body not in (0, root):
        body = int(model.body_parentid[body])
    return body == root and body != 0
