"""Standing posture by IK on the feet and the COG.

The posture asked of a standing humanoid here: both soles flat on the floor (z = 0) at
their seeded positions, the trunk upright at the seeded height, the COG's ground
projection at the centre of the support polygon, every joint at least ``margin``
inside its limits, and otherwise as close as possible to the seed (knees bent, away
from the straight-knee singularity).  It is solved by Gauss–Newton steps of the same
weighted, equality-constrained least squares that phase 2 uses, in the whole-body IK
that the walking pattern shares (:class:`balance_env.ik.WholeBodyIK`).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from .ik import IKTargets, WholeBodyIK
from .kinematics import forward_kinematics
from .robot_spec import RobotSpec, RobotSpecError

__all__ = ["StandingPosture", "standing_posture", "default_seed", "knee_joints"]


class StandingPosture(NamedTuple):
    qpos: np.ndarray
    """Full qpos (free joint first) with the soles on z = 0."""
    com: np.ndarray
    """World COG of the posture."""
    error: float
    """Largest remaining task error (m or rad)."""
    iterations: int


def knee_joints(spec: RobotSpec) -> dict[int, float]:
    """The knees, found from the joint axes: per leg, the pitch joints (axis within 25°
    of the world y axis at ``qpos0``) strictly between the first (hip) and the last
    (ankle) pitch joint of the chain.  Maps each knee's joint index to its flexion
    sign: the sign of the angle that moves the foot backwards (−x, the robots facing +x
    as the walking plans also assume), i.e. the knee forwards."""
    model = spec.template
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    knees = {}
    for leg, sole in zip(spec.leg_joints, spec.sole_site_ids):
        chain = sorted(leg, key=lambda k: spec.dof_adr[k])
        jids = [model.dof_jntid[spec.dof_adr[k]] for k in chain]
        pitch = [k for k, j in zip(chain, jids) if abs(data.xaxis[j][1]) > np.cos(np.deg2rad(25.0))]
        for k in pitch[1:-1]:
            j = model.dof_jntid[spec.dof_adr[k]]
            foot_motion = np.cross(data.xaxis[j], data.site_xpos[sole] - data.xanchor[j])
            knees[k] = 1.0 if foot_motion[0] < 0.0 else -1.0
    return knees


def default_seed(spec: RobotSpec, bend: float = np.deg2rad(25.0)) -> np.ndarray:
    """A seed for a robot that has none, bent out of the straight-knee singularity:
    every leg joint whose range lies on one side of zero (a knee, usually) is bent by
    ``bend`` into its range; a knee (:func:`knee_joints`) whose range spans zero, or
    that has none, is bent by ``bend`` in its flexion direction; all else at zero."""
    seed = np.zeros(spec.n_joints)
    knees = None
    for leg in spec.leg_joints:
        for k in leg:
            lo, hi = spec.lower[k], spec.upper[k]
            if lo >= 0.0:
                seed[k] = min(lo + bend, 0.5 * (lo + hi))
            elif hi <= 0.0:
                seed[k] = max(hi - bend, 0.5 * (lo + hi))
            else:
                knees = knee_joints(spec) if knees is None else knees
                if k in knees:
                    seed[k] = knees[k] * bend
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
    fq = spec.free_qpos_adr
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
    eye = np.eye(3)
    targets = IKTargets(sole_pos=sole_targets, sole_rot=(eye, eye),
                        com=0.5 * (sole_targets[0][:2] + sole_targets[1][:2]), trunk_rot=eye,
                        trunk_z=float(data.xpos[spec.trunk_body_id][2]))
    ik = WholeBodyIK(spec, model, joints=None, com_axes=2, trunk_height=True, reference=seed,
                     regularisation=0.1, clip=(spec.lower + margin, spec.upper - margin))
    q, err, it = ik.solve(q, targets, tol=tol, max_iter=max_iter)
    if err > 1e-6:
        raise RobotSpecError(
            f"standing-posture IK did not converge for {spec.name!r} (task error {err:.2e}); "
            "give a stand_seed or a 'stand' keyframe")
    data.qpos[:] = q
    forward_kinematics(model, data)
    return StandingPosture(q.copy(), data.subtree_com[spec.root_body_id].copy(), err, it)
