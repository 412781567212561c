"""openpi's policy-server protocol, both ways, over loopback: ``agents.remote`` (client) and ``agents.serve`` (server).

The client side is the real ``openpi_client`` package; no openpi model is run (none is installed).
"""

from __future__ import annotations

import json
import math
import threading
import time
import warnings

import numpy as np
import pytest

from agents.base import ChunkedAgent
from agents.registry import make_agent
from agents.remote import CONNECT_DEPRECATION, OpenpiAgent, openpi_state, to_openpi_frame
from agents.serve import serve
from mugil_envs.frames import flip

pytest.importorskip("openpi_client")

from openpi_client import image_tools  # noqa: E402
from openpi_client.websocket_client_policy import WebsocketClientPolicy  # noqa: E402

OPENPI_KEYS = {"observation/image", "observation/wrist_image", "observation/state", "prompt"}


class StubAgent(ChunkedAgent):
    """One of our agents, reduced to what the server reads: name, env_kwargs, predict_action_chunk."""

    name = "stub"

    def __init__(self, env_kwargs: dict):
        super().__init__()
        self.env_kwargs = env_kwargs
        self.seen: list[tuple[dict, str]] = []

    def predict_action_chunk(self, obs, language):
        """A constant chunk (4, 7)."""
        self.seen.append((obs, language))
        return np.full((4, 7), 0.5, np.float32)


class ReplyPolicy:
    """An openpi-style policy (``infer``) answering a fixed reply and recording what it got."""

    def __init__(self, reply):
        self.reply = reply
        self.seen: list[dict] = []

    def infer(self, obs):
        """The fixed reply."""
        self.seen.append(obs)
        return self.reply


