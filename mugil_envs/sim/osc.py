"""Operational-space control of the Panda arm in one compiled call, for ``physics="lean"``.

robosuite's ``OperationalSpaceController.run_controller`` (fixed impedance, delta pose, no
interpolators) spends most of a substep in Python: a dozen small numpy calls, three numba calls, and
attribute traffic on the controller. :func:`osc_torques` computes the same control law (the same
operations, in double precision) in one numba-compiled function on arrays the caller keeps:
the wrench from the pose and velocity errors, decoupled through the position and orientation
operational-space inertias, the bias forces, and the nullspace posture torques toward the initial
joints, clipped to the torque limits. Its rounding is not robosuite's (the end-effector velocity is
``J q̇`` over the arm's joints only, and the products are grouped differently), which is why lean
mode does not claim bit-identity with LIBERO; ``tests/envs/test_physics.py`` checks it against
robosuite's functions to 1e-9.
"""

from __future__ import annotations

import numba
import numpy as np
from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error

__all__ = ["osc_torques", "robosuite_osc_torques", "spd_inverse"]

_NULLSPACE_KP = 10.0
"""robosuite's ``nullspace_torques`` default gain (critically damped)."""


@numba.njit(cache=True)
def _orientation_error(desired: np.ndarray, current: np.ndarray) -> np.ndarray:
    """The orientation error of robosuite's ``orientation_error``: half the sum of the columns' cross products."""
    error = np.zeros(3)
    for k in range(3):
        error += np.cross(current[:, k], desired[:, k])
    return 0.5 * error


@numba.njit(cache=True)
def spd_inverse(a: np.ndarray) -> np.ndarray:
    """The inverse of a symmetric positive-definite matrix by Cholesky; ``np.linalg.pinv`` if it is near singular.

    robosuite inverts with ``pinv`` throughout. For the well-conditioned matrices of a Panda away from a
    singular pose the two agree to rounding, and a pivot below 1e-12 of the largest diagonal entry hands
    the matrix to ``pinv``, so near a singular pose the result is robosuite's.
    """
    n = a.shape[0]
    low = np.zeros((n, n))
    scale = 0.0
    for j in range(n):
        scale = max(scale, abs(a[j, j]))
    for j in range(n):
        pivot = a[j, j]
        for k in range(j):
            pivot -= low[j, k] * low[j, k]
        if not pivot > 1e-12 * scale:
            return np.ascontiguousarray(np.linalg.pinv(a))
        low[j, j] = np.sqrt(pivot)
        for i in range(j + 1, n):
            v = a[i, j]
            for k in range(j):
                v -= low[i, k] * low[j, k]
            low[i, j] = v / low[j, j]
    inv_low = np.zeros((n, n))  # L^-1, lower triangular
    for j in range(n):
        inv_low[j, j] = 1.0 / low[j, j]
        for i in range(j + 1, n):
            v = 0.0
            for k in range(j, i):
                v -= low[i, k] * inv_low[k, j]
            inv_low[i, j] = v / low[i, i]
    out = np.empty((n, n))  # A^-1 = L^-T L^-1
    for i in range(n):
        for j in range(i, n):
            v = 0.0
            for k in range(j, n):
                v += inv_low[k, i] * inv_low[k, j]
            out[i, j] = out[j, i] = v
    return out


