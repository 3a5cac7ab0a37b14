"""Kinematics the balancer needs: the COG Jacobian relative to a support foot (the
paper's eq. 27) and the Jacobian of the other foot's pose relative to it.

Every function here takes a MuJoCo model and data whose kinematics are current
(:func:`forward_kinematics`) and returns world-frame quantities.  Jacobians come in
two forms:

* ``*_full``: all ``nv`` columns of the floating-base model.  Because the support foot
  is the reference, the six free-joint columns cancel (a rigid motion of the whole
  robot moves the COG and the foot together);
* the plain form: the joint columns only, in the robot's joint order
  (``RobotSpec.dof_adr``), which is what phase 2 solves with.

With ``F`` the support sole (frame origin ``p_F``, angular Jacobian ``J_Fω``):

    J_G = J_com − J_F + [x_G − p_F]× J_Fω        (method.md §3)

and for the other sole ``O``:

    J_rel = [ J_O − J_F + [p_O − p_F]× J_Fω ;  J_Oω − J_Fω ]

(linear rows: velocity of ``p_O − p_F`` when ``F`` is held still; angular rows: the
relative angular velocity, world frame).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ._jit import njit
from .errors import BalanceEnvValueError
from .robot_spec import RobotSpec

__all__ = [
    "KinematicsWorkspace",
    "forward_kinematics",
    "skew",
    "cog_jacobian_full",
    "cog_jacobian",
    "relative_foot_jacobian_full",
    "relative_foot_jacobian",
    "com_position",
    "sole_pose",
    "rotation_error",
]


def forward_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Positions, orientations and subtree COMs from ``data.qpos``.

    ``mj_comPos`` is needed as well as ``mj_kinematics``: without it
    ``mj_jacSubtreeCom`` uses stale subtree COMs."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]×``: ``skew(v) @ w == np.cross(v, w)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class KinematicsWorkspace:
    """Preallocated Jacobian buffers for one model (reuse them on the 1 kHz path)."""

    def __init__(self, model: mujoco.MjModel):
        nv = model.nv
        self.jac_com = np.zeros((3, nv))
        self.jacp_f = np.zeros((3, nv))
        self.jacr_f = np.zeros((3, nv))
        self.jacp_o = np.zeros((3, nv))
        self.jacr_o = np.zeros((3, nv))


def _side(support: str) -> int:
    if support == "right":
        return 0
    if support == "left":
        return 1
    raise BalanceEnvValueError(f"support foot must be 'right' or 'left', got {support!r}")


def com_position(spec: RobotSpec, data: mujoco.MjData) -> np.ndarray:
    """World COG of the whole robot (a copy)."""
    return data.subtree_com[spec.root_body_id].copy()


def sole_pose(spec: RobotSpec, data: mujoco.MjData, side: str) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation matrix (3, 3) of a sole site (copies)."""
    sid = spec.sole_site_ids[_side(side)]
    return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy()


def cog_jacobian_full(
    spec: RobotSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    support: str,
    ws: KinematicsWorkspace | None = None,
) -> np.ndarray:
    """COG Jacobian relative to the support sole, all ``nv`` columns, world frame."""
    ws = ws or KinematicsWorkspace(model)
    sid = spec.sole_site_ids[_side(support)]
    mujoco.mj_jacSubtreeCom(model, data, ws.jac_com, spec.root_body_id)
    mujoco.mj_jacSite(model, data, ws.jacp_f, ws.jacr_f, sid)
    r = data.subtree_com[spec.root_body_id] - data.site_xpos[sid]
    return ws.jac_com - ws.jacp_f + skew(r) @ ws.jacr_f


def cog_jacobian(
    spec: RobotSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    support: str,
    ws: KinematicsWorkspace | None = None,
) -> np.ndarray:
    """COG Jacobian relative to the support sole: (3, n_joints), joint columns only,
    in ``spec.joint_names`` order, world frame (eq. 27)."""
    return cog_jacobian_full(spec, model, data, support, ws)[:, spec.dof_adr]


def relative_foot_jacobian_full(
    spec: RobotSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    support: str,
    ws: KinematicsWorkspace | None = None,
) -> np.ndarray:
    """Jacobian (6, nv) of the other sole's pose relative to the support sole
    (linear rows first), world frame."""
    ws = ws or KinematicsWorkspace(model)
    k = _side(support)
    sf, so = spec.sole_site_ids[k], spec.sole_site_ids[1 - k]
    mujoco.mj_jacSite(model, data, ws.jacp_f, ws.jacr_f, sf)
    mujoco.mj_jacSite(model, data, ws.jacp_o, ws.jacr_o, so)
    r = data.site_xpos[so] - data.site_xpos[sf]
    out = np.empty((6, model.nv))
    out[:3] = ws.jacp_o - ws.jacp_f + skew(r) @ ws.jacr_f
    out[3:] = ws.jacr_o - ws.jacr_f
    return out


def relative_foot_jacobian(
    spec: RobotSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    support: str,
    ws: KinematicsWorkspace | None = None,
) -> np.ndarray:
    """Joint columns (6, n_joints) of :func:`relative_foot_jacobian_full`."""
    return relative_foot_jacobian_full(spec, model, data, support, ws)[:, spec.dof_adr]


def rotation_error(R_des: np.ndarray, R_cur: np.ndarray) -> np.ndarray:
    """World-frame rotation vector ``w`` with ``exp([w]×) R_cur = R_des`` (a new array):
    the logarithm of ``R_des R_curᵀ``, through its unit quaternion (Shepperd's
    branch choice, the shorter of the two rotations), angle in ``[0, π]``.  Either
    matrix may be given as 9 numbers, row-major."""
    a = np.asarray(R_des, dtype=float)
    b = np.asarray(R_cur, dtype=float)
    if a.size != 9 or b.size != 9:
        raise BalanceEnvValueError(f"rotation matrices must be 3×3 (or 9 numbers), got shapes {a.shape} and {b.shape}")
    return rotation_error_kernel(a.reshape(3, 3), b.reshape(3, 3))


@njit
def rotation_error_kernel(R_des: np.ndarray, R_cur: np.ndarray) -> np.ndarray:
    """:func:`rotation_error` for 3×3 float arrays, unchecked (for compiled callers)."""
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = R_des[i, 0] * R_cur[j, 0] + R_des[i, 1] * R_cur[j, 1] + R_des[i, 2] * R_cur[j, 2]
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    sn = np.sqrt(x * x + y * y + z * z)
    f = 2.0 * np.arctan2(sn, w) / sn if sn > 0.0 else 2.0
    out = np.empty(3)
    out[0], out[1], out[2] = f * x, f * y, f * z
    return out
