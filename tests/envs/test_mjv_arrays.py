"""The mujoco#1808 guard: writes into the visualisation structs' small arrays land, ours and robosuite's."""

import mujoco
import numpy as np
import pytest

from mugil_envs.sim.mjv_arrays import check, has_stride_bug, writable

_TWO_GROUPS = """<mujoco><worldbody>
  <geom type="box" size=".1 .1 .1" group="0"/><geom type="sphere" size=".1" pos="1 0 0" group="1"/>
  <geom type="sphere" size=".1" pos="2 0 0" group="1"/><camera name="c" pos="1 -4 0" xyaxes="1 0 0 0 0 1"/>
</worldbody></mujoco>"""


def _drawn(option: mujoco.MjvOption) -> int:
    """Geoms that mjv_updateScene puts in the scene under ``option`` (what the C side reads)."""
    model = mujoco.MjModel.from_xml_string(_TWO_GROUPS)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene, camera = mujoco.MjvScene(model, maxgeom=100), mujoco.MjvCamera()
    mujoco.mjv_updateScene(model, data, option, mujoco.MjvPerturb(), camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
    return scene.ngeom


def test_a_write_through_writable_is_what_mujoco_reads():
    hidden = mujoco.MjvOption()
    writable(hidden.geomgroup)[0] = 0  # robosuite's intent: collision geoms (group 0) hidden, visuals drawn
    writable(hidden.geomgroup)[1] = 1
    assert writable(hidden.geomgroup)[:3].tolist() == [0, 1, 1]
    assert _drawn(hidden) == 2 and _drawn(mujoco.MjvOption()) == 3
    check()  # the import-time check passes here


def test_the_bug_is_what_the_guard_is_for():
    """Under this stack's numpy 2, a plain write to geomgroup[1] lands in element 0 (why the guard exists)."""
    if not has_stride_bug():
        pytest.skip("this mujoco/numpy pair has no stride-0 views")
    option = mujoco.MjvOption()
    option.geomgroup[0] = 0
    option.geomgroup[1] = 1  # lands in element 0: group 0 drawn again
    assert writable(option.geomgroup)[0] == 1 and _drawn(option) == 3
    assert writable(np.arange(3)).strides == np.arange(3).strides  # ordinary arrays pass through


@pytest.mark.sim
def test_libero_own_env_in_our_process_draws_the_white_panda():
    """LIBERO's OffScreenRenderEnv, built here, draws what our ``full`` renderer draws, pixel for pixel."""
    from benchmarks.perf.libero_frames import compare_task
    from mugil_envs.tasks.suites import get_task

    db = compare_task(get_task("LIBERO-Object", 0), init_state=0, size=64)
    assert db["full/agentview"] == db["full/eye_in_hand"] == float("inf")  # identical frames, both cameras
    assert db["fast/agentview"] > 30  # decimated meshes: close, not equal
    assert db["unguarded/agentview"] < 25  # robosuite's collision geoms over the robot: what the guard removes
