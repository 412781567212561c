"""Expert demos in LIBERO's HDF5 layout: generation (resumable), the reader on both kinds of file, replay."""

import shutil

import h5py
import numpy as np
import pytest

import mugil_envs  # noqa: F401
from mugil_envs.constants import STATE_DIM
from mugil_envs.demos import DemoFileError, load
from mugil_envs.demos.generate import demo_path, generate_task
from mugil_envs.demos.replay import replay_demo
from mugil_envs.tasks.suites import get_task

pytestmark = pytest.mark.sim
TASK = get_task("LIBERO-Object", 0)


@pytest.fixture(scope="module")
def demo_dir(expert_demos):
    out, task = expert_demos
    assert task == TASK
    return out


def test_generated_file_follows_the_libero_layout_with_labels(demo_dir):
    with load(demo_path(demo_dir, TASK), expect_task=TASK) as f:
        assert f.num_demos == 2 and f.has_labels() and f.attrs["render_quality"] == "fast"
        demo = f.demo(0)
        t = int(demo.attrs["num_samples"])
        assert demo["obs/agentview_rgb"].shape == (t, 32, 32, 3) and demo["actions"].shape == (t, 7)
        assert demo["obs/object_state"].shape == (t, STATE_DIM) and np.abs(demo["obs/object_state"][0]).max() > 0
        assert np.abs(demo["actions"][()]).max() <= 1.0
        np.testing.assert_array_equal(demo.attrs["init_state"], demo["states"][0])
        labels = f.labels(0)
        assert labels["stage"][0] == 0 and np.all(np.diff(labels["stage"]) >= 0) and labels["stage"][-1] == 3
        assert labels["stage_names"][0] == "reach:alphabet_soup_1" and "grasp" in labels["primitive_names"]
        assert f.attrs["total"] == sum(int(f.demo(i).attrs["num_samples"]) for i in range(2))


def test_demos_start_from_sampled_scenes_not_the_evaluation_init_states(demo_dir):
    """Held-out training data: no demo's scene, as placed before settling, is one of the task's 50 init states.

    The recorded first row comes after the settle steps, so the comparison is on the placement the
    demo's reset drew (``placement_state``), object by object, within 1 mm. The same check on a
    reset that loads a fixed init state finds it, so the check can fail.
    """
    import gymnasium as gym

    from mugil_envs.demos.generate import DEMO_SEED_NAMESPACE, demo_seed

    env = gym.make("MuGIL/LIBERO-Object", task_id=TASK.index, obs_mode="state")
    try:
        env.reset(seed=0, options={"init_state": 7})
        scene = env.unwrapped.scene
        fixed = [scene.object_positions(s) for s in scene.init_states]

        def nearest(state) -> float:  # max object offset to the closest init state, metres
            placed = scene.object_positions(state)
            return min(float(np.abs(placed - q).max()) for q in fixed)

        assert nearest(env.unwrapped.placement_state) < 1e-6  # a fixed init state is found
        with load(demo_path(demo_dir, TASK)) as f:
            drawn = f.attrs["initial_states"]
            assert drawn["source"] == "sampled" and drawn["seed_namespace"] == DEMO_SEED_NAMESPACE
            for i in range(f.num_demos):
                attrs = f.demo(i).attrs
                assert attrs["init_source"] == "sampled"
                assert attrs["reset_seed"] == demo_seed(TASK, drawn["attempts"][i])
                assert nearest(attrs["placement_state"]) > 1e-3
    finally:
        env.close()


def test_replay_reproduces_success(demo_dir):
    with load(demo_path(demo_dir, TASK)) as f:
        assert all(replay_demo(f, i) for i in range(f.num_demos))


