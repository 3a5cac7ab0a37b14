"""What the controller measures of the robot, and the sole-sensor ZMP.

In simulation the ground-truth state is the measurement (method.md §2): joint angles
and velocities, the world COG and its velocity, the sole poses.  The ZMP is measured
as HOAP measures it: from the four force sensors at each sole's corners, as the
force-weighted mean of the sensor positions (both soles together).
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import mujoco
import numpy as np

from ._jit import njit
from .robot_spec import RobotSpec

__all__ = ["Measurement", "measure", "state_views", "sole_forces", "measured_zmp"]


class Measurement(NamedTuple):
    """The robot's state as the controller sees it (world frame, z up)."""

    t: float
    theta: np.ndarray
    """Joint angles (n,), ``spec.joint_names`` order."""
    dtheta: np.ndarray
    """Joint velocities (n,)."""
    com: np.ndarray
    """COG (3,)."""
    com_vel: np.ndarray
    """COG velocity (3,)."""
    zmp: np.ndarray
    """ZMP from the sole sensors (3,); NaN when no sole touches."""
    sole_force: np.ndarray
    """Total normal force on each sole (2,), (right, left)."""
    sole_pos: np.ndarray
    """Sole-site positions (2, 3)."""
    sole_rot: np.ndarray
    """Sole-site rotation matrices (2, 3, 3)."""
    trunk_quat: np.ndarray
    """Trunk orientation (w, x, y, z)."""
    trunk_angvel: np.ndarray
    """Trunk angular velocity, trunk frame (3,)."""


