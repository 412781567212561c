"""Decimated meshes, their disk cache, and ``render_quality="fast"`` frames against ``"full"``."""

import os
import shutil
import struct
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mugil_envs  # noqa: F401
from benchmarks.perf.fidelity import psnr, ssim
from mugil_envs.constants import OBS_AGENTVIEW
from mugil_envs.sim.meshes import Mesh, decimate, decimated_file, read_mesh, write_msh


@pytest.fixture(scope="module")
def bowl_obj() -> Path:
    from libero.libero import get_libero_path

    assets = Path(get_libero_path("assets"))
    return next(assets.rglob("akita_black_bowl/akita_black_bowl.obj"))


def test_decimate_caps_faces_and_keeps_texture_coordinates(bowl_obj):
    mesh = read_mesh(bowl_obj)
    small = decimate(mesh, 500)
    assert len(mesh.faces) > 10_000 and 100 < len(small.faces) <= 500
    assert small.texcoords.shape == (len(small.vertices), 2)
    assert small.texcoords.min() >= mesh.texcoords.min() and small.texcoords.max() <= mesh.texcoords.max()
    assert small.faces.max() < len(small.vertices)
    extent = np.ptp(mesh.vertices, axis=0)
    np.testing.assert_allclose(np.ptp(small.vertices, axis=0), extent, rtol=0.05)  # same shape, fewer faces


def test_msh_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    mesh = Mesh(
        rng.random((5, 3), np.float32), np.array([[0, 1, 2], [2, 3, 4]], np.int32), rng.random((5, 2), np.float32)
    )
    write_msh(mesh, tmp_path / "m.msh")
    back = read_mesh(tmp_path / "m.msh")
    for a, b in ((mesh.vertices, back.vertices), (mesh.faces, back.faces), (mesh.texcoords, back.texcoords)):
        np.testing.assert_array_equal(a, b)


def test_cache_is_reused_and_keyed_by_content_and_budget(bowl_obj, tmp_path, monkeypatch):
    monkeypatch.setenv("MUGIL_CACHE", str(tmp_path / "cache"))
    first = decimated_file(bowl_obj, 300)
    stamp = first.stat().st_mtime_ns
    assert decimated_file(bowl_obj, 300) == first and first.stat().st_mtime_ns == stamp  # not rebuilt
    assert decimated_file(bowl_obj, 400) != first
    edited = tmp_path / "bowl.obj"
    shutil.copy(bowl_obj, edited)
    with open(edited, "a") as f:
        f.write("\n# edited\n")
    assert decimated_file(edited, 300) != first
    assert sorted(p.suffix for p in (tmp_path / "cache" / "meshes").iterdir()) == [".msh"] * 3  # no temp files left


def test_bad_mesh_files_raise_clear_errors(tmp_path):
    truncated = tmp_path / "t.msh"
    truncated.write_bytes(struct.pack("4i", 10, 0, 0, 4) + b"\0" * 12)
    with pytest.raises(ValueError, match="need 184 bytes, the file has 28"):
        read_mesh(truncated)
    (tmp_path / "m.ply").write_text("ply")
    with pytest.raises(ValueError, match="expected a .obj, .stl or .msh"):
        read_mesh(tmp_path / "m.ply")
    with pytest.raises(ValueError, match="max_faces must be at least 4"):
        decimate(Mesh(np.zeros((3, 3), np.float32), np.array([[0, 1, 2]], np.int32)), 0)


@pytest.mark.sim
def test_fast_frames_are_close_to_full_but_drawn_from_fewer_faces():
    envs = {q: gym.make("MuGIL/LIBERO-Object", task_id=0, render_quality=q) for q in ("full", "fast")}
    try:
        frames = {q: env.reset(seed=0, options={"init_state": 0})[0][OBS_AGENTVIEW] for q, env in envs.items()}
        value = psnr(frames["full"], frames["fast"])
        assert 27 < value < float("inf") and ssim(frames["full"], frames["fast"]) > 0.9
        fast_scene = envs["fast"].unwrapped.scene
        assert fast_scene.render_model.num_faces < 0.5 * int(fast_scene.model.mesh_facenum.sum())
    finally:
        for env in envs.values():
            env.close()


@pytest.mark.sim
def test_a_mesh_in_the_whole_table_is_drawn_whole_and_the_others_decimated():
    import xml.etree.ElementTree as ET

    import mujoco

    from mugil_envs.sim.fast_render import FastRenderModel, visual_only_meshes
    from mugil_envs.sim.meshes import file_digest

    env = gym.make("MuGIL/LIBERO-Object", task_id=0, render_quality="fast")
    try:
        env.reset(seed=0, options={"init_state": 0})
        scene = env.unwrapped.scene
        model, xml = scene.model, scene.base.model.get_xml()
        faces = {
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MESH, i): int(model.mesh_facenum[i])
            for i in range(model.nmesh)
        }
        files = {m.get("name"): m.get("file") for m in ET.fromstring(xml).iter("mesh")}
        biggest = max((m for m in visual_only_meshes(model) if files.get(m)), key=faces.get)
        decimated = FastRenderModel(xml, model, whole=())
        kept = FastRenderModel(xml, model, whole={file_digest(files[biggest])})

        def twin_faces(twin):
            return {
                mujoco.mj_id2name(twin.model, mujoco.mjtObj.mjOBJ_MESH, i): int(twin.model.mesh_facenum[i])
                for i in range(twin.model.nmesh)
            }

        assert twin_faces(decimated)[biggest] < faces[biggest] == twin_faces(kept)[biggest]
        others = [
            m for m in visual_only_meshes(model) if files.get(m) not in (None, files[biggest]) and faces[m] > 1000
        ]
        assert others and all(twin_faces(kept)[m] == twin_faces(decimated)[m] < faces[m] for m in others)
    finally:
        env.close()


def test_render_quality_is_validated():
    with pytest.raises(ValueError, match="render_quality must be one of"):
        gym.make("MuGIL/LIBERO-Goal", render_quality="medium")
    assert os.environ["MUJOCO_GL"]  # configured at import


def test_a_hard_reset_keeps_the_fast_twin_and_draws_what_a_fresh_scene_draws():
    """A sampled scene rebuilds the physics model; the twin compiled from the same MJCF stays, and so do the frames."""
    kwargs = dict(task_id=0, obs_mode="rgb", cameras=("agentview",), camera_size=64, render_quality="fast")
    kept, fresh = gym.make("MuGIL/LIBERO-Goal", **kwargs), gym.make("MuGIL/LIBERO-Goal", **kwargs)
    try:
        kept.reset(seed=0, options={"init_state": "sampled"})
        scene = kept.unwrapped.scene
        twin, first_model = scene.render_model, scene.model
        obs = kept.reset(seed=1, options={"init_state": "sampled"})[0]
        assert scene.model is not first_model  # the hard reset compiled a new physics model
        assert scene.render_model is twin
        expected = fresh.reset(seed=1, options={"init_state": "sampled"})[0]
        assert fresh.unwrapped.scene.render_model is not twin
        np.testing.assert_array_equal(obs[OBS_AGENTVIEW], expected[OBS_AGENTVIEW])
        action = np.zeros(7)
        for _ in range(3):
            a, b = kept.step(action)[0], fresh.step(action)[0]
        np.testing.assert_array_equal(a[OBS_AGENTVIEW], b[OBS_AGENTVIEW])
    finally:
        kept.close()
        fresh.close()
