"""LIBERO's control step without robosuite's Python around it: the same MuJoCo calls, in the same order.

One 20 Hz control step of LIBERO's Panda with its ``OSC_POSE`` controller is 25 physics substeps.
robosuite 1.4 runs each substep as ``mj_forward``, the robot's ``control`` (the OSC controller's
``update``: a second ``mj_forward``, the site Jacobians, the mass matrix; then its torques), the
gripper's command ramp, ``mj_step``, and a visit of every observable. Most of that time is Python:
controller limits rebuilt every substep, name lookups, property chains, and 17 observables
visited 25 times though each samples once per control step.

:class:`ExactStep` makes exactly the MuJoCo calls robosuite makes, in its order, and computes the
controller with robosuite's expressions on inputs of the same memory layout. Each substep's controller
(after robosuite's ``set_goal`` arithmetic on the first substep of a control step) is one compiled call
(:func:`mugil_envs.sim.osc.robosuite_osc_torques`) that runs those expressions and robosuite's own
numba functions (``orientation_error``, ``opspace_matrices``, ``nullspace_torques``), so the numbers
are the same ones (numba's and numpy's ``dot`` round alike here; the identity test would show it if
they did not). Indices and limits are resolved once per compiled model, and the gripper's command ramp
once per control step. Observables are visited only on the substeps where robosuite's timer would make
one sample or wrap, with that timer's float arithmetic, so what the env observes is what robosuite
would have observed. The second ``mj_forward`` of each substep stays: it is
not free of side effects (it rewrites ``qacc_warmstart`` and renormalises free-joint quaternions),
so dropping it would change the trajectory.

The result is bit-identical ``qpos``/``qvel`` to LIBERO's own env for the same init state and
actions (``tests/envs/test_physics.py``, every evaluation task), with two conditions. LIBERO's env
must soft-reset (``hard_reset=False``): its default hard reset rebuilds the model and adds another
``OpenCloseSampler`` on every reset, so later placements take extra random draws (with the same seed
the microwave of LIBERO-10 task 9 lands 3-16 mm elsewhere). And numba's ``np.dot`` in the compiled
kernel must round as numpy's does in robosuite, which holds while both run on the same BLAS build;
``make test`` checks one task per suite before anything else, so a build that breaks it fails early.
Only the configuration LIBERO uses is supported (one single-arm robot, ``OSC_POSE`` with fixed
impedance, no interpolators, delta actions, a one-dof gripper); :func:`supports` says whether a
scene qualifies, and the scene falls back to robosuite's own step otherwise.

What robosuite does per policy step that nothing here reads is skipped: the robot's history buffers
(``recent_qpos``, ``recent_ee_*``, the end-effector acceleration estimate) and the dense reward
(LIBERO's sparse reward is its success check, which this step returns).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from robosuite.utils.control_utils import set_goal_orientation, set_goal_position

from mugil_envs.sim.osc import osc_torques, robosuite_osc_torques

__all__ = ["ExactStep", "LeanStep", "supports"]


def supports(base) -> str | None:
    """``None`` if :class:`ExactStep` reproduces ``base``'s step (a LIBERO problem env), else why not."""
    if len(base.robots) != 1:
        return f"{len(base.robots)} robots"
    robot = base.robots[0]
    c = robot.controller
    kind = type(c).__name__
    if kind != "OperationalSpaceController":
        return f"controller {kind}"
    if c.impedance_mode != "fixed" or not c.use_delta or not c.use_ori or not c.uncoupling:
        return "an OSC configuration other than LIBERO's (fixed impedance, delta pose, uncoupled)"
    if c.interpolator_pos is not None or c.interpolator_ori is not None:
        return "controller interpolators"
    if not robot.has_gripper or robot.gripper.dof != 1 or type(robot.gripper).__name__ != "PandaGripper":
        return "a gripper other than the Panda's"
    if base.viewer is not None:
        return "an on-screen viewer"
    periods = {(o._sampling_timestep, o._current_delay) for o in base._observables.values() if o._enabled}
    if len(periods) != 1 or next(iter(periods))[1] != 0.0:
        return "observables with different sampling rates or delays"
    return None


