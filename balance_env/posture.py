"""Standing posture by IK on the feet and the COG.

The posture asked of a standing humanoid here: both soles flat on the floor (z = 0) at
their seeded positions, the trunk upright at the seeded height, the COG's ground
projection at the centre of the support polygon, every joint at least ``margin``
inside its limits, and otherwise as close as possible to the seed (knees bent, away
from the straight-knee singularity).  It is solved by Gauss–Newton steps of the same
weighted, equality-constrained least squares that phase 2 uses (:mod:`.wls`).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from .kinematics import forward_kinematics, rotation_error
from .robot import RobotSpec, RobotSpecError
from .wls import constrained_wls

__all__ = ["StandingPosture", "standing_posture", "default_seed"]


class StandingPosture(NamedTuple):
    qpos: np.ndarray
    """Full qpos (free joint first) with the soles on z = 0."""
    com: np.ndarray
    """World COG of the posture."""
    error: float
    """Largest remaining task error (m or rad)."""
    iterations: int


def default_seed(spec: RobotSpec, bend: float = np.deg2rad(25.0)) -> np.ndarray:
    """A seed for a robot that has none: every leg joint whose range lies on one side
    of zero (a knee) is bent by ``bend`` into its range; all else at zero."""
    seed = np.zeros(spec.n_joints)
    for leg in spec.leg_joints:
        for k in leg:
            lo, hi = spec.lower[k], spec.upper[k]
            if lo >= 0.0:
                seed[k] = min(lo + bend, 0.5 * (lo + hi))
            elif hi <= 0.0:
                seed[k] = max(hi - bend, 0.5 * (lo + hi))
    return seed


def standing_posture(
    spec: RobotSpec,
    seed: np.ndarray | None = None,
    *,
    margin: float = np.deg2rad(10.0),
    tol: float = 1e-11,
    max_iter: int = 200,
) -> StandingPosture:
    """Solve for a standing posture near ``seed`` (joint angles in ``spec`` order)."""
    model = spec.make_model()
    data = mujoco.MjData(model)
    if seed is None or not np.any(seed):
        seed = default_seed(spec)
    seed = np.clip(np.asarray(seed, dtype=float), spec.lower + margin, spec.upper - margin)
    nv = model.nv
    fq = model.jnt_qposadr[model.body_jntadr[spec.trunk_body_id]]
    fd = model.jnt_dofadr[model.body_jntadr[spec.trunk_body_id]]
    q = model.qpos0.copy()
    q[fq + 3: fq + 7] = [1, 0, 0, 0]
    q[spec.qpos_adr] = seed
    data.qpos[:] = q
    forward_kinematics(model, data)
    soles = [data.site_xpos[s].copy() for s in spec.sole_site_ids]
    q[fq + 2] -= min(p[2] for p in soles)
    data.qpos[:] = q
    forward_kinematics(model, data)
    # targets: soles at their seeded (x, y), level with the floor, aligned with the world
    sole_targets = [np.array([0.0, data.site_xpos[s][1], 0.0]) for s in spec.sole_site_ids]
    com_target = 0.5 * (sole_targets[0][:2] + sole_targets[1][:2])
    trunk_z = float(data.xpos[spec.trunk_body_id][2])
    eye = np.eye(3)

    w_inv = np.ones(nv)
    w_inv[fd: fd + 6] = 1e6  # the floating base moves freely
    jp, jr, jc = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros((3, nv))
    A = np.zeros((18, nv))
    e = np.zeros(18)
    err = np.inf
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (reported)
        data.qpos[:] = q
        forward_kinematics(model, data)
        r = 0
        for s, target in zip(spec.sole_site_ids, sole_targets):
            mujoco.mj_jacSite(model, data, jp, jr, s)
            A[r: r + 3], A[r + 3: r + 6] = jp, jr
            e[r: r + 3] = target - data.site_xpos[s]
            e[r + 3: r + 6] = rotation_error(eye, data.site_xmat[s].reshape(3, 3))
            r += 6
        mujoco.mj_jacSubtreeCom(model, data, jc, spec.root_body_id)
        A[r: r + 2] = jc[:2]
        e[r: r + 2] = com_target - data.subtree_com[spec.root_body_id][:2]
        r += 2
        mujoco.mj_jacBody(model, data, jp, jr, spec.trunk_body_id)
        A[r: r + 3] = jr
        e[r: r + 3] = rotation_error(eye, data.xmat[spec.trunk_body_id].reshape(3, 3))
        A[r + 3] = jp[2]
        e[r + 3] = trunk_z - data.xpos[spec.trunk_body_id][2]
        err = float(np.max(np.abs(e)))
        if err < tol:
            break
        ref = np.zeros(nv)
        ref[spec.dof_adr] = 0.1 * (seed - q[spec.qpos_adr])
        dq = constrained_wls(ref, w_inv, A, e).x
        mujoco.mj_integratePos(model, q, dq, 1.0)
        q[spec.qpos_adr] = np.clip(q[spec.qpos_adr], spec.lower + margin, spec.upper - margin)
    if err > 1e-6:
        raise RobotSpecError(
            f"standing-posture IK did not converge for {spec.name!r} (task error {err:.2e}); "
            "give a stand_seed or a 'stand' keyframe")
    data.qpos[:] = q
    forward_kinematics(model, data)
    return StandingPosture(q.copy(), data.subtree_com[spec.root_body_id].copy(), err, it)
