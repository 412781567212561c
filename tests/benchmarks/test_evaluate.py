"""The evaluator: specs and journal (fast), and real agents on the real simulator (``sim``).

Simulator tests use LIBERO-Object task 0 with ``obs_mode="state"`` (no rendering) or 32 px
``render_quality="fast"`` frames, and a few short episodes.
"""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agents.reference import RandomAgent
from benchmarks.evaluate import AgentFactory, EpisodeJournal, EvalSpec, evaluate
from benchmarks.results import EpisodeRecord, ResultFileError, load_result
from mugil_envs.tasks.stages import plan_for
from mugil_envs.tasks.suites import get_task

FIXTURE = Path(__file__).parent / "fixtures" / "scripted-smoke-0000000005.json"
STATE = {"obs_mode": "state"}
RANDOM = AgentFactory("agents.reference:RandomAgent", {"seed": 0}, label="random")
SCRIPTED = AgentFactory("agents.reference:ScriptedAgent", label="scripted")


def _spec(agent=RANDOM, **kw) -> EvalSpec:
    kw = {"suites": ("LIBERO-Object",), "task_ids": (0,), "rollouts": 2, "env_kwargs": STATE, "preset": "test", **kw}
    return EvalSpec(agent=agent, **kw)


class StageGuessAgent(RandomAgent):
    """A random agent whose stage head always says stage 1 (tests ``language="predicted"``)."""

    name = "stage-guess"
    num_stage_classes = 4

    def predict_stage(self, obs, language):
        """Stage class 1, whatever it sees."""
        assert language in (get_task("LIBERO-Object", 0).language, get_task("LIBERO-10", 1).language)  # coarse
        return 1


class LanguageLog:
    """Recorder factory (picklable): one JSON file per episode with what each step saw."""

    def __init__(self, out: Path):
        self.out = out

    def __call__(self, episode, env):
        """A recorder for ``episode``."""
        return _LogRecorder(self.out / f"{episode.suite}-{episode.task_id}-{episode.episode}.json")


class _LogRecorder:
    def __init__(self, path: Path):
        self.path, self.steps = path, []

    def step(self, t, obs, info, language, action):
        self.steps.append(
            {
                "t": t,
                "language": language,
                "fine": info["instruction"]["fine"],
                "stage": info["stage"],
                "eef": obs["proprio"][9:12].tolist(),
                "action_shape": list(action.shape),
            }
        )

    def finish(self, obs, info, record):
        self.path.write_text(json.dumps({"steps": self.steps, "record": record.to_dict(), "pid": os.getpid()}))


# --- fast ---------------------------------------------------------------------------------


def test_spec_validation_names_what_was_expected():
    with pytest.raises(ValueError, match="unknown suite 'LIBERO-Nope'"):
        _spec(suites=("LIBERO-Nope",))
    with pytest.raises(ValueError, match=r"task_id must be an int in \[0, 10\)"):
        _spec(task_ids=(10,))
    with pytest.raises(ValueError, match="rollouts must be a positive int, got 0"):
        _spec(rollouts=0)
    with pytest.raises(ValueError, match="language must be one of"):
        _spec(language="fine")
    with pytest.raises(ValueError, match=r"the protocol owns the rest\), got \['settle_steps'\]"):
        _spec(env_kwargs={"settle_steps": 5})
    with pytest.raises(ValueError, match="config must be JSON-serialisable"):
        _spec(config={"x": object()})
    with pytest.raises(ValueError, match="target must be 'module:callable'"):
        AgentFactory("agents.reference.RandomAgent")