@numba.njit(cache=True)
def osc_torques(
    jacp: np.ndarray,
    jacr: np.ndarray,
    full_mass: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    qfrc_bias: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    site: int,
    qpos_index: np.ndarray,
    qvel_index: np.ndarray,
    goal_pos: np.ndarray,
    goal_ori: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    initial_joint: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """The arm's joint torques.

    Args:
        jacp: (3, nv) the end-effector site's translational Jacobian.
        jacr: (3, nv) its rotational Jacobian.
        full_mass: (nv, nv) the joint-space inertia matrix (``mj_fullM``).
        qpos: the model's joint positions.
        qvel: its joint velocities.
        qfrc_bias: its bias forces (Coriolis, centrifugal, gravity).
        site_xpos: (nsite, 3) the sites' positions.
        site_xmat: (nsite, 9) the sites' rotation matrices.
        site: the end-effector site's index.
        qpos_index: (n,) int64, the arm's entries of ``qpos``.
        qvel_index: (n,) int64, the arm's entries of ``qvel``.
        goal_pos: (3,) the controller's goal position.
        goal_ori: (3, 3) its goal rotation matrix.
        kp: (6,) stiffness, position then orientation.
        kd: (6,) damping, position then orientation.
        initial_joint: (n,) the posture the nullspace torques pull toward.
        low: (n,) lower torque limits.
        high: (n,) upper torque limits.
    """
    n = qvel_index.shape[0]
    ee_pos, ee_ori = site_xpos[site], site_xmat[site].reshape((3, 3))
    jac = np.empty((6, n))
    mass = np.empty((n, n))
    joint_pos, joint_vel, bias = np.empty(n), np.empty(n), np.empty(n)
    for j in range(n):
        v = qvel_index[j]
        jac[:3, j] = jacp[:, v]
        jac[3:, j] = jacr[:, v]
        joint_pos[j], joint_vel[j], bias[j] = qpos[qpos_index[j]], qvel[v], qfrc_bias[v]
        for k in range(n):
            mass[j, k] = full_mass[v, qvel_index[k]]
    mass_inv = spd_inverse(mass)
    jac_t = np.ascontiguousarray(jac.T)
    jm = jac @ mass_inv
    lambda_full = spd_inverse(jm @ jac_t)
    lambda_pos = spd_inverse(np.ascontiguousarray(jm[:3]) @ np.ascontiguousarray(jac_t[:, :3]))
    lambda_ori = spd_inverse(np.ascontiguousarray(jm[3:]) @ np.ascontiguousarray(jac_t[:, 3:]))
    ee_vel = jac @ joint_vel
    force = (goal_pos - ee_pos) * kp[:3] - ee_vel[:3] * kd[:3]
    torque = _orientation_error(goal_ori, ee_ori) * kp[3:] - ee_vel[3:] * kd[3:]
    wrench = np.concatenate((lambda_pos @ force, lambda_ori @ torque))
    torques = jac_t @ wrench + bias
    nullspace = np.eye(n) - (mass_inv @ jac_t @ lambda_full) @ jac
    posture = mass @ (_NULLSPACE_KP * (initial_joint - joint_pos) - 2.0 * np.sqrt(_NULLSPACE_KP) * joint_vel)
    torques += np.ascontiguousarray(nullspace.T) @ posture
    return np.minimum(np.maximum(torques, low), high)


@numba.njit(cache=True)
def robosuite_osc_torques(
    jacp,
    jacr,
    full_mass,
    qpos,
    qvel,
    qfrc_bias,
    site_xpos,
    site_xmat,
    site,
    qpos_index,
    qvel_index,
    goal_pos,
    goal_ori,
    kp,
    kd,
    initial_joint,
    low,
    high,
):
    """The torques of robosuite's ``Controller.update`` and ``run_controller``, with robosuite's rounding.

    The same expressions in the same order as robosuite 1.4's OSC (fixed impedance, delta pose), on
    arrays of the same memory layout: robosuite's Jacobian blocks and mass matrix are Fortran-ordered
    copies, and its numba functions (``orientation_error``, ``opspace_matrices``, ``nullspace_torques``,
    called here) round differently on differently laid out inputs. Arguments as :func:`osc_torques`'s;
    returns the torques and the torques clipped to ``[low, high]`` (robosuite's ``controller.torques``
    and ``robot.torques``).
    """
    n = qvel_index.shape[0]
    ee_pos = site_xpos[site].copy()
    ee_ori_mat = site_xmat[site].copy().reshape((3, 3))
    ee_pos_vel = np.dot(jacp, qvel)
    ee_ori_vel = np.dot(jacr, qvel)
    joint_pos, joint_vel, bias = np.empty(n), np.empty(n), np.empty(n)
    j_pos, j_ori, j_full, mass = np.empty((n, 3)).T, np.empty((n, 3)).T, np.empty((n, 6)).T, np.empty((n, n)).T
    for j in range(n):
        v = qvel_index[j]
        joint_pos[j], joint_vel[j], bias[j] = qpos[qpos_index[j]], qvel[v], qfrc_bias[v]
        for r in range(3):
            j_pos[r, j] = j_full[r, j] = jacp[r, v]
            j_ori[r, j] = j_full[3 + r, j] = jacr[r, v]
        for k in range(n):
            mass[k, j] = full_mass[qvel_index[k], v]
    ori_error = orientation_error(goal_ori, ee_ori_mat)
    desired_force = (goal_pos - ee_pos) * kp[0:3] + (-ee_pos_vel) * kd[0:3]
    desired_torque = ori_error * kp[3:6] + (-ee_ori_vel) * kd[3:6]
    _, lambda_pos, lambda_ori, nullspace_matrix = opspace_matrices(mass, j_full, j_pos, j_ori)
    wrench = np.concatenate((np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque)))
    torques = np.dot(j_full.T, wrench) + bias
    torques += nullspace_torques(mass, nullspace_matrix, initial_joint, joint_pos, joint_vel)
    return torques, np.minimum(np.maximum(torques, low), high)
