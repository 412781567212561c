"""``--rerun DIR``: an episode's recording, read back with rerun's own reader, holds what explains and reproduces it."""

import json

import numpy as np
import pytest

from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
from benchmarks.recording import RerunRecorder

pytestmark = pytest.mark.sim


def test_a_recording_holds_frames_actions_proprio_stages_language_and_the_episode(tmp_path, read_rrd):
    spec = EvalSpec(
        agent=AgentFactory("agents.reference:RandomAgent", {"seed": 0}, label="random"),
        suites=("LIBERO-Object",),
        task_ids=(0,),
        rollouts=1,
        max_steps=6,
        preset="test",
        env_kwargs={
            "obs_mode": "rgb",
            "cameras": ("agentview", "eye_in_hand"),
            "camera_size": 32,
            "render_quality": "fast",
        },
    )
    result = evaluate(spec, tmp_path / "results", workers=0, recorder=RerunRecorder(str(tmp_path / "rrd")))
    (episode,) = result.episodes
    (path,) = (tmp_path / "rrd" / "LIBERO-Object").glob("*.rrd")
    entities = read_rrd(path)
    for entity in (
        "/camera/agentview",
        "/camera/eye_in_hand",
        "/world/ee",
        "/stage/index",
        "/instruction/given",
        "/action",
        "/proprio",
        "/success",
        "/episode",
    ):
        assert entity in entities, sorted(entities)
    actions = [v for k, vs in entities["/action"].items() if "Scalars" in k or "scalars" in k for v in vs]
    assert len(actions) == episode.steps and all(len(np.ravel(a)) == 7 for a in actions)
    proprio = [v for k, vs in entities["/proprio"].items() if "calars" in k for v in vs]
    assert len(proprio) == episode.steps and all(len(np.ravel(p)) == 16 for p in proprio)
    text = entities["/episode"]["TextDocument:text"][0]
    document = json.loads(text if isinstance(text, str) else text[0])
    assert (document["init_state"], document["seed"], document["task_id"]) == (episode.init_state, episode.seed, 0)
