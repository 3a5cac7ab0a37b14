"""What the controller measures of the robot, and the sole-sensor ZMP.

In simulation the ground-truth state is the measurement (method.md §2): joint angles
and velocities, the world COG and its velocity, the sole poses.  The ZMP is measured
as HOAP measures it: from the four force sensors at each sole's corners, as the
force-weighted mean of the sensor positions (both soles together).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from .robot import RobotSpec

__all__ = ["Measurement", "measure", "sole_forces", "measured_zmp"]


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
    if adr.size == 0:
        return np.full(3, np.nan), np.zeros(2)
    f = data.sensordata[adr]
    total = np.array([f[:n_right].sum(), f[n_right:].sum()])
    s = total[0] + total[1]
    if s <= 1e-9:
        return np.full(3, np.nan), total
    return (f @ data.site_xpos[sites]) / s, total


def measure(spec: RobotSpec, model: mujoco.MjModel, data: mujoco.MjData) -> Measurement:
    """Read a :class:`Measurement` from ``data`` (positions and velocities current,
    e.g. after ``mj_step1``; the sole sensors are those of the last step)."""
    root = spec.root_body_id
    mujoco.mj_subtreeVel(model, data)
    zmp, total = measured_zmp(spec, model, data)
    ix = spec.index_cache
    return Measurement(
        t=float(data.time),
        theta=data.qpos[ix.qpos],  # fancy indexing or slicing + copy: always a copy
        dtheta=data.qvel[ix.dof],
        com=data.subtree_com[root].copy(),
        com_vel=data.subtree_linvel[root].copy(),
        zmp=zmp,
        sole_force=total,
        sole_pos=data.site_xpos[ix.soles],
        sole_rot=data.site_xmat[ix.soles].reshape(2, 3, 3),
        trunk_quat=data.qpos[ix.quat].copy(),
        trunk_angvel=data.qvel[ix.angvel].copy(),
    )
