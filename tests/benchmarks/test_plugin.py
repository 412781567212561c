"""``--agent package.module:factory``: a policy from a module outside the repo, evaluated from the command line."""

import json
from pathlib import Path

import pytest

from benchmarks.run import main

POLICY = '''
import numpy as np


class HoldStill:
    """Never moves; its gripper command comes from the factory's argument."""

    name = "hold-still"
    env_kwargs = {"obs_mode": "state"}

    def __init__(self, gripper):
        self.gripper = gripper

    def reset(self, env=None):
        pass

    def predict_action_chunk(self, obs, language):
        assert obs["state"].shape == (78,) and isinstance(language, str)
        return np.array([[0, 0, 0, 0, 0, 0, self.gripper]], np.float32)

    def select_action(self, obs, language):
        return self.predict_action_chunk(obs, language)[0]


def make(gripper=-1.0):
    return HoldStill(gripper)


def wrong():
    return object()
'''


@pytest.fixture
def policy_dir(tmp_path, monkeypatch):
    folder = tmp_path / "outside"
    folder.mkdir()
    (folder / "my_policy.py").write_text(POLICY)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("PYTHONPATH", str(folder))  # for the worker processes
    return tmp_path


def _args(tmp: Path, agent: str, *extra: str) -> list[str]:
    where = ["--out", str(tmp / "runs"), "--results", str(tmp / "results"), "--leaderboard", str(tmp / "board")]
    return ["--agent", agent, *extra, "--suite", "LIBERO-Object", "--tasks", "0", "--rollouts", "2", *where]


@pytest.mark.sim
def test_a_policy_from_a_module_outside_the_repo_is_evaluated_in_a_worker(policy_dir):
    assert main(_args(policy_dir, "my_policy:make", "--agent-arg", "gripper=1.0", "--workers", "1")) == 0
    (path,) = (policy_dir / "results").glob("*.json")
    result = json.loads(path.read_text())
    assert result["agent"]["label"] == "my_policy:make" and result["agent"]["kwargs"] == {"gripper": 1.0}
    assert result["agent"]["name"] == "hold-still" and result["env"]["obs_mode"] == "state"
    assert result["env"]["render_quality"] == "full"  # an outside agent gets LIBERO's meshes unless it asks
    assert [e["steps"] for e in result["episodes"]] == [280, 280] and not any(e["success"] for e in result["episodes"])
    assert "my_policy:make" in (policy_dir / "board" / "README.md").read_text()


@pytest.mark.parametrize(
    ("agent", "message"),
    [
        ("no_such_module_here:make", "cannot import module 'no_such_module_here'"),
        ("my_policy:nothing", "'my_policy' has no attribute 'nothing'"),
        ("my_policy:wrong", "must return an Agent"),
    ],
)
def test_plugin_errors_say_what_was_expected(policy_dir, agent, message):
    with pytest.raises(ValueError, match=message):
        main(_args(policy_dir, agent, "--workers", "0"))


def test_a_bad_factory_keyword_names_the_factory_and_its_signature(policy_dir):
    with pytest.raises(ValueError, match=r"'my_policy:make'.*'grip'.*make\(gripper=-1\.0\)"):
        main(_args(policy_dir, "my_policy:make", "--agent-arg", "grip=1.0", "--workers", "0"))


def test_agent_args_are_only_for_outside_agents(tmp_path):
    with pytest.raises(ValueError, match="--agent-arg is for outside agents"):
        main(_args(tmp_path, "random", "--agent-arg", "seed=3"))


@pytest.mark.sim
def test_the_render_quality_flag_is_honoured_and_recorded(policy_dir):
    args = _args(policy_dir, "my_policy:make", "--render-quality", "fast", "--workers", "0")
    assert main([*args[:-8], "--rollouts", "1", *args[-6:]]) == 0
    (path,) = (policy_dir / "results").glob("*.json")
    assert json.loads(path.read_text())["env"]["render_quality"] == "fast"


def test_a_preset_checks_what_it_needs_before_any_work(tmp_path, capsys):
    """``--preset paper`` needs CLIP: without it, exit status 2 in seconds, naming the extra and the offline encoder.

    ``--set language_encoder=minilm`` passes the check.
    """
    import importlib.util
    import time

    from benchmarks.run import check_requirements, parser

    where = ["--out", str(tmp_path / "runs"), "--results", str(tmp_path / "r"), "--leaderboard", str(tmp_path / "b")]
    if importlib.util.find_spec("open_clip") is None:
        start = time.perf_counter()
        with pytest.raises(SystemExit) as exit_:
            main(["--agent", "mugil", "--preset", "paper", *where])
        assert exit_.value.code == 2 and time.perf_counter() - start < 60
        message = capsys.readouterr().err
        assert "--preset paper" in message and ".[paper]" in message and "--set language_encoder=minilm" in message
        assert not (tmp_path / "runs").exists()  # no demo was made
    args = parser().parse_args(["--agent", "mugil", "--preset", "paper", "--set", "language_encoder=minilm", *where])
    check_requirements(args)
    assert args.overrides == {"language_encoder": "minilm"}
    for argv, message in (
        (["--agent", "mdt", "--set", "no_such_field=1"], "unknown MDTConfig fields"),
        (["--agent", "scripted", "--set", "latent_dim=64"], "--set changes a training config"),
    ):
        with pytest.raises(SystemExit):
            main([*argv, *where])
        assert message in capsys.readouterr().err
