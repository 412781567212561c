"""``python -m agents.train`` end to end (smoke preset, resume, DDP) and the agent registry."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents.base import Agent
from agents.checkpoint import load_checkpoint
from agents.data import DemoDataset
from agents.registry import make_agent
from agents.train import training_progress, training_seconds

ROOT = Path(__file__).resolve().parents[2]


def _train(*args: str, launcher: tuple[str, ...] = (sys.executable, "-m")) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [*launcher, "agents.train", *args, "--no-progress"]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


@pytest.fixture(scope="module")
def smoke_run(annotated_demos, language_cache, tmp_path_factory) -> Path:
    """``python -m agents.train --agent mugil --preset smoke`` on the annotated fixture, as a user runs it."""
    out = tmp_path_factory.mktemp("smoke_run")
    done = _train(
        "--agent",
        "mugil",
        "--data",
        str(annotated_demos),
        "--preset",
        "smoke",
        "--out",
        str(out),
        "--cache-dir",
        str(language_cache),
    )
    assert "trainable parameters" in done.stdout
    return out


def test_smoke_training_saves_a_checkpoint_the_interface_acts_with(smoke_run, annotated_demos):
    for name in ("checkpoint.pt", "config.json", "losses.csv", "losses.png"):
        assert (smoke_run / name).stat().st_size > 0
    rows = list(csv.DictReader((smoke_run / "losses.csv").open()))
    assert {"diffusion", "mgf", "cla", "sal", "samples_per_s", "data_share"} <= set(rows[0])
    for term in ("loss", "diffusion", "mgf", "cla", "sal"):  # 80 steps take each term below 80% of its start
        first, last = float(rows[0][term]), float(rows[-1][term])
        assert last < 0.8 * first, f"{term}: {first:.3f} -> {last:.3f}"
    payload = load_checkpoint(smoke_run / "checkpoint.pt")
    assert payload["step"] == 80 and payload["config"]["language_ratios"] == (0.6, 0.1, 0.3)
    agent = make_agent("mugil", checkpoint=str(smoke_run / "checkpoint.pt"))
    assert isinstance(agent, Agent) and agent.env_kwargs["camera_size"] == 32
    sample = DemoDataset(annotated_demos, cameras=("agentview", "eye_in_hand"))[0]
    obs = {k: sample[k].numpy() for k in ("agentview_rgb", "eye_in_hand_rgb")}
    actions = [agent.select_action(obs, agent.vocabulary.texts[0]) for _ in range(12)]
    assert all(a.shape == (7,) and np.all(np.abs(a) <= 1) for a in actions)


def test_training_progress_reads_where_a_run_is_from_its_files(smoke_run, tmp_path):
    assert training_progress(tmp_path) is None  # nothing written yet
    assert training_progress(smoke_run) == (80, 80)
    lines = (smoke_run / "losses.csv").read_text().splitlines()
    (tmp_path / "config.json").write_text((smoke_run / "config.json").read_text())
    assert training_progress(tmp_path) == (0, 80)  # configured, nothing logged
    assert len(lines) > 3
    (tmp_path / "losses.csv").write_text("\n".join(lines[:3]) + "\n")  # the header and two logged rows
    assert training_progress(tmp_path) == (int(lines[2].split(",")[0]), 80)


def test_the_training_cost_is_read_off_the_checkpoint_and_left_out_of_the_identity(smoke_run):
    from benchmarks.evaluate import AgentFactory, EvalSpec
    from benchmarks.migrate import add_training_cost
    from benchmarks.pipeline import checkpoint_config

    assert training_seconds([{"step": 10, "samples_per_s": 64.0}, {"step": 30, "samples_per_s": 128.0}], 64) == 20.0
    path = smoke_run / "checkpoint.pt"
    payload = load_checkpoint(path)
    config = checkpoint_config(path, payload)
    assert config["train_samples"] == payload["step"] * payload["config"]["batch_size"]
    assert config["train_seconds"] == round(training_seconds(payload["history"], payload["config"]["batch_size"]), 1)
    assert config["train_seconds"] > 0
    factory = AgentFactory("agents.registry:make_agent", {"spec": "mugil", "checkpoint": str(path)}, label="m")

    def spec(cfg):
        return EvalSpec(agent=factory, suites=("LIBERO-Object",), rollouts=1, config=cfg)

    bare = {k: v for k, v in config.items() if k not in ("train_samples", "train_seconds")}
    assert spec(config).identity() == spec(bare).identity()  # the checkpoint's digest already holds them
    assert spec({**bare, "seed": 1}).identity() != spec(bare).identity()  # unlike the config itself
    record = {"config": dict(bare)}
    assert add_training_cost(record, {}) is False  # its checkpoint is not among those given
    assert add_training_cost(record, {config["checkpoint_sha256"]: path}) is True and record["config"] == config
    assert add_training_cost(record, {config["checkpoint_sha256"]: path}) is False  # already there


def test_resume_continues_the_run(smoke_run, annotated_demos, language_cache):
    done = _train(
        "--agent",
        "mugil",
        "--data",
        str(annotated_demos),
        "--out",
        str(smoke_run),
        "--resume",
        "--set",
        "epochs=3",
        "--cache-dir",
        str(language_cache),
    )
    assert "resumed" in done.stdout and "at step 80 of 120" in done.stdout
    payload = load_checkpoint(smoke_run / "checkpoint.pt")
    assert payload["step"] == 120 and payload["history"][-1]["step"] == 120
    steps = [r["step"] for r in payload["history"]]
    assert steps == sorted(set(steps))
    with pytest.raises(subprocess.CalledProcessError):
        subprocess.run(
            [
                sys.executable,
                "-m",
                "agents.train",
                "--agent",
                "mugil",
                "--data",
                str(annotated_demos),
                "--out",
                str(smoke_run),
                "--resume",
                "--set",
                "latent_dim=8",
            ],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )


def test_ddp_with_two_cpu_processes(annotated_demos, language_cache, tmp_path):
    torchrun = (sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", "29517", "-m")
    _train(
        "--agent",
        "mdt",
        "--data",
        str(annotated_demos),
        "--preset",
        "smoke",
        "--out",
        str(tmp_path),
        "--cache-dir",
        str(language_cache),
        "--set",
        "epochs=1",
        "--set",
        "steps_per_epoch=3",
        "--device",
        "cpu",
        launcher=torchrun,
    )
    assert load_checkpoint(tmp_path / "checkpoint.pt")["step"] == 3


def test_registry():
    assert make_agent("random", seed=1).select_action({}, "").shape == (7,)
    assert make_agent("scripted").name == "scripted"
    with pytest.raises(ValueError, match="needs a checkpoint"):
        make_agent("mdt")
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("ppo")


def test_sb3_adapter(tmp_path):
    from stable_baselines3 import PPO, SAC

    class Env(gym.Env):
        def __init__(self, space):
            self.observation_space, self.action_space = space, gym.spaces.Box(-1, 1, (7,), np.float32)

        def reset(self, seed=None, options=None):
            return self.observation_space.sample(), {}

        def step(self, action):
            return self.observation_space.sample(), 0.0, False, False, {}

    obs = {"proprio": np.arange(16, dtype=np.float32) / 16, "state": np.ones(78, np.float32)}
    box = gym.spaces.Box(-np.inf, np.inf, (94,), np.float32)
    sac = SAC("MlpPolicy", Env(box), learning_starts=0, buffer_size=100)
    sac.save(tmp_path / "sac.zip")
    agent = make_agent(f"sb3:{tmp_path / 'sac.zip'}")
    expected, _ = sac.predict(np.concatenate([obs["proprio"], obs["state"]]), deterministic=True)
    np.testing.assert_allclose(agent.select_action(obs, "any"), expected, rtol=1e-5)
    dict_space = gym.spaces.Dict({"proprio": gym.spaces.Box(-np.inf, np.inf, (16,), np.float32)})
    PPO("MultiInputPolicy", Env(dict_space), n_steps=8, batch_size=8).save(tmp_path / "ppo.zip")
    ppo = make_agent(f"sb3:{tmp_path / 'ppo.zip'}")
    assert type(ppo.model).__name__ == "PPO" and ppo.select_action(obs, "any").shape == (7,)
    with pytest.raises(ValueError, match="Box of shape"):
        agent.select_action({"proprio": obs["proprio"]}, "any")


@pytest.mark.sim
def test_the_trained_agent_acts_in_the_env_its_checkpoint_describes(smoke_run):
    import mugil_envs  # noqa: F401

    agent = make_agent("mugil", checkpoint=str(smoke_run / "checkpoint.pt"))
    env = gym.make("MuGIL/LIBERO-Object", task_id=0, **agent.env_kwargs)
    try:
        obs, info = env.reset(seed=0, options={"init_state": 0})
        agent.reset(env)
        for _ in range(12):
            obs, _, terminated, truncated, info = env.step(agent.select_action(obs, info["language"]))
        assert obs["agentview_rgb"].shape == (32, 32, 3) and not (terminated or truncated)
    finally:
        env.close()
