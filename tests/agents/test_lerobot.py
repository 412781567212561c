"""LeRobotDataset v3.0 export and import (``mugil_envs.demos.lerobot``), checked against the HDF5 it came from.

LeRobot itself (0.4-0.6) does not install beside this project's Python 3.11 and CPU torch, so its
reader runs where it is importable: in this interpreter, or in the one ``MUGIL_LEROBOT_PYTHON``
names (a Python with lerobot installed); otherwise that test is skipped and says why. The schema
test checks the files against LeRobot's documented v3.0 layout either way.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import textwrap

import h5py
import numpy as np
import pytest

from mugil_envs.demos import DemoFileError, find_demo_files, load
from mugil_envs.demos.lerobot import CODEBASE_VERSION, FPS, is_lerobot_dataset, open_lerobot
from mugil_envs.demos.lerobot_export import write_lerobot
from mugil_envs.frames import flip

pq = pytest.importorskip("pyarrow.parquet")

INDEX = {
    "timestamp": "float32",
    "frame_index": "int64",
    "episode_index": "int64",
    "index": "int64",
    "task_index": "int64",
}
EPISODE_COLUMNS = {
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
    "meta/episodes/chunk_index",
    "meta/episodes/file_index",
}
STATS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")


@pytest.fixture(scope="module")
def exported(annotated_demos, tmp_path_factory):
    """The shared annotated demos (LIBERO-Object 0, 2 demos, both 32 px cameras) as a LeRobotDataset."""
    return write_lerobot(annotated_demos, tmp_path_factory.mktemp("lerobot") / "libero", progress=False)


def _hdf5_demos(folder):
    (path,) = find_demo_files(folder)
    with load(path) as f:
        return (
            f.task,
            [
                {
                    "actions": f.demo(i)["actions"][()],
                    "agentview": f.demo(i)["obs/agentview_rgb"][()],
                    "wrist": f.demo(i)["obs/eye_in_hand_rgb"][()],
                    "ee": f.demo(i)["obs/ee_states"][()],
                    "gripper": f.demo(i)["obs/gripper_states"][()],
                    **f.labels(i),
                }
                for i in range(f.num_demos)
            ],
            f.attrs.get("image_flip", "vertical"),
        )


def test_the_export_follows_lerobots_v3_layout(exported):
    assert is_lerobot_dataset(exported) and not (exported.parent / f".{exported.name}.partial").exists()
    assert json.loads((exported / "meta" / "mugil.json").read_text())["obs_convention"] == "pre-action"
    info = json.loads((exported / "meta" / "info.json").read_text())
    assert info["codebase_version"] == CODEBASE_VERSION and info["fps"] == FPS == 20
    features = info["features"]
    assert set(INDEX) <= set(features) and all(features[k]["dtype"] == v for k, v in INDEX.items())
    (data,) = sorted((exported / "data").rglob("*.parquet"))
    assert data.relative_to(exported).as_posix() == info["data_path"].format(chunk_index=0, file_index=0)
    table = pq.read_table(data)
    assert table.column_names == list(features)  # every feature a column, in the declared order
    for name, spec in features.items():
        kind = table.schema.field(name).type
        if spec["dtype"] == "image":
            assert str(kind) == "struct<bytes: binary, path: string>" and spec["shape"] == [32, 32, 3]
        elif spec["shape"] == [1]:
            assert str(kind) == {"float32": "float", "int64": "int64"}[spec["dtype"]], name
        else:
            assert kind.list_size == spec["shape"][0] and str(kind.value_type) == "float", name
    hf = json.loads(table.schema.metadata[b"huggingface"])["info"]["features"]
    assert hf["observation.images.image"] == {"_type": "Image"} and hf["action"]["length"] == 7
    assert features["observation.state"]["shape"] == [8] and features["observation.proprio"]["shape"] == [16]
    # the index features are consistent, and meta/ agrees with the data
    index, episode = table.column("index").to_numpy(), table.column("episode_index").to_numpy()
    np.testing.assert_array_equal(index, np.arange(len(table)))
    assert info["total_frames"] == len(table) and info["total_episodes"] == 2 == len(np.unique(episode))
    np.testing.assert_allclose(table.column("timestamp").to_numpy(), table.column("frame_index").to_numpy() / FPS)
    episodes = pq.read_table(exported / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pydict()
    assert EPISODE_COLUMNS <= set(episodes)
    assert all(f"stats/{name}/{s}" in episodes for name in features for s in STATS)
    for e, start, stop, length in zip(
        episodes["episode_index"],
        episodes["dataset_from_index"],
        episodes["dataset_to_index"],
        episodes["length"],
        strict=True,
    ):
        assert stop - start == length == int((episode == e).sum()) and (episode[start:stop] == e).all()
    for name, key in (("tasks", "task"), ("subtasks", "subtask")):
        meta_table = pq.read_table(exported / "meta" / f"{name}.parquet")
        assert json.loads(meta_table.schema.metadata[b"pandas"])["index_columns"] == [key]  # pandas: index = text
    stats = json.loads((exported / "meta" / "stats.json").read_text())
    actions = np.stack(table.column("action").to_pylist())
    np.testing.assert_allclose(stats["action"]["mean"], actions.mean(0), atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], actions.std(0), atol=1e-6)
    assert stats["action"]["count"] == [len(table)] and np.array(stats["observation.images.image"]["mean"]).shape == (
        3,
        1,
        1,
    )


def test_frames_actions_and_subtasks_come_back_as_the_hdf5_has_them(exported, annotated_demos):
    task, demos, stored = _hdf5_demos(annotated_demos)
    table = pq.read_table(next((exported / "data").rglob("*.parquet")))
    subtasks = pq.read_table(exported / "meta" / "subtasks.parquet").to_pydict()
    text = dict(zip(subtasks["subtask_index"], subtasks["subtask"], strict=True))
    tasks = pq.read_table(exported / "meta" / "tasks.parquet").to_pydict()
    assert tasks["task"] == [task.language]
    episode = table.column("episode_index").to_numpy()
    for e, demo in enumerate(demos):
        rows = table.filter(episode == e)
        np.testing.assert_array_equal(np.stack(rows.column("action").to_pylist()), demo["actions"].astype(np.float32))
        state = np.stack(rows.column("observation.state").to_pylist())
        np.testing.assert_array_equal(state, np.concatenate([demo["ee"], demo["gripper"]], 1).astype(np.float32))
        import io

        from PIL import Image

        for key, ours in (("observation.images.image", "agentview"), ("observation.images.wrist_image", "wrist")):
            frames = np.stack([np.asarray(Image.open(io.BytesIO(c["bytes"]))) for c in rows.column(key).to_pylist()])
            # LeRobot's LIBERO orientation: the upright frame mirrored (the raw frame turned 180 degrees)
            np.testing.assert_array_equal(frames, flip(flip(demo[ours], stored), "horizontal"))
        fine = [text[i] for i in rows.column("subtask_index").to_pylist()]
        assert fine == [demo["fine_instructions"][j] for j in demo["segment"]]
        np.testing.assert_array_equal(rows.column("stage_label").to_numpy(), demo["stage_label"])
    (source,) = open_lerobot(exported)
    assert source.task == task and source.num_demos == 2 and source.attrs["image_flip"] == "horizontal"
    assert source.labels(1)["fine_instructions"] == demos[1]["fine_instructions"]


def test_training_reads_the_lerobot_dataset_as_the_hdf5(exported, annotated_demos, language_cache, tmp_path):
    from agents.data import DemoDataset
    from agents.train import train

    for kwargs in (
        {"obs_mode": "rgb", "cameras": ("agentview", "eye_in_hand"), "language_ratios": (0.6, 0.1, 0.3)},
        {"obs_mode": "state", "future_offset": None, "goal_window": None},
    ):
        ours, theirs = DemoDataset(annotated_demos, **kwargs), DemoDataset(exported, **kwargs)
        assert ours.texts == theirs.texts and set(ours.arrays) == set(theirs.arrays)
        for key in ours.arrays:
            assert bool((ours.arrays[key] == theirs.arrays[key]).all()), key
        assert theirs.render_quality == ours.render_quality and theirs.initial_states == ours.initial_states
    checkpoint = train(
        "mugil",
        exported,
        tmp_path,
        preset="smoke",
        cache_dir=language_cache,
        progress=False,
        overrides={"epochs": 1, "steps_per_epoch": 2, "batch_size": 4},
    )
    assert checkpoint.is_file()


READER = textwrap.dedent("""
    import json, sys
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    ds = LeRobotDataset("mugil/libero", root=sys.argv[1])
    frame = ds[int(sys.argv[2])]
    print(json.dumps({"len": len(ds), "episodes": ds.num_episodes, "fps": ds.fps, "task": frame["task"],
                      "subtask_index": int(frame["subtask_index"]), "subtask": frame.get("subtask"),
                      "action": frame["action"].tolist(), "version": __import__("lerobot").__version__,
                      "image": list(frame["observation.images.image"].shape),
                      "pixel": float(frame["observation.images.image"][0, 5, 7])}))
