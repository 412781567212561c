"""Builders shared by the leaderboard tests: measured runs of synthetic episodes (no simulator).

Imported by name (`from run_builders import study_run`): pytest puts this folder on ``sys.path``.
"""

from __future__ import annotations

from benchmarks.results import EpisodeRecord, RunResult
from mugil_envs.tasks.suites import SUITE_MAX_STEPS


def study_run(
    run_id: str, label: str, episodes: list[EpisodeRecord], config: dict, language: str = "coarse"
) -> RunResult:
    """A ``study``-preset run of ``label`` over ``episodes`` (their suites, 10 tasks each, suite step limits)."""
    suites = sorted({e.suite for e in episodes})
    return RunResult(
        run_id=run_id,
        identity="x",
        preset="study",
        config={"train_preset": "quick", **config},  # as a study arm's training config names its preset
        agent={
            "label": label,
            "name": label,
            "target": "agents.registry:make_agent",
            "kwargs": {"spec": label, "checkpoint": f"/runs/{label}-{config.get('seed')}.pt"},
        },
        protocol={
            "rollouts_per_task": 20,
            "tasks": {s: list(range(10)) for s in suites},
            "init_states": "i mod 50",
            "step_limits": {s: SUITE_MAX_STEPS[s] for s in suites},
            "settle_steps": 10,
            "language": language,
            "terminate_on_success": True,
        },
        env={
            "obs_mode": "state",
            "cameras": [],
            "camera_size": 128,
            "render_quality": "fast",
            "image_flip": "none",
            "env_version": 0,
        },
        seeds={"seed": 0},
        versions={},
        git={"commit": "0" * 40, "dirty": False},
        hardware={"cpu": "test", "cores": 2, "gpus": []},
        started="2026-12-15T00:00:00+00:00",
        finished="2026-12-15T01:00:00+00:00",
        episodes=episodes,
    )