class ExactStep:
    """robosuite's ``env.step`` for one LIBERO problem env ``base``; :meth:`step` returns the success check."""

    def __init__(self, base):
        self.base = base
        self._model = self.controller = self._observables_of = None

    def _bind(self) -> None:
        """Resolve indices and limits for the current compiled model (a hard reset builds a new one)."""
        base = self.base
        sim = base.sim
        robot = base.robots[0]
        c = robot.controller
        self._model, self._data = sim.model._model, sim.data._data
        self.robot, self.controller, self.gripper = robot, c, robot.gripper
        self._substeps = int(base.control_timestep / base.model_timestep)
        self._site = sim.model.site_name2id(c.eef_name)
        self._qpos_index, self._qvel_index = c.qpos_index, c.qvel_index
        self._arm_actuators = robot._ref_joint_actuator_indexes
        self._torque_low, self._torque_high = robot.torque_limits
        grip = [sim.model.actuator_name2id(a) for a in robot.gripper.actuators]
        ctrl_range = sim.model.actuator_ctrlrange[grip]
        self._grip_actuators = grip
        self._grip_bias = 0.5 * (ctrl_range[:, 1] + ctrl_range[:, 0])
        self._grip_weight = 0.5 * (ctrl_range[:, 1] - ctrl_range[:, 0])
        self._grip_step = np.array([-1.0, 1.0]) * robot.gripper.speed
        self._control_dim = c.control_dim
        nv = self._model.nv
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self._full_m = np.ndarray(shape=(nv, nv), dtype=np.float64, order="C")
        self._observables_of = base._observables
        self._observables = [o for o in base._observables.values() if o._enabled]
        self._observed = [(name, o) for name, o in base._observables.items() if o.is_enabled() and o.is_active()]
        period = self._observables[0] if self._observables else None
        self._period = period._sampling_timestep if period is not None else np.inf
        self._qpos_array = np.asarray(self._qpos_index, dtype=np.int64)
        self._qvel_array = np.asarray(self._qvel_index, dtype=np.int64)
        self._kp, self._kd = np.asarray(c.kp, dtype=np.float64), np.asarray(c.kd, dtype=np.float64)
        self._initial_joint = np.asarray(c.initial_joint, dtype=np.float64)
        d = self._data  # views into the MjData, which lives as long as this binding's model
        self._state_views = (d.qpos, d.qvel, d.qfrc_bias, d.site_xpos, d.site_xmat)
        self._ctrl, self._qm = d.ctrl, d.qM

    def step(self, action: np.ndarray) -> bool:
        """One control step with ``action`` (7,); returns LIBERO's success check after it."""
        base = self.base
        robot = base.robots[0]
        if (
            base.sim.model._model is not self._model
            or robot.controller is not self.controller
            or base._observables is not self._observables_of
        ):
            self._bind()  # a reset rebuilds the controller (and a hard reset the model and observables)
        if base.done:
            raise ValueError("executing action in terminated episode")
        base.timestep += 1
        self._substeps_of(action[: self._control_dim], action[self._control_dim :])
        base.cur_time += base.control_timestep
        base.done = (base.timestep >= base.horizon) and not base.ignore_done
        base._post_process()
        return bool(base._check_success())

    def _substeps_of(self, arm: np.ndarray, grip: np.ndarray) -> None:
        """The control step's physics substeps, robosuite's calls in robosuite's order.

        Each substep is robosuite's ``mj_forward``, the controller's ``update`` (a second ``mj_forward``,
        the site Jacobians, the mass matrix), its torques, the gripper's control and ``mj_step``. On the
        first substep the controller also takes its new goal (``set_goal``) from the pose that update
        read. The torques are one compiled call (:func:`mugil_envs.sim.osc.robosuite_osc_torques`).

        On the first step after a reset robosuite skips that first update (the new controller has
        already read its state, before the init state was loaded), so its goal and torques come from that
        earlier state; that step runs robosuite's own ``set_goal`` and ``run_controller``.
        """
        model, data, dt, c, site = self._model, self._data, self.base.model_timestep, self.controller, self._site
        jacp, jacr, full_m, ctrl, qm = self._jacp, self._jacr, self._full_m, self._ctrl, self._qm
        qpos, qvel, bias, site_xpos, site_xmat = self._state_views
        arm_act, grip_act = self._arm_actuators, self._grip_actuators
        grip_ctrl = self._grip_ramp(grip)
        timer = self._timer()
        for i in range(self._substeps):
            mujoco.mj_forward(model, data)
            if i == 0 and not c.new_update:  # the first step after a reset: the controller's state as it is
                c.set_goal(arm)
                torques = c.run_controller()
                clipped = np.clip(torques, self._torque_low, self._torque_high)
                goal_pos = np.array(c.goal_pos, dtype=np.float64)
                goal_ori = np.array(c.goal_ori, dtype=np.float64)
            else:
                mujoco.mj_forward(model, data)  # the controller's update
                mujoco.mj_jacSite(model, data, jacp, None, site)
                mujoco.mj_jacSite(model, data, None, jacr, site)
                mujoco.mj_fullM(model, full_m, qm)
                if i == 0:  # a policy step: the goal from the pose the update read
                    c.ee_pos, c.ee_ori_mat = np.array(site_xpos[site]), np.array(site_xmat[site].reshape([3, 3]))
                    self._set_goal(c, arm)
                    goal_pos = np.array(c.goal_pos, dtype=np.float64)
                    goal_ori = np.array(c.goal_ori, dtype=np.float64)
                torques, clipped = robosuite_osc_torques(
                    jacp,
                    jacr,
                    full_m,
                    qpos,
                    qvel,
                    bias,
                    site_xpos,
                    site_xmat,
                    site,
                    self._qpos_array,
                    self._qvel_array,
                    goal_pos,
                    goal_ori,
                    self._kp,
                    self._kd,
                    self._initial_joint,
                    self._torque_low,
                    self._torque_high,
                )
            ctrl[grip_act] = grip_ctrl[i]
            ctrl[arm_act] = clipped
            mujoco.mj_step(model, data)
            timer = self._observe(dt, timer)
        self._set_timer(timer)
        c.torques, self.robot.torques = torques, clipped

    def _grip_ramp(self, grip: np.ndarray) -> np.ndarray:
        """The gripper's actuator controls of every substep (``format_action``, then ``grip_action``, per substep).

        The command ramp is monotone within a control step, so clipping the running sum once gives the
        values that clipping after every addition gives (the same float additions, in the same order).
        """
        g = self.gripper
        start = np.broadcast_to(g.current_action, self._grip_step.shape)  # (1,) zeros until the first step
        ramp = np.cumsum(np.vstack([start, np.tile(self._grip_step * np.sign(grip), (self._substeps, 1))]), axis=0)[1:]
        ramp = np.clip(ramp, -1.0, 1.0)
        g.current_action = ramp[-1]
        return self._grip_bias + self._grip_weight * ramp

    @staticmethod
    def _set_goal(c, arm: np.ndarray) -> None:
        """``OperationalSpaceController.set_goal`` (fixed impedance, delta pose) on the state already read."""
        scaled_delta = c.scale_action(arm)
        if any(not math.isclose(elem, 0.0) for elem in scaled_delta[3:]):
            c.goal_ori = set_goal_orientation(scaled_delta[3:], c.ee_ori_mat, orientation_limit=c.orientation_limits)
        c.goal_pos = set_goal_position(scaled_delta[:3], c.ee_pos, position_limit=c.position_limits)

    def observations(self) -> dict[str, np.ndarray]:
        """Robosuite's ``_get_observations`` less the per-modality concatenations.

        The enabled, active observables are resolved once per binding, not per step.
        """
        return {name: o.obs for name, o in self._observed}

    def _observe(self, dt: float, t: float) -> float:
        """``MujocoEnv._update_observables`` for one substep; ``t`` is the observables' timer, returned advanced.

        All enabled observables share one period and no delay (checked by :func:`supports`), so their
        timers are equal and one float stands for all of them, advanced with the float additions robosuite
        makes. They are visited (``update``, their timers set first) only on a substep where they have not
        sampled in this period; the wrap of a period in which they have sampled is ``update``'s own
        arithmetic, done here once (``t %= period``, the sampled flags cleared). :meth:`_timer` /
        :meth:`_set_timer` read and write the timer back once per control step.
        """
        observables = self._observables
        if not observables:
            return t
        first = observables[0]
        advanced = t + dt
        if first._sampled:  # update would neither sample nor warn: only advance, and wrap when due
            if advanced >= self._period:
                for o in observables:
                    o._sampled = False
                return advanced % self._period
            return advanced
        cache = self.base._obs_cache
        for o in observables:
            o._time_since_last_sample = t
            o.update(timestep=dt, obs_cache=cache)
        return first._time_since_last_sample

    def _timer(self) -> float:
        return self._observables[0]._time_since_last_sample if self._observables else 0.0

    def _set_timer(self, t: float) -> None:
        for o in self._observables:
            o._time_since_last_sample = t