""")


def test_lerobots_own_reader_loads_the_export(exported, annotated_demos):
    python = os.environ.get("MUGIL_LEROBOT_PYTHON")
    try:
        import lerobot  # noqa: F401
    except ImportError:
        if not python:
            pytest.skip(
                "lerobot is not importable here (0.5+ needs Python >= 3.12, 0.4 torch < 2.11); set "
                "MUGIL_LEROBOT_PYTHON to a Python with lerobot to run its reader on the export"
            )
    else:
        python = python or "python"
    frame = 150  # in the second episode
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    done = subprocess.run(
        [python, "-c", READER, str(exported), str(frame)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    table = pq.read_table(next((exported / "data").rglob("*.parquet")))
    assert (got["len"], got["episodes"], got["fps"]) == (len(table), 2, 20)
    task, demos, stored = _hdf5_demos(annotated_demos)
    row = table.slice(frame, 1).to_pylist()[0]
    assert got["task"] == task.language and got["subtask_index"] == row["subtask_index"]
    fine = demos[1]["fine_instructions"][demos[1]["segment"][frame - len(demos[0]["actions"])]]
    if got["subtask"] is not None:  # lerobot 0.4 maps subtask_index through meta/subtasks.parquet; 0.6 does not
        assert got["subtask"] == fine
    np.testing.assert_allclose(got["action"], row["action"], atol=1e-7)
    assert got["image"] == [3, 32, 32]  # LeRobot's reader: CHW floats in [0, 1]
    first = len(demos[0]["actions"])
    upright = flip(demos[1]["agentview"][frame - first], stored)
    assert got["pixel"] == pytest.approx(flip(upright, "horizontal")[5, 7, 0] / 255.0, abs=1e-6)


def test_bad_input_says_what_was_expected(exported, annotated_demos, expert_demos, tmp_path):
    with pytest.raises(FileExistsError, match="exists"):
        write_lerobot(annotated_demos, exported, progress=False)
    with pytest.raises(DemoFileError, match="expected a LeRobotDataset v3"):
        open_lerobot(tmp_path)
    video = tmp_path / "video"
    shutil.copytree(exported, video)
    info = json.loads((video / "meta" / "info.json").read_text())
    info["features"]["observation.images.image"]["dtype"] = "video"
    (video / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(DemoFileError, match="are videos"):
        open_lerobot(video)
    mixed = tmp_path / "mixed"
    shutil.copytree(annotated_demos, mixed / "a")
    shutil.copytree(expert_demos[0], mixed / "b")  # the same demos without the annotation
    with pytest.raises(DemoFileError, match="differ from the first episode's"):
        write_lerobot(mixed, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists() and not (tmp_path / ".out.partial").exists()
    # a file without obs_convention is an official one (the observation after each action): recorded, never mixed
    official = tmp_path / "official"
    shutil.copytree(annotated_demos, official / "a")
    (path,) = find_demo_files(official / "a")
    with h5py.File(path, "r+") as f:
        del f["data"].attrs["obs_convention"]
    meta = json.loads(
        (write_lerobot(official / "a", tmp_path / "post", progress=False) / "meta" / "mugil.json").read_text()
    )
    assert meta["obs_convention"] == "post-action"
    shutil.copytree(annotated_demos, official / "b")
    with pytest.raises(DemoFileError, match="one observation convention"):
        write_lerobot(official, tmp_path / "both", progress=False)


def test_annotating_an_export_gives_the_export_of_the_annotation(exported, expert_demos, tmp_path):
    """``mugil_envs.annotate --in LEROBOT``: the un-annotated export, annotated, equals the annotated demos exported."""
    from mugil_envs.annotate.cli import main

    plain = write_lerobot(expert_demos[0], tmp_path / "plain", progress=False)
    with pytest.raises(DemoFileError, match="no subtask_index and stage_label columns.*mugil_envs.annotate --in"):
        open_lerobot(plain)[0].labels(0)
    main(["--in", str(plain), "--out", str(tmp_path / "annotated"), "--no-progress"])
    ours, theirs = (pq.read_table(next((d / "data").rglob("*.parquet"))) for d in (tmp_path / "annotated", exported))
    assert ours.column_names == theirs.column_names and "subtask_index" in ours.column_names
    for name in ours.column_names:
        assert ours.column(name).equals(theirs.column(name)), name
    for meta in ("subtasks.parquet", "tasks.parquet"):
        assert pq.read_table(tmp_path / "annotated" / "meta" / meta).equals(pq.read_table(exported / "meta" / meta))
    got, want = (json.loads((d / "meta" / "mugil.json").read_text()) for d in (tmp_path / "annotated", exported))
    assert got["mugil_annotation"]["source"] == str(plain.resolve()) and got["mugil_annotation"]["S"] == 4
    assert [e["source"] for e in got["episodes"]] == [e["source"] for e in want["episodes"]]  # the demo files'
    assert [e["fine_instructions"] for e in got["episodes"]] == [e["fine_instructions"] for e in want["episodes"]]
    assert open_lerobot(tmp_path / "annotated")[0].has_labels()
    # a rerun is a no-op; the source is never the target
    from mugil_envs.annotate.lerobot import annotate_lerobot
    from mugil_envs.annotate.template import TemplateGenerator

    rerun = annotate_lerobot(plain, tmp_path / "annotated", TemplateGenerator(), progress=False)
    assert rerun[0]["status"] == "skipped"
    with pytest.raises(ValueError, match="--out must differ from --in"):
        annotate_lerobot(plain, plain, TemplateGenerator(), progress=False)
    # a lerobot/libero-style dataset (8-D state, no joint positions) is refused with the reason
    bare = tmp_path / "bare"
    shutil.copytree(plain, bare)
    info = json.loads((bare / "meta" / "info.json").read_text())
    del info["features"]["observation.proprio"]
    (bare / "meta" / "info.json").write_text(json.dumps(info))
    for path in (bare / "data").rglob("*.parquet"):
        pq.write_table(pq.read_table(path).drop(["observation.proprio"]), path)
    with pytest.raises(DemoFileError, match="needs the joint positions"):
        annotate_lerobot(bare, tmp_path / "bare-annotated", TemplateGenerator(), progress=False)
    assert not (tmp_path / "bare-annotated").exists()
