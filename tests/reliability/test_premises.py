"""Task premises: the BDDL ``:init`` atoms after reset and settling, in the env's info and in eval records."""

from __future__ import annotations

import tempfile

import numpy as np
import pytest

from benchmarks import premises
from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
from mugil_envs.env import LiberoEnv
from mugil_envs.tasks.bddl import load_problem
from mugil_envs.tasks.premises import failing_premises, holds, is_zone_atom
from mugil_envs.tasks.suites import get_task

pytestmark = pytest.mark.sim
BOWL_ON_RAMEKIN = ("on", "akita_black_bowl_1", "glazed_rim_porcelain_ramekin_1")
"""LIBERO-Spatial task 5's premise that mujoco >= 3.4 breaks."""


def _shift(scene, name: str, dx: float) -> None:
    """Move object ``name`` by ``dx`` metres along x (its free joint) and recompute the kinematics."""
    joint = scene.base.get_object(name).joints[0]
    qpos = scene.sim.data.get_joint_qpos(joint).copy()
    qpos[0] += dx
    scene.sim.data.set_joint_qpos(joint, qpos)
    scene.sim.forward()


def test_reset_reports_premise_ok_and_a_displaced_object_breaks_its_atoms():
    task = get_task("LIBERO-Spatial", 5)
    problem = load_problem(task)
    env = LiberoEnv(task.suite, task_id=task.index, obs_mode="state")
    try:
        _, info = env.reset(seed=0, options={"init_state": 0})
        scene = env.scene
        assert info["premise_ok"] is True and failing_premises(scene, problem) == ()
        assert "premise_ok" not in env.step(np.zeros(7))[-1]  # reset-time only
        strict = failing_premises(scene, problem, strict=True)  # LIBERO's literal zone check fails the shipped state
        assert strict and all(is_zone_atom(scene, a) for a in strict)
        _shift(scene, "akita_black_bowl_1", 0.1)
        _shift(scene, "plate_1", 0.1)
        assert failing_premises(scene, problem) == (BOWL_ON_RAMEKIN, ("on", "plate_1", "main_table_plate_region"))
        assert holds(scene, ("on", "akita_black_bowl_2", "cookies_1"))
    finally:
        env.close()


def test_cli_table_and_the_evaluator_flag_the_same_broken_init_state(capsys):
    premises.main(["--suite", "LIBERO-Spatial", "--tasks", "0", "--init-states", "3"])
    table = capsys.readouterr().out
    assert "**1 of 3 (task, init state) pairs fail.**" in table and "| LIBERO-Spatial | 0 | 1/3 |" in table
    assert "| LIBERO-Spatial | 0 | 2 | `on akita_black_bowl_1 main_table_between_plate_ramekin_region` |" in table
    spec = EvalSpec(
        agent=AgentFactory("agents.reference:RandomAgent", {"seed": 0}),
        suites=("LIBERO-Spatial",),
        task_ids=(0,),
        rollouts=3,
        max_steps=1,
        env_kwargs={"obs_mode": "state"},
    )
    with tempfile.TemporaryDirectory() as results:
        result = evaluate(spec, results, workers=0)
    assert [e.premise_ok for e in result.episodes] == [True, True, False]


def test_the_cli_lists_a_scene_whose_simulation_goes_unstable_after_settling(capsys):
    """LIBERO-10 task 5 at init state 18: MuJoCo finds a NaN acceleration at the first no-op and resets the state."""
    premises.main(["--suite", "LIBERO-10", "--tasks", "5", "--init-states", "19"])
    table = capsys.readouterr().out
    assert f"**1 of 19 go unstable within {premises.PROBE_STEPS} open-gripper no-op steps after settling**" in table
    assert "LIBERO-10 task 5 init state 18." in table and "| LIBERO-10 | 5 | 0/19 | 1/19 |" in table


def test_bad_cli_arguments_are_clear_errors():
    with pytest.raises(ValueError, match=r"task_id must be an int in \[0, 10\) for LIBERO-Spatial, got 12"):
        premises.main(["--suite", "LIBERO-Spatial", "--tasks", "12"])
    with pytest.raises(ValueError, match="unknown suite 'LIBERO-11'"):
        premises.main(["--suite", "LIBERO-11"])
    with pytest.raises(SystemExit):
        premises.main(["--suite", "LIBERO-Spatial", "--init-states", "0"])


def test_the_premise_table_is_the_same_on_two_workers(capsys):
    """``benchmarks.premises --workers 2`` checks the tasks in two processes and prints the table one process does."""
    from benchmarks.premises import main

    argv = ["--suite", "LIBERO-Object", "--tasks", "0", "1", "--init-states", "2"]
    main(argv)
    one = capsys.readouterr().out
    main([*argv, "--workers", "2"])
    two = capsys.readouterr().out
    strip = lambda text: [ln for ln in text.splitlines() if not ln.startswith("Premises of")]  # noqa: E731 (wall times)
    assert strip(one) == strip(two) and "| LIBERO-Object | 1 |" in one