def test_rerun_resumes_without_duplicates(demo_dir, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(demo_dir, out)
    demo_path(out, TASK).unlink()  # as if killed after the parts, before the task file
    first_part = next((out / ".parts" / TASK.name).glob("attempt_0.hdf5"))
    stamp = first_part.stat().st_mtime_ns
    result = generate_task(TASK, out, num_demos=2, size=32)
    assert result["written"] == 2 and first_part.stat().st_mtime_ns == stamp  # nothing re-recorded
    with load(demo_path(out, TASK)) as a, load(demo_path(demo_dir, TASK)) as b:
        np.testing.assert_array_equal(a.demo(1)["actions"][()], b.demo(1)["actions"][()])


def _official_file(path, task, demo) -> None:
    """A file as LIBERO's ``scripts/create_dataset.py`` writes one, with h5py alone (not our writer)."""
    import json
    from pathlib import Path

    bddl = f"libero/bddl_files/{Path(task.bddl_file).parent.name}/{Path(task.bddl_file).name}"  # LIBERO: absolute
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_name"] = "Libero_Tabletop_Manipulation"
        data.attrs["problem_info"] = json.dumps(
            {
                "problem_name": "libero_tabletop_manipulation",
                "domain_name": "robosuite",
                "language_instruction": task.language,
            }
        )
        data.attrs["macros_image_convention"] = "opengl"
        data.attrs["bddl_file_name"] = bddl
        data.attrs["bddl_file_content"] = "(define (problem LIBERO_Tabletop_Manipulation))"
        data.attrs["env_args"] = json.dumps({"type": 1, "bddl_file": bddl, "env_kwargs": {"control_freq": 20}})
        group = data.create_group("demo_0")
        obs = group.create_group("obs")
        ee = demo["obs"]["ee_states"]
        for name in ("gripper_states", "joint_states", "ee_states", "agentview_rgb", "eye_in_hand_rgb"):
            obs.create_dataset(name, data=demo["obs"][name])
        obs.create_dataset("ee_pos", data=ee[:, :3])
        obs.create_dataset("ee_ori", data=ee[:, 3:])
        for name in ("actions", "states", "robot_states"):
            group.create_dataset(name, data=demo[name])
        t = len(demo["actions"])
        flags = np.zeros(t, np.uint8)
        flags[-1] = 1
        group.create_dataset("rewards", data=flags)
        group.create_dataset("dones", data=flags)
        group.attrs["num_samples"] = t
        group.attrs["model_file"] = "<mujoco/>"
        group.attrs["init_state"] = demo["states"][0]
        data.attrs["num_demos"] = 1
        data.attrs["total"] = t


def test_reader_accepts_an_official_file_without_labels(demo_dir, tmp_path):
    with load(demo_path(demo_dir, TASK)) as f:
        g = f.demo(0)
        demo = {k: g[k][()] for k in ("actions", "states", "robot_states")}
        demo["obs"] = {k: g["obs"][k][()] for k in g["obs"]}
    official = tmp_path / "official_demo.hdf5"
    _official_file(official, TASK, demo)
    with load(official, expect_task=TASK) as f:
        assert f.num_demos == 1 and not f.has_labels() and f.task == TASK
        np.testing.assert_array_equal(f.demo(0)["actions"][()], demo["actions"])
        assert f.attrs.get("obs_convention") is None  # an official file: the observation after each action
        with pytest.raises(DemoFileError, match="no 'mugil' label group"):
            f.labels(0)


def test_bad_files_give_clear_errors(demo_dir, tmp_path):
    source = demo_path(demo_dir, TASK)
    truncated = tmp_path / "truncated.hdf5"
    truncated.write_bytes(source.read_bytes()[:5000])
    with pytest.raises(DemoFileError, match="not a readable HDF5 file"):
        load(truncated)
    with pytest.raises(DemoFileError, match="expected demos of LIBERO-10 task 3"):
        load(source, expect_task=get_task("LIBERO-10", 3))
    broken = tmp_path / "broken.hdf5"
    shutil.copy(source, broken)
    with h5py.File(broken, "a") as f:
        del f["data/demo_1/obs/joint_states"]
    with pytest.raises(DemoFileError, match="demo_1 lacks the dataset 'obs/joint_states'"):
        load(broken)
    with h5py.File(broken, "a") as f:
        del f["data/demo_1"]
    with pytest.raises(DemoFileError, match="num_demos says 2, found 1"):
        load(broken)
    with pytest.raises(DemoFileError, match="no such demonstration file"):
        load(tmp_path / "missing.hdf5")


def test_state_only_demos_record_no_frames_and_train_a_state_policy(tmp_path):
    """Made in this process (``workers=0``, as `benchmarks.run --workers 0` makes them)."""
    from agents.data import DemoDataset
    from mugil_envs.demos.generate import generate_tasks

    with pytest.raises(ValueError, match="non-negative int"):
        generate_tasks([TASK], tmp_path, 1, 128, "fast", workers=-1)
    [(_, _, result)] = generate_tasks([TASK], tmp_path, 1, 128, "fast", workers=0, cameras=())
    with load(result["path"], expect_task=TASK) as f:
        assert f.attrs["cameras"] == [] and f.attrs["env_args"]["env_kwargs"]["obs_mode"] == "state"
        obs = f.demo(0)["obs"]
        assert "agentview_rgb" not in obs and "eye_in_hand_rgb" not in obs
        t = int(f.demo(0).attrs["num_samples"])
        assert obs["object_state"].shape == (t, STATE_DIM)
    data = DemoDataset(tmp_path, obs_mode="state", future_offset=None)
    assert len(data) == t and data.camera_size is None


def test_one_camera_demos_hold_its_frames_only_and_annotate(tmp_path):
    """The study's image variant records the agentview alone: the file is valid without a wrist camera."""
    from agents.data import DemoDataset
    from mugil_envs.annotate.pipeline import annotate_dir
    from mugil_envs.annotate.template import TemplateGenerator

    result = generate_task(TASK, tmp_path / "demos", num_demos=1, size=32, cameras=("agentview",))
    with load(result["path"], expect_task=TASK) as f:
        obs = f.demo(0)["obs"]
        assert f.attrs["cameras"] == ["agentview"] and "eye_in_hand_rgb" not in obs
        assert obs["agentview_rgb"].shape[1:] == (32, 32, 3)
    with h5py.File(result["path"], "a") as f:  # a recorded camera's frames missing: refused by name
        frames = f["data/demo_0/obs/agentview_rgb"][:]
        del f["data/demo_0/obs/agentview_rgb"]
    with pytest.raises(DemoFileError, match="lacks the dataset 'obs/agentview_rgb'"):
        load(result["path"])
    with h5py.File(result["path"], "a") as f:
        f["data/demo_0/obs/agentview_rgb"] = frames
    annotate_dir(tmp_path / "demos", tmp_path / "annotated", TemplateGenerator(), progress=False)
    data = DemoDataset(tmp_path / "annotated", obs_mode="rgb", cameras=("agentview",), future_offset=None)
    assert len(data) == len(frames) and data.camera_size == 32