def test_episodes_use_fixed_init_states_and_deterministic_seeds():
    spec = _spec(rollouts=52, task_ids=(0, 3))
    episodes = spec.episodes()
    assert len(episodes) == 104
    assert [e.init_state for e in episodes[:52]] == [*range(50), 0, 1]  # episode i -> init state i mod 50
    assert len({e.seed for e in episodes}) == 104
    assert [e.seed for e in _spec(rollouts=52, task_ids=(0, 3)).episodes()] == [e.seed for e in episodes]
    assert [e.seed for e in _spec(rollouts=52, task_ids=(0, 3), seed=1).episodes()] != [e.seed for e in episodes]
    assert spec.protocol()["step_limits"] == {"LIBERO-Object": 280}
    assert _spec(max_steps=520, settle_steps=5).protocol()["step_limits"] == {"LIBERO-Object": 520}
    assert spec.identity() != _spec(rollouts=52, task_ids=(0, 3), config={"sal_weight": 0.2}).identity()
    assert (
        _spec(agent=AgentFactory("agents:make_agent", {"spec": "sb3:/a/b.zip"}), preset="quick")
        .run_id()
        .startswith("sb3_a_b.zip-quick-")
    )


def test_predicted_language_needs_a_stage_head(tmp_path):
    with pytest.raises(ValueError, match="predict_stage.*'random' has none"):
        evaluate(_spec(language="predicted"), tmp_path)
    assert list(tmp_path.iterdir()) == []  # failed before any worker or file


def test_journal_cuts_a_torn_last_line_and_refuses_other_runs(tmp_path):
    records = load_result(FIXTURE).episodes
    path = tmp_path / "run.episodes.jsonl"
    journal = EpisodeJournal(path, {"identity": "abc", "started": "t0"})
    journal.append(records[0])
    journal.append(records[0])  # a key is written once
    with pytest.raises(RuntimeError, match="another evaluation of this run"):
        EpisodeJournal(path, {"identity": "abc", "started": "t1"})
    journal.close()
    with open(path, "ab") as f:
        f.write(json.dumps(records[1].to_dict()).encode()[:40])  # killed mid-write
    journal = EpisodeJournal(path, {"identity": "abc", "started": "t1"})
    assert list(journal.records) == [records[0].key] and journal.header["started"] == "t0"
    journal.append(records[1])
    journal.close()
    lines = path.read_text().splitlines()
    assert len(lines) == 3 and EpisodeRecord.from_dict(json.loads(lines[2])) == records[1]
    with pytest.raises(ResultFileError, match="journal of another run"):
        EpisodeJournal(path, {"identity": "xyz", "started": "t2"})


# --- simulator ----------------------------------------------------------------------------


@pytest.mark.sim
def test_scripted_agent_solves_object_task0_in_two_workers(tmp_path):
    spec = _spec(agent=SCRIPTED, config={"note": "reference"})
    logs = tmp_path / "logs"
    logs.mkdir()
    seen = []
    result = evaluate(
        spec,
        tmp_path / "results",
        workers=2,
        recorder=LanguageLog(logs),
        progress=lambda r, done, total: seen.append((done, total)),
    )
    assert [e.key for e in result.episodes] == [("LIBERO-Object", 0, 0), ("LIBERO-Object", 0, 1)]
    assert sorted(seen) == [(1, 2), (2, 2)]
    task = get_task("LIBERO-Object", 0)
    for e in result.episodes:
        assert e.success and 0 < e.steps < 280 and e.init_state == e.episode
        assert e.task_name == task.name and e.num_stages == plan_for(task).num_stages
        assert e.stages_reached[0] and e.stage_first_step[0] > 0  # reach happened during the episode
        log = json.loads((logs / f"LIBERO-Object-0-{e.episode}.json").read_text())
        assert len(log["steps"]) == e.steps and log["record"] == e.to_dict()  # the hook ran in the worker
        assert {s["language"] for s in log["steps"]} == {task.language}  # coarse by default
        assert log["pid"] != os.getpid() and log["steps"][0]["action_shape"] == [7]
    path = tmp_path / "results" / f"{spec.run_id()}.json"
    stored = load_result(path)
    assert stored.episodes == result.episodes and stored.config == {"note": "reference"}
    assert stored.env["obs_mode"] == "state" and stored.env["env_version"] == 0
    assert stored.protocol["language"] == "coarse" and stored.agent["name"] == "scripted"
    assert stored.versions["mujoco"] == "2.3.7" and stored.hardware["cores"] >= 1
    assert not (tmp_path / "results" / f"{spec.run_id()}.episodes.jsonl").exists()
    # the run is complete: evaluating it again runs nothing and leaves the file as it was (its commit,
    # versions and finish time name the run that made the episodes, not the rerun)
    written = path.read_bytes()
    again = evaluate(spec, tmp_path / "results", workers=2, progress=lambda *a: pytest.fail("re-ran an episode"))
    assert again.episodes == result.episodes and again.finished == result.finished
    assert path.read_bytes() == written
    assert not (tmp_path / "results" / f"{spec.run_id()}.episodes.jsonl").exists()


