"""The compiled OSC kernels (``mugil_envs.sim.osc``) against robosuite's own controller."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mugil_envs.sim.osc import osc_torques, robosuite_osc_torques, spd_inverse


def test_spd_inverse_is_the_inverse_and_falls_back_to_pinv_when_singular():
    rng = np.random.default_rng(0)
    for n in (3, 6, 7):
        a = rng.normal(size=(n, n))
        spd = a @ a.T + 0.1 * np.eye(n)
        np.testing.assert_allclose(spd_inverse(spd) @ spd, np.eye(n), atol=1e-9)
        singular = a[:, : n - 1] @ a[:, : n - 1].T  # rank n - 1: robosuite's pinv semantics, not a blow-up
        np.testing.assert_allclose(spd_inverse(singular), np.linalg.pinv(singular), atol=1e-8)
        assert np.all(np.isfinite(spd_inverse(np.zeros((n, n)))))


@pytest.mark.sim
def test_the_kernels_compute_robosuites_torques_along_a_random_trajectory():
    import mugil_envs  # noqa: F401  (MUJOCO_GL before robosuite)
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.suites import get_task

    scene = LiberoScene(get_task("LIBERO-10", 3))
    try:
        scene.reset(0, placement_seed=0)
        robot = scene.base.robots[0]
        c, model, data = robot.controller, scene.model, scene.data
        site = model.site(c.eef_name).id
        qpos_index, qvel_index = (np.asarray(i, dtype=np.int64) for i in (c.qpos_index, c.qvel_index))
        low, high = robot.torque_limits
        jacp, jacr, full_m = np.zeros((3, model.nv)), np.zeros((3, model.nv)), np.zeros((model.nv, model.nv))
        checked = 0
        for action in np.random.default_rng(3).uniform(-1, 1, (60, 7)):
            scene.step(action)
            c.update(force=True)
            c.set_goal(action[:6])
            expected = np.clip(c.run_controller(), low, high)  # robosuite: orientation_error, opspace_matrices, ...
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            mujoco.mj_fullM(model, full_m, data.qM)
            ours = osc_torques(
                jacp,
                jacr,
                full_m,
                data.qpos,
                data.qvel,
                data.qfrc_bias,
                data.site_xpos,
                data.site_xmat,
                site,
                qpos_index,
                qvel_index,
                np.asarray(c.goal_pos, float),
                np.ascontiguousarray(c.goal_ori, float),
                np.asarray(c.kp, float),
                np.asarray(c.kd, float),
                np.asarray(c.initial_joint, float),
                low,
                high,
            )
            np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-9)
            unclipped, clipped = robosuite_osc_torques(
                jacp,
                jacr,
                full_m,
                data.qpos,
                data.qvel,
                data.qfrc_bias,
                data.site_xpos,
                data.site_xmat,
                site,
                qpos_index,
                qvel_index,
                np.array(c.goal_pos, float),
                np.array(c.goal_ori, float),
                np.asarray(c.kp, float),
                np.asarray(c.kd, float),
                np.asarray(c.initial_joint, float),
                low,
                high,
            )
            assert np.array_equal(unclipped, c.torques) and np.array_equal(clipped, expected)  # exact's: bit for bit
            checked += not np.array_equal(ours, np.zeros(7))
        assert checked == 60
    finally:
        scene.close()
