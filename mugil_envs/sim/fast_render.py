"""``render_quality="fast"``: a render-only copy of the physics model with decimated visual meshes.

The copy is compiled once per physics model from the same MJCF with every mesh that only visual
geoms use replaced by its decimated, cached ``.msh`` (:mod:`mugil_envs.sim.meshes`). Multisampling
stays on: without it, edges alone cost ~10 dB PSNR against ``full`` at 128².

Before each frame the physics state is mirrored into the copy: joint positions, mocap poses,
and the model fields LIBERO edits at run time (fixture placement writes ``body_pos`` /
``body_quat``; robosuite recolours geoms and sites). Physics never sees the copy.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Collection
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

from mugil_envs.sim.meshes import decimated_file, file_digest

__all__ = [
    "DEFAULT_MAX_FACES",
    "DEFAULT_MIN_FRACTION",
    "WHOLE_MESHES",
    "FastRenderModel",
    "visual_only_meshes",
    "whole_meshes",
]

DEFAULT_MAX_FACES = 1000
DEFAULT_MIN_FRACTION = 0.1
"""Faces kept per visual mesh in ``fast``: ``max(DEFAULT_MAX_FACES, DEFAULT_MIN_FRACTION * faces)``.

The fraction keeps thin scanned shells (LIBERO's 66k-face basket) intact; both were chosen by
``python -m benchmarks.perf.fidelity`` and ``python -m benchmarks.perf.env_speed``."""

WHOLE_MESHES = Path(__file__).parent / "data" / "whole_meshes.json"
"""The visual meshes ``fast`` draws whole, chosen per mesh by ``python -m benchmarks.perf.fidelity --choose``:
those whose decimation cost a task's agentview frame the most PSNR (a scene's background, a woven basket)."""

_MIRRORED_FIELDS = ("body_pos", "body_quat", "geom_rgba", "site_rgba")


@cache
def whole_meshes() -> frozenset[str]:
    """Digests of the mesh files in :data:`WHOLE_MESHES` (empty when the file is absent)."""
    if not WHOLE_MESHES.exists():
        return frozenset()
    return frozenset(json.loads(WHOLE_MESHES.read_text())["meshes"])


class FastRenderModel:
    """Render-only twin of ``physics`` (compiled from ``xml``) with decimated visual meshes.

    ``whole``: digests (:func:`~mugil_envs.sim.meshes.file_digest`) of mesh files drawn whole;
    default :func:`whole_meshes`, the measured table.
    """

    def __init__(
        self,
        xml: str,
        physics: mujoco.MjModel,
        max_faces: int = DEFAULT_MAX_FACES,
        min_fraction: float = DEFAULT_MIN_FRACTION,
        whole: Collection[str] | None = None,
    ):
        self.xml = xml
        """The MJCF the twin was compiled from (a model compiled from the same one can keep the twin)."""
        whole = whole_meshes() if whole is None else frozenset(whole)
        visual_only, textured = visual_only_meshes(physics), _textured_meshes(physics)
        root = ET.fromstring(xml)
        for mesh in root.iter("mesh"):
            name = mesh.get("name")
            source = mesh.get("file")
            if name in visual_only and source and file_digest(source) not in whole:
                mesh.set("file", str(decimated_file(source, max_faces, min_fraction, texcoords=name in textured)))
        self.model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
        if (self.model.nq, self.model.nbody, self.model.ngeom) != (physics.nq, physics.nbody, physics.ngeom):
            raise RuntimeError("the decimated render model does not mirror the physics model's structure")
        self.data = mujoco.MjData(self.model)
        self.num_faces = int(self.model.mesh_facenum.sum())

    def sync(self, physics: mujoco.MjModel, data: mujoco.MjData) -> mujoco.MjData:
        """Mirror ``data``'s state into the twin and compute its poses; returns the twin's data."""
        for field in _MIRRORED_FIELDS:
            np.copyto(getattr(self.model, field), getattr(physics, field))
        twin = self.data
        twin.qpos[:] = data.qpos
        twin.mocap_pos[:] = data.mocap_pos
        twin.mocap_quat[:] = data.mocap_quat
        mujoco.mj_kinematics(self.model, twin)
        mujoco.mj_comPos(self.model, twin)
        mujoco.mj_camlight(self.model, twin)
        return twin


def _textured_meshes(model: mujoco.MjModel) -> set[str]:
    """Names of meshes drawn with a textured material (the others need no texture coordinates)."""
    return {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MESH, int(model.geom_dataid[g]))
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        and model.geom_matid[g] >= 0
        and model.mat_texid[model.geom_matid[g]] >= 0
    }


def visual_only_meshes(model: mujoco.MjModel) -> set[str]:
    """Names of meshes no collision geom (group 0) uses: the only ones safe to change."""
    used_by_collision = {
        int(model.geom_dataid[g])
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and model.geom_group[g] == 0
    }
    return {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MESH, i) for i in range(model.nmesh) if i not in used_by_collision
    }
