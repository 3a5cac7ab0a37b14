"""The whole-body IK shared by the standing posture and the walking pattern.

A floating-base Gauss–Newton IK on the tasks a standing or walking humanoid is given:
both sole poses, the COG (its ground projection, or all three coordinates), the trunk
orientation and optionally the trunk height.  The 18 task rows are stacked in that
order; each iteration solves the linearised task with the weighted, equality-constrained
least squares of phase 2 (:func:`balance_env.wls.constrained_wls`): the task rows are
the constraint, and the joints are pulled towards a reference posture
(``regularisation ·`` (reference − θ)) in its null space.  The floating base moves
freely (inverse weight 10⁶).

:func:`balance_env.posture.standing_posture` moves every degree of freedom and clamps
the joints inside their limits after each step; the walking IK
(:func:`balance_env.walking.plan_walk`) moves the base and the leg joints only.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from .errors import BalanceEnvValueError
from .kinematics import forward_kinematics, rotation_error
from .robot_spec import RobotSpec
from .wls import constrained_wls

__all__ = ["IKTargets", "IKResult", "WholeBodyIK"]

#: Inverse weight of the floating base's six velocities: it moves freely.
BASE_WEIGHT_INV = 1e6


class IKTargets(NamedTuple):
    """What the IK is asked for (world frame)."""

    sole_pos: np.ndarray
    """(right, left) sole-site positions (2, 3)."""
    sole_rot: np.ndarray
    """(right, left) sole-site rotations (2, 3, 3)."""
    com: np.ndarray
    """The COG: (x, y) or (x, y, z), as many as the IK's ``com_axes``."""
    trunk_rot: np.ndarray
    """Trunk rotation (3, 3)."""
    trunk_z: float = 0.0
    """Trunk origin height (m); used only by an IK made with ``trunk_height=True``."""


class IKResult(NamedTuple):
    qpos: np.ndarray
    """The refined full configuration (the array passed in, modified in place)."""
    error: float
    """Largest remaining task error (m or rad) at ``qpos``."""
    iterations: int
    """Task evaluations made (the last one is the converged one, if it converged)."""


class WholeBodyIK:
    """Gauss–Newton IK of ``spec`` on ``model`` (see the module docstring).

    Args:
        spec: the robot.
        model: the model it works on (its own ``MjData`` is made here).
        joints: indices (``spec.joint_names`` order) of the joints that move with the
            floating base; ``None``: every degree of freedom of the model moves.
        com_axes: 2 (the COG's ground projection) or 3 task rows for the COG.
        trunk_height: add the trunk origin's height as the last task row.
        reference: the joint angles the solve is pulled towards (one per moving joint;
            ``None``: the standing angles).
        regularisation: the pull's gain per iteration.
        clip: ``(lower, upper)`` (n,) that all joint angles are clamped to after each step.
    """

    def __init__(self, spec: RobotSpec, model: mujoco.MjModel, *, joints: np.ndarray | None = None,
                 com_axes: int = 3, trunk_height: bool = False, reference: np.ndarray | None = None,
                 regularisation: float = 0.1, clip: tuple[np.ndarray, np.ndarray] | None = None):
        if com_axes not in (2, 3):
            raise BalanceEnvValueError(f"com_axes must be 2 or 3, got {com_axes!r}")
        self.spec, self.model = spec, model
        self.data = mujoco.MjData(model)
        nv = model.nv
        fd = spec.free_dof_adr
        self.all_dofs = joints is None
        if self.all_dofs:
            self.joints = np.arange(spec.n_joints)
            self.cols = np.arange(nv)
            self.ref_cols = np.asarray(spec.dof_adr)
            self.w_inv = np.ones(nv)
            self.w_inv[fd: fd + 6] = BASE_WEIGHT_INV
        else:
            self.joints = np.asarray(joints, dtype=int)
            self.cols = np.concatenate([np.arange(fd, fd + 6), spec.dof_adr[self.joints]])
            self.ref_cols = np.arange(6, 6 + len(self.joints))
            self.w_inv = np.concatenate([np.full(6, BASE_WEIGHT_INV), np.ones(len(self.joints))])
        self.qadr = spec.qpos_adr[self.joints]
        self.reference = (spec.stand_joint_angles[self.joints] if reference is None
                          else np.asarray(reference, dtype=float))
        self.reg, self.clip = regularisation, clip
        self.com_axes, self.trunk_height = com_axes, trunk_height
        rows = 12 + com_axes + 3 + int(trunk_height)
        self.jp, self.jr, self.jc = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros((3, nv))
        self.A = np.zeros((rows, nv))
        self.e = np.zeros(rows)

    def task(self, q: np.ndarray, targets: IKTargets) -> float:
        """Fill the task Jacobian :attr:`A` and error :attr:`e` at ``q`` (the kinematics of
        :attr:`data` are then those of ``q``); return the largest error."""
        spec, model, data, A, e, jp, jr = self.spec, self.model, self.data, self.A, self.e, self.jp, self.jr
        data.qpos[:] = q
        forward_kinematics(model, data)
        r = 0
        for k, sid in enumerate(spec.sole_site_ids):
            mujoco.mj_jacSite(model, data, jp, jr, sid)
            A[r: r + 3], A[r + 3: r + 6] = jp, jr
            e[r: r + 3] = targets.sole_pos[k] - data.site_xpos[sid]
            e[r + 3: r + 6] = rotation_error(targets.sole_rot[k], data.site_xmat[sid].reshape(3, 3))
            r += 6
        c = self.com_axes
        mujoco.mj_jacSubtreeCom(model, data, self.jc, spec.root_body_id)
        A[r: r + c] = self.jc[:c]
        e[r: r + c] = targets.com - data.subtree_com[spec.root_body_id][:c]
        r += c
        mujoco.mj_jacBody(model, data, jp, jr, spec.trunk_body_id)
        A[r: r + 3] = jr
        e[r: r + 3] = rotation_error(targets.trunk_rot, data.xmat[spec.trunk_body_id].reshape(3, 3))
        if self.trunk_height:
            A[r + 3] = jp[2]
            e[r + 3] = targets.trunk_z - data.xpos[spec.trunk_body_id][2]
        return float(np.max(np.abs(e)))

    def step(self, q: np.ndarray) -> None:
        """One Gauss–Newton step from the task last filled by :meth:`task` (``q`` in place)."""
        ref = np.zeros(len(self.cols))
        ref[self.ref_cols] = self.reg * (self.reference - q[self.qadr])
        if self.all_dofs:
            dq = constrained_wls(ref, self.w_inv, self.A, self.e).x
        else:
            dq = np.zeros(self.model.nv)
            dq[self.cols] = constrained_wls(ref, self.w_inv, self.A[:, self.cols], self.e).x
        mujoco.mj_integratePos(self.model, q, dq, 1.0)
        if self.clip is not None:
            q[self.spec.qpos_adr] = np.clip(q[self.spec.qpos_adr], self.clip[0], self.clip[1])

    def solve(self, q: np.ndarray, targets: IKTargets, *, tol: float, max_iter: int) -> IKResult:
        """Refine ``q`` (full qpos, modified in place) until the largest task error is
        below ``tol`` or ``max_iter`` steps were taken."""
        for it in range(1, max_iter + 1):
            err = self.task(q, targets)
            if err < tol:
                return IKResult(q, err, it)
            self.step(q)
        return IKResult(q, self.task(q, targets), max_iter)