@pytest.mark.sim
def test_an_episode_whose_simulation_mujoco_resets_as_unstable_is_recorded_so(tmp_path):
    """LIBERO-PRO's LIBERO-10-task 5 at init state 0 goes unstable at its first step; init state 1 does not.

    MuJoCo finds a NaN acceleration and resets the state, so every body stands at the model's origin.
    """
    result = evaluate(_spec(suites=("LIBERO-10-task",), task_ids=(5,), rollouts=2, max_steps=3), tmp_path, workers=0)
    assert [(e.init_state, e.sim_stable) for e in result.episodes] == [(0, False), (1, True)]
    assert load_result(next(tmp_path.glob("*.json"))).episodes[0].sim_stable is False  # written and read back
    assert all(e.sim_stable is None for e in load_result(FIXTURE).episodes)  # a file from before the field


@pytest.mark.sim
def test_random_agent_with_fast_frames_in_two_workers(tmp_path):
    env = {"obs_mode": "rgb", "camera_size": 32, "render_quality": "fast"}
    result = evaluate(_spec(env_kwargs=env, max_steps=15), tmp_path, workers=2)
    assert [(e.success, e.steps) for e in result.episodes] == [(False, 15), (False, 15)]
    assert result.env == {
        "obs_mode": "rgb",
        "cameras": ["agentview"],
        "camera_size": 32,
        "render_quality": "fast",
        "image_flip": "none",
        "physics": "exact",
        "env_version": 0,
    }
    assert result.protocol["step_limits"] == {"LIBERO-Object": 15}


@pytest.mark.sim
def test_chunked_agents_step_chunks_and_meet_the_same_episodes(tmp_path):
    """Open-loop chunks go through ActionChunk; a recorder makes the evaluator step one action at a time.

    Frames inside a chunk are not rendered, a recorder reads every frame; both give the same episodes.
    """
    env = {"obs_mode": "rgb", "camera_size": 32, "render_quality": "fast"}
    agent = AgentFactory("agents.reference:RandomAgent", {"seed": 3, "chunk": 5}, label="random")
    chunked = evaluate(_spec(agent=agent, env_kwargs=env, max_steps=13), tmp_path / "a", workers=0)
    logs = tmp_path / "logs"
    logs.mkdir()
    stepped = evaluate(
        _spec(agent=agent, env_kwargs=env, max_steps=13), tmp_path / "b", workers=0, recorder=LanguageLog(logs)
    )
    assert len(list(logs.glob("*.json"))) == 2  # the recorder saw every step: the per-step path ran

    def key(e):
        return e.success, e.steps, e.stages_reached, e.furthest_stage, e.stage_first_step

    assert [key(e) for e in chunked.episodes] == [key(e) for e in stepped.episodes]
    assert all(e.steps == 13 for e in chunked.episodes)  # truncated inside the third chunk