class LeanStep(ExactStep):
    """One MuJoCo pipeline per substep (``physics="lean"``): not bit-identical to LIBERO, validated by outcomes.

    ``mj_step1`` (positions, velocities, collisions, the mass matrix, the bias forces), the OSC torques
    computed on exactly that state in one compiled call (:func:`mugil_envs.sim.osc.osc_torques`, the
    same control law as robosuite's controller), then ``mj_step2`` (constraint forces and integration),
    in place of robosuite's ``mj_forward``, ``mj_forward``, ``mj_step``. The physics is the same model
    and integrator, and the first substep after a reset is robosuite's (the controller's goal and torques
    from its state before the init state was loaded, as in exact mode). What remains different is
    floating point: the controller reads the state ``mj_step1`` computed rather than a second
    ``mj_forward``'s (the same positions; accelerations from another solver warm start), so
    trajectories agree to within rounding for a while and then drift apart as contact chains amplify
    it; lean is validated by outcomes (``docs/environments.md``).
    """

    def _substeps_of(self, arm: np.ndarray, grip: np.ndarray) -> None:
        model, data, dt, c, site = self._model, self._data, self.base.model_timestep, self.controller, self._site
        jacp, jacr, full_m, ctrl, qm = self._jacp, self._jacr, self._full_m, self._ctrl, self._qm
        qpos, qvel, bias, site_xpos, site_xmat = self._state_views
        arm_act, grip_act = self._arm_actuators, self._grip_actuators
        grip_ctrl = self._grip_ramp(grip)
        timer = self._timer()
        for i in range(self._substeps):
            mujoco.mj_step1(model, data)
            if i == 0 and not c.new_update:  # the first step after a reset: robosuite's, on the controller's state
                c.set_goal(arm)
                torques = np.clip(c.run_controller(), self._torque_low, self._torque_high)
                goal_pos = np.asarray(c.goal_pos, dtype=np.float64)
                goal_ori = np.ascontiguousarray(c.goal_ori, dtype=np.float64)
                ctrl[grip_act] = grip_ctrl[i]
                ctrl[arm_act] = torques
                mujoco.mj_step2(model, data)
                timer = self._observe(dt, timer)
                continue
            if i == 0:  # the goal from the pose this control step starts in
                c.ee_pos, c.ee_ori_mat = site_xpos[site].copy(), site_xmat[site].reshape(3, 3).copy()
                self._set_goal(c, arm)
                goal_pos = np.asarray(c.goal_pos, dtype=np.float64)
                goal_ori = np.ascontiguousarray(c.goal_ori, dtype=np.float64)
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            mujoco.mj_fullM(model, full_m, qm)
            torques = osc_torques(
                jacp,
                jacr,
                full_m,
                qpos,
                qvel,
                bias,
                site_xpos,
                site_xmat,
                site,
                self._qpos_array,
                self._qvel_array,
                goal_pos,
                goal_ori,
                self._kp,
                self._kd,
                self._initial_joint,
                self._torque_low,
                self._torque_high,
            )
            ctrl[grip_act] = grip_ctrl[i]
            ctrl[arm_act] = torques
            mujoco.mj_step2(model, data)
            timer = self._observe(dt, timer)
        self._set_timer(timer)
        self.robot.torques = c.torques = torques