def _client(port: int) -> WebsocketClientPolicy:
    """The real openpi client, connected to ``port`` (without websockets' deprecation warning about how it connects)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", CONNECT_DEPRECATION, DeprecationWarning)
        return WebsocketClientPolicy("127.0.0.1", port)


def _frame(rng, size=32):
    return rng.integers(0, 256, (size, size, 3), dtype=np.uint8)


def _proprio(angle=0.5):
    quat = [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]  # xyzw: `angle` about z
    return np.array([*range(7), 0.03, -0.03, 0.1, 0.2, 0.3, *quat], np.float32)


def test_the_runner_does_not_take_an_openpi_spec_for_a_plugin():
    from benchmarks.run import _is_plugin

    for spec in ("openpi:localhost:8000", "openpi:127.0.0.1:8000", "openpi:gpu-box.lan:9000"):
        assert not _is_plugin(spec), spec
    assert _is_plugin("mypkg.policies:make") and _is_plugin("agents.remote:OpenpiAgent")  # the form taking options


def test_registry_builds_the_client_lazily():
    agent = make_agent("openpi:localhost:8123")
    assert isinstance(agent, OpenpiAgent) and (agent.host, agent.port, agent.execute_steps) == ("localhost", 8123, 5)
    assert agent.env_kwargs == {
        "obs_mode": "rgb",
        "cameras": ["agentview", "eye_in_hand"],
        "image_flip": "horizontal",
        "camera_size": 256,
    }
    from benchmarks.evaluate import AgentFactory

    plugin = AgentFactory("agents.remote:OpenpiAgent", {"host": "gpu-box", "port": 9000, "privileged": True})()
    assert (plugin.address, plugin.env_kwargs["obs_mode"]) == ("gpu-box:9000", "rgb+state")
    for bad in ("openpi:localhost", "openpi:host:port", "openpi::8000"):
        with pytest.raises(ValueError, match="openpi:HOST:PORT"):
            make_agent(bad)


def test_frames_and_state_are_openpis_libero_observation():
    rng = np.random.default_rng(0)
    raw = _frame(rng, 256)  # robosuite's raw, upside-down frame
    upright = raw[::-1]
    expected = image_tools.resize_with_pad(np.ascontiguousarray(raw[::-1, ::-1]), 224, 224)  # openpi's client
    for image_flip in ("none", "vertical", "horizontal"):
        sent = to_openpi_frame(flip(upright, image_flip), image_flip, 224)
        assert sent.dtype == np.uint8 and sent.shape == (224, 224, 3)
        np.testing.assert_array_equal(sent, expected, err_msg=image_flip)
    np.testing.assert_array_equal(flip(upright, "horizontal"), raw[::-1, ::-1])  # the env's "horizontal" is openpi's
    state = openpi_state(_proprio(0.5))
    np.testing.assert_allclose(state, [0.1, 0.2, 0.3, 0.0, 0.0, 0.5, 0.03, -0.03], atol=1e-6)
    assert state.dtype == np.float32


def test_the_agent_reads_the_orientation_of_the_env_it_is_reset_with():
    from types import SimpleNamespace

    agent = OpenpiAgent()
    rng = np.random.default_rng(6)
    upright = _frame(rng, 224)
    obs = {"agentview_rgb": upright, "eye_in_hand_rgb": upright, "proprio": _proprio()}
    agent.reset(SimpleNamespace(unwrapped=SimpleNamespace(image_flip="none")))
    np.testing.assert_array_equal(agent.observation(obs, "go")["observation/image"], upright[:, ::-1])
    agent.reset(SimpleNamespace(unwrapped=SimpleNamespace(image_flip="horizontal")))
    np.testing.assert_array_equal(agent.observation(obs, "go")["observation/image"], upright)


def test_the_server_maps_openpi_observations_back_to_ours():
    rng = np.random.default_rng(1)
    agent = StubAgent({"obs_mode": "rgb", "cameras": ["agentview", "eye_in_hand"], "camera_size": 32})
    with serve(agent, port=0) as server:
        client = _client(server.port)
        meta = client.get_server_metadata()
        assert meta["agent"] == "stub" and meta["env_kwargs"] == agent.env_kwargs
        assert meta["observation_keys"] == ["observation/image", "observation/wrist_image", "prompt"]
        image, wrist = _frame(rng), _frame(rng)
        reply = client.infer(
            {
                "observation/image": image,
                "observation/wrist_image": wrist,
                "observation/state": np.zeros(8, np.float32),
                "prompt": "pick it up",
            }
        )
        np.testing.assert_array_equal(reply["actions"], np.full((4, 7), 0.5, np.float32))
        obs, language = agent.seen[-1]
        assert language == "pick it up" and set(obs) == {"agentview_rgb", "eye_in_hand_rgb"}
        np.testing.assert_array_equal(obs["agentview_rgb"], image[:, ::-1])  # openpi's frame, upright again
        np.testing.assert_array_equal(obs["eye_in_hand_rgb"], wrist[:, ::-1])
        client.infer(
            {"observation/image": _frame(rng, 224), "observation/wrist_image": _frame(rng, 224), "prompt": "x"}
        )
        assert agent.seen[-1][0]["agentview_rgb"].shape == (32, 32, 3)  # resized to the checkpoint's camera size


def test_a_state_checkpoint_needs_the_extra_keys_and_says_so():
    rng = np.random.default_rng(2)
    agent = StubAgent({"obs_mode": "state"})
    with serve(agent, port=0) as server:
        client = _client(server.port)
        openpi_only = {
            "observation/image": _frame(rng, 224),
            "observation/wrist_image": _frame(rng, 224),
            "observation/state": np.zeros(8, np.float32),
            "prompt": "go",
        }
        with pytest.raises(RuntimeError, match="observation error: .*observation/mugil_state"):
            client.infer(openpi_only)  # openpi's own client raises our message
        assert not agent.seen
        # the connection stays open; our client sends the extra keys when privileged
        ours = OpenpiAgent("127.0.0.1", server.port, privileged=True, image_flip="none")
        assert ours.env_kwargs["obs_mode"] == "rgb+state"
        obs = {
            "agentview_rgb": _frame(rng),
            "eye_in_hand_rgb": _frame(rng),
            "proprio": _proprio(),
            "state": rng.standard_normal(78).astype(np.float32),
        }
        assert ours.predict_action_chunk(obs, "go").shape == (4, 7)
        seen, language = agent.seen[-1]
        np.testing.assert_array_equal(seen["proprio"], obs["proprio"])
        np.testing.assert_array_equal(seen["state"], obs["state"])
        assert language == "go" and "actions" in client.infer(
            {**openpi_only, **{"observation/mugil_state": obs["state"], "observation/mugil_proprio": obs["proprio"]}}
        )


@pytest.mark.parametrize(
    ("reply", "match"),
    [
        ({"oops": 1}, "no 'actions'"),
        ({"error": "no such camera"}, "the server says: no such camera"),
        ({"actions": np.zeros((10, 6), np.float32)}, r"shape \(H, 7\), got \(10, 6\)"),
        ({"actions": np.zeros(7, np.float32)}, r"shape \(H, 7\), got \(7,\)"),
        ({"actions": np.zeros((0, 7), np.float32)}, r"got \(0, 7\)"),
        ({"actions": "left"}, "not a numeric array"),
        (
            {"actions": np.array([[0.0] * 6 + [np.nan]] * 3, np.float32)},
            r"3 NaN or inf values \(chunk rows \[0, 1, 2\]\)",
        ),
        (
            {"actions": np.array([[0.0] * 7, [np.inf] + [0.0] * 6], np.float32)},
            r"1 NaN or inf values \(chunk rows \[1\]\)",
        ),
    ],
)
def test_a_bad_reply_is_a_clear_value_error(reply, match):
    rng = np.random.default_rng(3)
    obs = {"agentview_rgb": _frame(rng), "eye_in_hand_rgb": _frame(rng), "proprio": _proprio()}
    with serve(ReplyPolicy(reply), port=0) as server:
        agent = OpenpiAgent("127.0.0.1", server.port)
        with pytest.raises(ValueError, match=match):
            agent.predict_action_chunk(obs, "go")
        with pytest.raises(ValueError, match="lacks"):
            agent.predict_action_chunk({"proprio": _proprio()}, "go")


def test_no_server_is_a_connection_error():
    with serve(ReplyPolicy({}), port=0) as server:
        port = server.port
    agent = OpenpiAgent("127.0.0.1", port, connect_timeout=0)
    rng = np.random.default_rng(4)
    with pytest.raises(ConnectionError, match="no policy server"):
        agent.predict_action_chunk(
            {"agentview_rgb": _frame(rng), "eye_in_hand_rgb": _frame(rng), "proprio": _proprio()}, "go"
        )


@pytest.fixture(scope="module")
def smoke_checkpoint(annotated_demos, language_cache, tmp_path_factory):
    """A tiny image MDT: the ``smoke`` preset (both 32 px cameras), 2 optimiser steps on the shared demos."""
    from agents.train import train

    out = tmp_path_factory.mktemp("openpi_smoke")
    return train(
        "mdt",
        annotated_demos,
        out,
        preset="smoke",
        cache_dir=language_cache,
        progress=False,
        overrides={"epochs": 1, "steps_per_epoch": 2, "batch_size": 4},
    )


@pytest.mark.sim
def test_the_openpi_client_drives_a_served_checkpoint(smoke_checkpoint):
    from agents.checkpoint import load_agent
    from mugil_envs.tasks.suites import get_task

    prompt = get_task("LIBERO-Object", 0).language
    rng = np.random.default_rng(5)
    image, wrist = _frame(rng), _frame(rng)  # upright, at the checkpoint's 32 px
    local = load_agent(smoke_checkpoint, seed=3)
    expected = local.predict_action_chunk({"agentview_rgb": image, "eye_in_hand_rgb": wrist}, prompt)
    with serve(load_agent(smoke_checkpoint, seed=3), port=0) as server:
        client = _client(server.port)
        meta = client.get_server_metadata()
        assert (meta["agent"], meta["action_horizon"]) == ("mdt", 10) and meta["env_kwargs"] == local.env_kwargs
        reply = client.infer(
            {
                "observation/image": np.ascontiguousarray(image[:, ::-1]),
                "observation/wrist_image": np.ascontiguousarray(wrist[:, ::-1]),
                "observation/state": np.zeros(8, np.float32),
                "prompt": prompt,
            }
        )
        assert reply["actions"].shape == (10, 7) and reply["actions"].dtype == np.float32
        np.testing.assert_array_equal(reply["actions"], np.clip(expected, -1.0, 1.0))  # the action space's range
        big = client.infer(
            {"observation/image": _frame(rng, 224), "observation/wrist_image": _frame(rng, 224), "prompt": prompt}
        )
        assert big["actions"].shape == (10, 7)


class RecordingPolicy:
    """A deterministic openpi-style policy: a 10-step chunk of small pushes, gripper open; records every query."""

    def __init__(self):
        self.seen: list[dict] = []

    def infer(self, obs):
        """The same chunk every time."""
        self.seen.append(obs)
        actions = np.zeros((10, 7), np.float32)
        actions[:, 2], actions[:, 6] = 0.1, -1.0
        return {"actions": actions}


@pytest.mark.sim
def test_the_evaluator_runs_an_openpi_agent_against_a_server(tmp_path):
    import gymnasium as gym

    import mugil_envs  # noqa: F401
    from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
    from mugil_envs.tasks.suites import get_task

    policy = RecordingPolicy()
    with serve(policy, port=0) as server:
        factory = AgentFactory("agents.registry:make_agent", {"spec": f"openpi:127.0.0.1:{server.port}"})
        spec = EvalSpec(
            agent=factory,
            suites=("LIBERO-Object",),
            task_ids=(0,),
            rollouts=1,
            max_steps=10,
            env_kwargs={"render_quality": "fast"},
            preset="test",
        )
        result = evaluate(spec, tmp_path, workers=0)
    assert [e.steps for e in result.episodes] == [10]
    assert result.env["image_flip"] == "horizontal" and result.env["camera_size"] == 256
    assert len(policy.seen) == 2  # 10 steps, 5 executed of each chunk
    for obs in policy.seen:
        assert set(obs) == OPENPI_KEYS
        for key in ("observation/image", "observation/wrist_image"):
            assert obs[key].shape == (224, 224, 3) and obs[key].dtype == np.uint8
        assert obs["observation/state"].shape == (8,)
        assert obs["prompt"] == get_task("LIBERO-Object", 0).language
    # the first query is the first observation of the episode, rendered as openpi's LIBERO client renders it
    episode = spec.episodes()[0]
    env = gym.make(
        "MuGIL/LIBERO-Object",
        task_id=0,
        render_quality="fast",
        obs_mode="rgb",
        cameras=("agentview", "eye_in_hand"),
        camera_size=256,
        image_flip="horizontal",
    )
    try:
        obs, _ = env.reset(seed=episode.seed, options={"task_id": 0, "init_state": episode.init_state})
    finally:
        env.close()
    first = policy.seen[0]
    expected = image_tools.resize_with_pad(obs["agentview_rgb"], 224, 224)
    np.testing.assert_array_equal(first["observation/image"], expected)
    np.testing.assert_allclose(first["observation/state"], openpi_state(obs["proprio"]), atol=1e-6)


class SlowPolicy(RecordingPolicy):
    """Answers after ``delay`` seconds."""

    def __init__(self, delay: float):
        super().__init__()
        self.delay = delay

    def infer(self, obs):
        """The chunk, late."""
        time.sleep(self.delay)
        return super().infer(obs)


def test_a_server_that_does_not_answer_in_time_is_a_connection_error_naming_it():
    rng = np.random.default_rng(6)
    obs = {"agentview_rgb": _frame(rng), "eye_in_hand_rgb": _frame(rng), "proprio": _proprio()}
    with pytest.raises(ValueError, match="request_timeout must be > 0"):
        OpenpiAgent("127.0.0.1", 1, request_timeout=0)
    with serve(SlowPolicy(1.5), port=0) as server:
        agent = OpenpiAgent("127.0.0.1", server.port, request_timeout=0.3)
        start = time.monotonic()
        with pytest.raises(ConnectionError, match=rf"127\.0\.0\.1:{server.port} sent no reply within 0\.3 s"):
            agent.predict_action_chunk(obs, "go")
        assert time.monotonic() - start < 1.4  # it did not wait for the reply
        patient = OpenpiAgent("127.0.0.1", server.port, request_timeout=5)
        assert patient.predict_action_chunk(obs, "go").shape == (10, 7)


class DyingPolicy(RecordingPolicy):
    """Stops its own server when asked for chunk number ``calls + 1``, before answering."""

    def __init__(self, calls: int):
        super().__init__()
        self.calls = calls
        self.server = None

    def infer(self, obs):
        """The chunk; or the server goes away."""
        if len(self.seen) == self.calls:
            stopper = threading.Thread(target=self.server.stop)
            stopper.start()
            stopper.join(timeout=10)
        return super().infer(obs)


@pytest.mark.sim
def test_a_server_dying_mid_evaluation_names_it_and_loses_no_finished_episode(tmp_path):
    from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate

    dying = DyingPolicy(calls=2)  # episode 0 takes chunks 1-2 (10 steps, 5 of each chunk), episode 1 dies at once
    with serve(dying, port=0) as server:
        dying.server = server
        port = server.port
        spec = EvalSpec(
            agent=AgentFactory("agents.registry:make_agent", {"spec": f"openpi:127.0.0.1:{port}"}),
            suites=("LIBERO-Object",),
            task_ids=(0,),
            rollouts=2,
            max_steps=10,
            env_kwargs={"render_quality": "fast", "camera_size": 64},
            preset="test",
        )
        with pytest.raises(RuntimeError, match=rf"policy server at 127\.0\.0\.1:{port} closed the connection"):
            evaluate(spec, tmp_path, workers=0)
    (journal,) = tmp_path.glob("*.episodes.jsonl")
    lines = [json.loads(line) for line in journal.read_text().splitlines()]
    assert [r["episode"] for r in lines[1:]] == [0]  # a header, then the one finished episode
    assert not list(tmp_path.glob("*.json"))  # no result file from a broken run
    # a server back on the same address: the rerun resumes, asking only for the episode that was lost
    again = RecordingPolicy()
    with serve(again, port=port):
        result = evaluate(spec, tmp_path, workers=0)
    assert [e.episode for e in result.episodes] == [0, 1] and len(again.seen) == 2


class ActionLog:
    """A recorder keeping every action and the final proprio of each episode."""

    def __init__(self):
        self.episodes: list[dict] = []

    def __call__(self, episode, env):
        """A new episode: this log is its recorder."""
        self.episodes.append({"actions": [], "final": None})
        return self

    def step(self, t, obs, info, language, action):
        """Keep the action."""
        self.episodes[-1]["actions"].append(np.array(action))

    def finish(self, obs, info, record):
        """Keep the final joint state."""
        self.episodes[-1]["final"] = np.array(obs["proprio"])


@pytest.fixture(scope="module")
def state_checkpoint(annotated_demos, language_cache, tmp_path_factory):
    """A tiny state MDT (2 optimiser steps on the shared demos)."""
    from agents.train import train

    out = tmp_path_factory.mktemp("openpi_state")
    return train(
        "mdt",
        annotated_demos,
        out,
        preset="smoke",
        cache_dir=language_cache,
        progress=False,
        overrides={"obs_mode": "state", "mgf_weight": 0.0, "epochs": 1, "steps_per_epoch": 2, "batch_size": 4},
    )


@pytest.mark.sim
def test_a_served_checkpoint_gives_the_in_process_agents_episodes(state_checkpoint, tmp_path):
    """The runner against our server (privileged state over the wire) == the runner with the agent in process."""
    from agents.checkpoint import load_agent
    from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate

    common = {"suites": ("LIBERO-Object",), "task_ids": (0,), "rollouts": 2, "max_steps": 12, "preset": "test"}
    local_log, served_log = ActionLog(), ActionLog()
    local = evaluate(
        EvalSpec(
            agent=AgentFactory("agents.registry:make_agent", {"spec": "mdt", "checkpoint": str(state_checkpoint)}),
            **common,
        ),
        tmp_path / "local",
        workers=0,
        recorder=local_log,
    )
    # the server samples from torch's global generator, which the evaluator seeds per episode in this process
    with serve(load_agent(state_checkpoint), port=0) as server:
        execute = server.metadata["execute_steps"]
        factory = AgentFactory(
            "agents.remote:OpenpiAgent",
            {"host": "127.0.0.1", "port": server.port, "privileged": True, "camera_size": 32, "execute_steps": execute},
        )
        served = evaluate(EvalSpec(agent=factory, **common), tmp_path / "served", workers=0, recorder=served_log)
    assert served.env["obs_mode"] == "rgb+state" and local.env["obs_mode"] == "state"
    for a, b in zip(local.episodes, served.episodes, strict=True):
        assert (a.steps, a.success, a.stages_reached, a.stage_first_step) == (
            b.steps,
            b.success,
            b.stages_reached,
            b.stage_first_step,
        )
    for a, b in zip(local_log.episodes, served_log.episodes, strict=True):
        assert len(a["actions"]) == len(b["actions"]) == 12
        np.testing.assert_array_equal(np.stack(a["actions"]), np.stack(b["actions"]))
        np.testing.assert_array_equal(a["final"], b["final"])
    assert np.ptp(np.stack(local_log.episodes[0]["actions"]), axis=0).max() > 0  # the actions do vary


@pytest.mark.sim
def test_the_serving_benchmark_times_the_protocol_and_each_checkpoint_both_ways(smoke_checkpoint):
    from benchmarks.perf.serve_speed import measure, table

    rows = measure([str(smoke_checkpoint)], requests=2, warmup=1)
    assert [r["label"].rsplit(", ", 1)[-1] for r in rows] == [
        "protocol only (fixed 10-step chunk)",
        "in process",
        "served",
    ]
    assert all(r["ms"] > 0 and r["per_s"] > 0 for r in rows)
    assert rows[2]["baseline_ms"] == rows[1]["ms"]
    assert "served / in process" in table(rows, 2) and " ms)" in table(rows, 2)


@pytest.mark.sim
def test_benchmarks_run_evaluates_a_served_policy_onto_the_leaderboard(tmp_path):
    from benchmarks.run import main

    policy = RecordingPolicy()
    with serve(policy, port=0) as server:
        spec = f"openpi:127.0.0.1:{server.port}"
        where = [
            "--results",
            str(tmp_path / "results"),
            "--leaderboard",
            str(tmp_path / "board"),
            "--out",
            str(tmp_path / "runs"),
        ]
        assert (
            main(
                [
                    "--agent",
                    spec,
                    "--agent-arg",
                    "request_timeout=30",
                    "--suite",
                    "LIBERO-Object",
                    "--tasks",
                    "0",
                    "--rollouts",
                    "1",
                    "--workers",
                    "0",
                    *where,
                ]
            )
            == 0
        )
    (path,) = (tmp_path / "results").glob("*.json")
    result = json.loads(path.read_text())
    assert result["agent"]["name"] == "openpi" and result["env"]["image_flip"] == "horizontal"
    assert result["agent"]["kwargs"]["request_timeout"] == 30 and result["env"]["render_quality"] == "full"
    assert [e["steps"] for e in result["episodes"]] == [280] and len(policy.seen) == 56  # 5 actions of each chunk
    assert spec in (tmp_path / "board" / "README.md").read_text()


class LoudAgent(StubAgent):
    """A chunk outside the action space."""

    def predict_action_chunk(self, obs, language):
        """Actions in [-1.66, 0.6], as a served checkpoint once answered."""
        super().predict_action_chunk(obs, language)
        return np.linspace(-1.66, 0.6, 28, dtype=np.float32).reshape(4, 7)


def test_served_actions_are_clipped_to_the_action_space_and_say_so():
    rng = np.random.default_rng(5)
    with serve(LoudAgent({"obs_mode": "rgb", "cameras": ["agentview"], "camera_size": 32}), port=0) as server:
        reply = _client(server.port).infer({"observation/image": _frame(rng, 224), "prompt": "go"})
    assert reply["actions"].min() == -1.0 and reply["actions"].max() == pytest.approx(0.6)
    assert reply["actions_unclipped_range"] == [pytest.approx(-1.66), pytest.approx(0.6)]


@pytest.mark.sim
def test_another_policy_behind_the_same_address_is_another_run(tmp_path):
    """The run's identity holds the server's metadata: pi0 then pi0.5 on one port are two runs, two rows."""
    from benchmarks.run import main

    where = [
        "--results",
        str(tmp_path / "results"),
        "--leaderboard",
        str(tmp_path / "board"),
        "--out",
        str(tmp_path / "runs"),
    ]
    port, queried = None, []
    for name in ("policy-a", "policy-b", "policy-a"):  # the third: the first server again, its run already done
        policy = RecordingPolicy()
        with serve(policy, port=port or 0, metadata={"policy": name}) as server:
            port = server.port
            assert (
                main(
                    [
                        "--agent",
                        f"openpi:127.0.0.1:{port}",
                        "--suite",
                        "LIBERO-Object",
                        "--tasks",
                        "0",
                        "--rollouts",
                        "1",
                        "--workers",
                        "0",
                        *where,
                    ]
                )
                == 0
            )
        queried.append(bool(policy.seen))
    assert queried == [True, True, False]  # the second server was asked; the first one's result came back only once
    results = [json.loads(p.read_text()) for p in sorted((tmp_path / "results").glob("*.json"))]
    assert sorted(r["config"]["server_metadata"]["policy"] for r in results) == ["policy-a", "policy-b"]
    labels = {r["agent"]["label"] for r in results}
    assert len(labels) == 2 and all(label in (tmp_path / "board" / "README.md").read_text() for label in labels)