@pytest.mark.sim
def test_oracle_and_predicted_languages(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    plan = plan_for(get_task("LIBERO-Object", 0))
    evaluate(
        _spec(language="oracle-fine", rollouts=1, max_steps=8), tmp_path / "a", workers=0, recorder=LanguageLog(logs)
    )
    steps = json.loads((logs / "LIBERO-Object-0-0.json").read_text())["steps"]
    assert [s["language"] for s in steps] == [s["fine"] for s in steps]  # the env's current-stage fine instruction
    assert steps[0]["language"] == plan.instruction(steps[0]["stage"])["fine"]
    evaluate(
        _spec(language="oracle-both", rollouts=1, max_steps=8), tmp_path / "both", workers=0, recorder=LanguageLog(logs)
    )
    steps = json.loads((logs / "LIBERO-Object-0-0.json").read_text())["steps"]
    assert [s["language"] for s in steps] == [plan.instruction(s["stage"])["both"] for s in steps]
    assert steps[0]["language"].startswith(plan.instruction(0)["coarse"]) and steps[0]["fine"] in steps[0]["language"]
    guess = AgentFactory("test_evaluate:StageGuessAgent", {"seed": 1})
    evaluate(
        _spec(agent=guess, language="predicted", rollouts=1, max_steps=8),
        tmp_path / "b",
        workers=0,
        recorder=LanguageLog(logs),
    )
    steps = json.loads((logs / "LIBERO-Object-0-0.json").read_text())["steps"]
    assert {s["language"] for s in steps} == {plan.instruction(1)["fine"]} != {plan.instruction(0)["fine"]}
    # K = 8 stages over S = 4 classes: class 1 covers stages 2 and 3 and is fed as stage 2, not stage 1
    long_plan = plan_for(get_task("LIBERO-10", 1))
    assert long_plan.num_stages == 8
    evaluate(
        _spec(agent=guess, language="predicted", rollouts=1, max_steps=3, suites=("LIBERO-10",), task_ids=(1,)),
        tmp_path / "c",
        workers=0,
        recorder=LanguageLog(logs),
    )
    steps = json.loads((logs / "LIBERO-10-1-0.json").read_text())["steps"]
    assert {s["language"] for s in steps} == {long_plan.instruction(2)["fine"]} != {long_plan.instruction(1)["fine"]}


_RESUME_SCRIPT = """
import sys
from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
spec = EvalSpec(agent=AgentFactory("agents.reference:RandomAgent", {"seed": 0}, label="random"),
                suites=("LIBERO-Object",), task_ids=(0,), rollouts=8, max_steps=60, env_kwargs={"obs_mode": "state"},
                preset="test")
if __name__ == "__main__":
    evaluate(spec, sys.argv[1], workers=1)
"""


@pytest.mark.sim
def test_resume_after_sigkill_repeats_nothing(tmp_path):
    script = tmp_path / "run_eval.py"
    script.write_text(_RESUME_SCRIPT)
    spec = _spec(rollouts=8, max_steps=60)
    journal = tmp_path / f"{spec.run_id()}.episodes.jsonl"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path)],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 240
    try:
        while not (journal.exists() and len(journal.read_text().splitlines()) >= 3):  # header + 2 episodes
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline, "no episode finished in time"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the evaluation, its forkserver and its worker
        proc.wait()
    assert not (tmp_path / f"{spec.run_id()}.json").exists()  # really interrupted
    before = {EpisodeRecord.from_dict(json.loads(ln)).key: ln for ln in journal.read_text().splitlines()[1:]}
    assert 2 <= len(before) < 8
    with open(journal, "ab") as f:
        f.write(b'{"suite": "LIBERO-Obj')  # as if the kill had torn a line
    ran = []
    result = evaluate(spec, tmp_path, workers=1, progress=lambda r, done, total: ran.append(r.key))
    keys = [e.key for e in result.episodes]
    assert keys == [("LIBERO-Object", 0, i) for i in range(8)]  # the same episode set, each once
    assert sorted(ran) == sorted(set(keys) - set(before))  # only the unfinished episodes ran
    for e in result.episodes:
        if e.key in before:
            assert e == EpisodeRecord.from_dict(json.loads(before[e.key]))  # kept as journaled, not re-run
        assert e.steps == 60 and not e.success
    assert not journal.exists()