def sole_forces(spec: RobotSpec, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """The corner force-sensor readings (N) of the (right, left) soles."""
    return tuple(data.sensordata[adr].copy() for adr in spec.fsr_adr)


def measured_zmp(spec: RobotSpec, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """ZMP from the sole sensors and the total force per sole.

    Each sensor's force acts at its site (a box sole on a plane touches at its
    corners, where the sensors are), so the ZMP is ``Σ fᵢ pᵢ / Σ fᵢ``; its z is the
    mean height of the loaded sensors.  NaN when no sensor is loaded."""
    adr, sites, n_right = spec.fsr_all
    zmp, total = np.empty(3), np.empty(2)
    _zmp_into(data.sensordata, data.site_xpos, adr, sites, n_right, zmp, total)
    return zmp, total


@njit
def _zmp_into(sensordata, site_xpos, adr, sites, n_right, zmp, total):
    total[0] = total[1] = 0.0
    zmp[0] = zmp[1] = zmp[2] = 0.0
    for i in range(adr.size):
        f = sensordata[adr[i]]
        total[0 if i < n_right else 1] += f
        for j in range(3):
            zmp[j] += f * site_xpos[sites[i], j]
    s = total[0] + total[1]
    for j in range(3):
        zmp[j] = zmp[j] / s if s > 1e-9 else np.nan


# Layout of the one buffer a measurement's arrays are views of (n joints).
def _layout(n: int) -> dict[str, slice]:
    sizes = dict(theta=n, dtheta=n, com=3, com_vel=3, zmp=3, sole_force=2, sole_pos=6, sole_rot=18,
                 trunk_quat=4, trunk_angvel=3)
    out, a = {}, 0
    for k, m in sizes.items():
        out[k] = slice(a, a + m)
        a += m
    return out


@njit
def _measure_into(buf, qpos, qvel, subtree_com, subtree_linvel, sensordata, site_xpos, site_xmat,
                  qpos_adr, dof_adr, root, fsr_adr, fsr_sites, n_right, soles, quat_adr, angvel_adr):
    n = qpos_adr.size
    for j in range(n):
        buf[j] = qpos[qpos_adr[j]]
        buf[n + j] = qvel[dof_adr[j]]
    a = 2 * n
    for j in range(3):
        buf[a + j] = subtree_com[root, j]
        buf[a + 3 + j] = subtree_linvel[root, j]
    _zmp_into(sensordata, site_xpos, fsr_adr, fsr_sites, n_right, buf[a + 6: a + 9], buf[a + 9: a + 11])
    a += 11
    for k in range(2):
        for j in range(3):
            buf[a + 3 * k + j] = site_xpos[soles[k], j]
        for j in range(9):
            buf[a + 6 + 9 * k + j] = site_xmat[soles[k], j]
    a += 24
    for j in range(4):
        buf[a + j] = qpos[quat_adr + j]
    for j in range(3):
        buf[a + 4 + j] = qvel[angvel_adr + j]


def state_views(data: mujoco.MjData) -> tuple:
    """The arrays of ``data`` that :func:`measure` reads (views; pass them back as
    ``views=`` to save re-making them every tick)."""
    return (data.qpos, data.qvel, data.subtree_com, data.subtree_linvel, data.sensordata, data.site_xpos,
            data.site_xmat)


def measure(spec: RobotSpec, model: mujoco.MjModel, data: mujoco.MjData, *, views: tuple | None = None) -> Measurement:
    """Read a :class:`Measurement` from ``data`` (positions and velocities current,
    e.g. after ``mj_step1``; the sole sensors are those of the last step).  Its arrays
    are views of one new buffer: nothing is shared with ``data`` or an earlier
    measurement.  ``views``: :func:`state_views` of ``data``, if the caller keeps them."""
    mujoco.mj_subtreeVel(model, data)
    ix = measure_index(spec)
    lay = ix.layout
    buf = np.empty(ix.size)
    _measure_into(buf, *(views or state_views(data)), *ix.args)
    return Measurement(
        t=float(data.time),
        theta=buf[lay["theta"]],
        dtheta=buf[lay["dtheta"]],
        com=buf[lay["com"]],
        com_vel=buf[lay["com_vel"]],
        zmp=buf[lay["zmp"]],
        sole_force=buf[lay["sole_force"]],
        sole_pos=buf[lay["sole_pos"]].reshape(2, 3),
        sole_rot=buf[lay["sole_rot"]].reshape(2, 3, 3),
        trunk_quat=buf[lay["trunk_quat"]],
        trunk_angvel=buf[lay["trunk_angvel"]],
    )


class MeasureIndex(NamedTuple):
    """What :func:`measure` needs of a robot, precomputed once per spec (:func:`measure_index`)."""

    args: tuple
    layout: dict
    size: int


_INDEX: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def measure_index(spec: RobotSpec) -> MeasureIndex:
    """The :class:`MeasureIndex` of ``spec``, made on first use and kept while the spec lives."""
    ix = _INDEX.get(spec)
    if ix is None:
        ix = _INDEX[spec] = _measure_index(spec)
    return ix


def _measure_index(spec: RobotSpec) -> MeasureIndex:
    qa, da = spec.free_qpos_adr, spec.free_dof_adr
    adr, sites, n_right = spec.fsr_all
    i64 = np.int64
    args = (np.asarray(spec.qpos_adr, dtype=i64), np.asarray(spec.dof_adr, dtype=i64), int(spec.root_body_id),
            np.asarray(adr, dtype=i64), np.asarray(sites, dtype=i64), int(n_right),
            np.asarray(spec.sole_site_ids, dtype=i64), qa + 3, da + 3)
    lay = _layout(spec.n_joints)
    return MeasureIndex(args, lay, lay["trunk_angvel"].stop)


# ---------------------------------------------------------------- kernels of balance_env.sensing's estimate
@njit
def _set_state(qpos, qvel, qpos_rest, base_pos, quat, theta, base_linvel, angvel, dtheta, qpos_adr, dof_adr, qa, da):
    """The nominal model's state from a measurement (:mod:`balance_env.sensing`'s
    estimate): ``qpos`` = the rest values, then the base position, trunk orientation and
    joint angles; ``qvel`` = 0, then the base linear velocity, trunk angular velocity and
    joint velocities."""
    for i in range(qpos.size):
        qpos[i] = qpos_rest[i]
    for j in range(3):
        qpos[qa + j] = base_pos[j]
    for j in range(4):
        qpos[qa + 3 + j] = quat[j]
    for j in range(qpos_adr.size):
        qpos[qpos_adr[j]] = theta[j]
    for i in range(qvel.size):
        qvel[i] = 0.0
    for j in range(3):
        qvel[da + j] = base_linvel[j]
        qvel[da + 3 + j] = angvel[j]
    for j in range(dof_adr.size):
        qvel[dof_adr[j]] = dtheta[j]


@njit
def _estimate_into(buf, subtree_com, subtree_linvel, sensordata, site_xpos, site_xmat, root, fsr_adr, fsr_sites,
                   n_right, soles):
    """``buf`` (35,) = COG (3), COG velocity (3), ZMP (3), force per sole (2), sole
    positions (2 x 3), sole rotations (2 x 9), from the nominal data after its kinematics."""
    for j in range(3):
        buf[j] = subtree_com[root, j]
        buf[3 + j] = subtree_linvel[root, j]
    _zmp_into(sensordata, site_xpos, fsr_adr, fsr_sites, n_right, buf[6:9], buf[9:11])
    for k in range(2):
        for j in range(3):
            buf[11 + 3 * k + j] = site_xpos[soles[k], j]
        for j in range(9):
            buf[17 + 9 * k + j] = site_xmat[soles[k], j]


@njit
def _copy_into(dst, src):
    for i in range(src.size):
        dst[i] = src[i]
