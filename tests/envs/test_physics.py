"""``physics="exact"`` steps bit-identically to LIBERO's own env on every evaluation task.

For each of the 40 tasks: LIBERO's ``ControlEnv`` (no renderer, no camera observations, its soft
reset) and our scene start from the same fixture placement and fixed init state 0, then take the
same 300 seeded random actions (our scene at ``fast`` quality, whose physics model is compiled without
textures), then both reset to init state 1 and take 100 more (a reset must leave
nothing stale); ``[time, qpos, qvel]`` must be equal bit for bit after every step, the success
checks must agree, and so must the observations (proprio and object poses, which robosuite's
observables sample once per control step). Any difference in a single MuJoCo call or float operation shows
at once: the trajectories are chaotic.

LIBERO's env resets hard by default (it rebuilds the model). Its soft reset and ours leave the same
state; after a hard reset the constraint solver's warm start (``qacc_warmstart``) differs in the last
bits, so the first step differs there too (``docs/environments.md``).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from mugil_envs.tasks.suites import EVAL_SUITES, suite_tasks

pytestmark = pytest.mark.sim

STEPS = 300


def _first_divergence(
    suite: str, task_id: int, steps: int = STEPS, physics: str = "exact", quality: str = "fast"
) -> tuple[str, int, int | None]:
    """``(suite, task_id, first step whose state differs, or None)`` for LIBERO's env against ours.

    ``quality="fast"`` (what evaluations use) compiles our physics model without textures
    (``mugil_envs.sim.scene.textureless_compile``); ``full`` compiles LIBERO's MJCF as LIBERO does.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from libero.libero import get_libero_path
    from libero.libero.envs.env_wrapper import ControlEnv

    import mugil_envs  # noqa: F401  (MUJOCO_GL before robosuite)
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.suites import get_task

    task = get_task(suite, task_id)
    ours = LiberoScene(task, physics=physics, render_quality=quality)
    upstream = ControlEnv(
        bddl_file_name=os.path.join(get_libero_path("bddl_files"), task.bddl_file),
        has_offscreen_renderer=False,
        use_camera_obs=False,
        ignore_done=True,
        hard_reset=False,
    )
    try:
        offset = 0
        for episode, (init_state, n) in enumerate(((0, steps), (1, steps // 3))):  # a second episode: nothing stale
            ours.reset(init_state, placement_seed=episode)
            np.random.seed(episode)  # the fixture placement our scene draws from placement_seed
            upstream.reset()
            for robot in upstream.env.robots:  # robosuite's soft reset keeps the gripper's command ramp; ours zeroes it
                robot.gripper.current_action = np.zeros(robot.gripper.dof)
            upstream.set_init_state(ours.init_states[init_state])
            actions = np.random.default_rng([task_id, 7, episode]).uniform(-1, 1, (n, 7))
            for t, action in enumerate(actions):
                ours.step(action)
                obs, _, done, _ = upstream.step(action)
                state = np.asarray(upstream.env.sim.get_state().flatten(), np.float64)
                if (
                    not np.array_equal(ours.flat_state(), state)
                    or ours.is_success() != bool(done)
                    or not _same_observations(ours, obs)
                ):
                    return suite, task_id, offset + t
            offset += n
        return suite, task_id, None
    finally:
        ours.close()
        upstream.close()


def _same_observations(ours, obs: dict) -> bool:
    """Whether ``ours`` observes what robosuite's observables gave LIBERO's env (proprio and object poses)."""
    robot = ours.robot_obs()
    if any(not np.array_equal(v, obs[k]) for k, v in robot.items()):
        return False
    objects = list(ours.base.objects_dict)
    poses = np.concatenate([np.concatenate([obs[f"{n}_pos"], obs[f"{n}_quat"]]) for n in objects]).astype(np.float32)
    return bool(np.array_equal(ours.privileged_state()[: 7 * len(objects)], poses))


def test_exact_physics_is_bit_identical_to_liberos_env_on_every_evaluation_task():
    tasks = [(suite, i) for suite in EVAL_SUITES for i in range(len(suite_tasks(suite)))]
    with ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("forkserver")) as pool:
        results = list(pool.map(_first_divergence, *zip(*tasks, strict=True)))
    diverged = [(s, i, t) for s, i, t in results if t is not None]
    assert len(results) == 40 and not diverged, f"(suite, task, first differing step): {diverged}"


def test_exact_physics_is_bit_identical_on_one_task_per_suite():
    """The quick guard ``make test`` runs first (all 40 tasks: above).

    A numpy, scipy or numba build whose ``dot`` rounds otherwise than robosuite's breaks identity, and
    this fails within a minute of the install.
    """
    results = [_first_divergence(suite, 0, steps=90) for suite in EVAL_SUITES]
    results.append(_first_divergence("LIBERO-10", 9, steps=90, quality="full"))
    assert not [r for r in results if r[2] is not None], f"(suite, task, first differing step): {results}"


def test_lean_physics_starts_like_exact_and_tracks_it_to_rounding():
    """Lean's first step after a reset is robosuite's, as exact's: 50 random steps later the sites agree to 1 mm."""
    import mugil_envs  # noqa: F401
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.suites import get_task

    for suite, task_id in (("LIBERO-Object", 6), ("LIBERO-10", 9)):
        exact, lean = (LiberoScene(get_task(suite, task_id), physics=p) for p in ("exact", "lean"))
        try:
            for scene in (exact, lean):
                scene.reset(0, placement_seed=0)
            for action in np.random.default_rng([task_id, 7, 0]).uniform(-1, 1, (50, 7)):
                exact.step(action)
                lean.step(action)
                assert np.abs(exact.data.site_xpos - lean.data.site_xpos).max() < 1e-3
            assert not np.array_equal(exact.flat_state(), lean.flat_state())  # another pipeline, not a copy
        finally:
            exact.close()
            lean.close()


def test_the_comparison_sees_a_difference():
    """The same check fails when one side differs by one ulp in one joint, so an equality above means something."""
    import mugil_envs  # noqa: F401
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.suites import get_task

    a, b = (LiberoScene(get_task("LIBERO-Object", 0)) for _ in range(2))
    try:
        for scene in (a, b):
            scene.reset(0, placement_seed=0)
        b.data.qpos[0] = np.nextafter(b.data.qpos[0], np.inf)
        action = np.zeros(7)
        for _ in range(3):
            a.step(action)
            b.step(action)
        assert not np.array_equal(a.flat_state(), b.flat_state())
    finally:
        a.close()
        b.close()


def test_lean_physics_is_a_different_trajectory_that_still_solves_a_task():
    """``physics="lean"`` is opt-in and not bit-identical; the expert still solves a pick and place with it."""
    import gymnasium as gym

    import mugil_envs  # noqa: F401
    from mugil_envs.expert import run_episode

    finals = {}
    for physics in ("lean", "exact"):
        env = gym.make("MuGIL/LIBERO-Object", task_id=0, obs_mode="state", physics=physics)
        try:
            *_, (obs, _, _, _, info) = run_episode(env, init_state=0)
            assert info["is_success"], f"{physics}: the expert failed at stage {info['stage']}/{info['num_stages']}"
            finals[physics] = env.unwrapped.scene.flat_state()
        finally:
            env.close()
    assert not np.array_equal(finals["lean"], finals["exact"])