@pytest.mark.sim
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed (pip install ray)")
def test_ray_local_cluster_runs_the_same_episodes(tmp_path):
    spec = _spec(rollouts=3, max_steps=10)
    result = evaluate(spec, tmp_path, workers=2, ray_address="local")
    assert [e.key for e in result.episodes] == [("LIBERO-Object", 0, i) for i in range(3)]
    assert all(e.steps == 10 for e in result.episodes)
    assert [e.seed for e in result.episodes] == [e.seed for e in spec.episodes()]
    assert load_result(tmp_path / f"{spec.run_id()}.json").episodes == result.episodes
    np.testing.assert_array_equal([e.init_state for e in result.episodes], [0, 1, 2])


@pytest.mark.sim
def test_batched_inference_meets_the_same_episodes_as_one_policy_per_episode(annotated_demos, tmp_path):
    """``batched=True``: envs in two workers, one policy call per round here; the episodes are the unbatched ones."""
    from agents.train import train
    from benchmarks.evaluate.batched import can_batch

    checkpoint = train(
        "mdt",
        annotated_demos,
        tmp_path / "run",
        preset="smoke",
        overrides={"epochs": 1, "steps_per_epoch": 4},
        progress=False,
        cache_dir=tmp_path / "cache",
    )
    agent = AgentFactory("agents.registry:make_agent", {"spec": "mdt", "checkpoint": str(checkpoint)}, label="mdt")
    spec = _spec(agent=agent, task_ids=(0, 1), rollouts=3, max_steps=30, env_kwargs={"render_quality": "fast"})
    alone = evaluate(spec, tmp_path / "alone", workers=0)
    batched = evaluate(spec, tmp_path / "batched", workers=3, batched=True)  # 3 workers on 2 tasks: one shares

    def key(e):
        return e.key, e.seed, e.success, e.steps, e.stages_reached, e.furthest_stage, e.stage_first_step

    assert [key(e) for e in batched.episodes] == [key(e) for e in alone.episodes]
    assert all(e.steps == 30 for e in alone.episodes)  # an untrained policy runs to the limit: every round ran
    assert all(e.batched for e in batched.episodes) and not any(e.batched for e in alone.episodes)
    assert can_batch(spec.agent(), spec) and not can_batch(RANDOM(), spec)  # RandomAgent: no batched call
    assert not can_batch(spec.agent(), _spec(agent=agent, language="predicted"))


def test_the_task_affine_queue_keeps_a_worker_on_its_task_and_hands_out_every_episode_once():
    """Own task first, then a task nobody holds, then the one with the most left; nothing lost or repeated."""
    from benchmarks.evaluate.queue import TaskAffineQueue

    episodes = _spec(task_ids=(0, 1, 2), rollouts=4).episodes()
    queue = TaskAffineQueue(episodes)
    a, b = queue.take(), queue.take()  # two new workers: two tasks, no shared build
    assert (a.task_id, b.task_id) == (0, 1)
    taken, last, builds = [a, b], {"a": a, "b": b}, 2
    while len(queue):
        for worker in ("a", "b"):
            episode = queue.take(last[worker])
            if episode is None:
                continue
            builds += episode.task_id != last[worker].task_id
            taken.append(episode)
            last[worker] = episode
    assert sorted(e.key for e in taken) == sorted(e.key for e in episodes)  # each episode once
    assert builds <= 3 + 2  # tasks + workers, not one build per task per worker
    assert [e.episode for e in taken if e.task_id == 0] == [0, 1, 2, 3]  # a task's episodes keep their order
    assert queue.take(last["a"]) is None


def test_a_checkpoint_counts_by_its_content_not_its_path(tmp_path, monkeypatch):
    """The same checkpoint moved is the same run, another at the same path another; records hold no absolute path."""
    from mugil_envs.files import file_sha256

    first, moved = tmp_path / "a" / "s0" / "checkpoint.pt", tmp_path / "b" / "s0" / "checkpoint.pt"
    for path in (first, moved):
        path.parent.mkdir(parents=True)
        path.write_bytes(b"weights")

    def spec(path, digest=True):
        config = {"checkpoint_sha256": file_sha256(path)} if digest else {}
        return _spec(AgentFactory("agents:make_agent", {"spec": "mdt", "checkpoint": str(path)}), config=config)

    assert spec(first).identity() == spec(moved).identity()
    assert spec(first, digest=False).identity() == spec(moved, digest=False).identity()  # read from the file
    before = spec(first).identity()
    first.write_bytes(b"retrained")
    assert spec(first).identity() != before
    monkeypatch.chdir(tmp_path)
    assert spec(first).recorded_kwargs()["checkpoint"] == "a/s0/checkpoint.pt"
    monkeypatch.chdir(first.parent)
    assert spec(moved).recorded_kwargs()["checkpoint"] == "s0/checkpoint.pt"  # outside the working folder


def test_migrate_rebuilds_the_old_identity_and_keeps_every_episode(tmp_path):
    """An old-format file (absolute checkpoint path in its identity) gets the digest identity the runner now gives."""
    from dataclasses import asdict

    from benchmarks.migrate import main as migrate
    from benchmarks.migrate import migrate_file, old_spec
    from benchmarks.results import RunResult

    checkpoint = tmp_path / "train" / "LIBERO-Object-mdt-s0" / "checkpoint.pt"
    checkpoint.parent.mkdir(parents=True)
    checkpoint.write_bytes(b"weights")
    factory = AgentFactory("agents:make_agent", {"spec": "mdt", "checkpoint": str(checkpoint)}, label="mdt-x")
    spec = _spec(factory, config={"checkpoint_sha256": "ab" * 32}, env_kwargs={"render_quality": "fast"})
    old_identity = (
        __import__("hashlib").sha256(json.dumps(asdict(spec), sort_keys=True, default=list).encode()).hexdigest()
    )
    data = json.loads(FIXTURE.read_text())
    data.update(
        run_id=f"mdt-x-test-{old_identity[:10]}",
        identity=old_identity,
        preset="test",
        config=spec.config,
        protocol=spec.protocol(),
        agent={"label": "mdt-x", "name": "mdt", "target": factory.target, "kwargs": factory.kwargs},
        env={**data["env"], "render_quality": "fast"},
        seeds={**data["seeds"], "seed": 0},
    )
    data["episodes"] = [e for e in data["episodes"] if e["task_id"] == 0][:2]
    path = tmp_path / "results" / f"{data['run_id']}.json"
    path.parent.mkdir()
    path.write_text(json.dumps(data))
    assert old_spec(data) is not None
    migrated, how = migrate_file(path)
    assert how == "identity" and migrated["identity"] == spec.identity() and migrated["run_id"] == spec.run_id()
    assert migrated["agent"]["kwargs"]["checkpoint"] == "LIBERO-Object-mdt-s0/checkpoint.pt"
    reference = tmp_path / "table.md"
    reference.write_text(f"see `{data['run_id']}`\n")
    migrate([str(path), "--write", "--references", str(reference)])
    new = tmp_path / "results" / f"{spec.run_id()}.json"
    assert not path.exists() and reference.read_text() == f"see `{spec.run_id()}`\n"
    assert RunResult.from_dict(json.loads(new.read_text())).episodes == RunResult.from_dict(data).episodes
    assert migrate_file(new)[1] == "none"  # migrated files stay as they are
