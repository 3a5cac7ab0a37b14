"""Walking patterns: footsteps → reference ZMP → COG by ZMP preview control → joint angles.

The balancer modifies a pre-designed pattern that is *consistent in the
mass-concentrated model* (method.md §1): ``ᶜᵐᵈθ`` must reproduce ``ᶜᵐᵈx_G`` and the
planned soles, and ``ᶜᵐᵈx_Z`` must be the ZMP of ``ᶜᵐᵈx_G`` for that model.  This module
builds such a walk in four stages:

1. :class:`~balance_env.footsteps.FootstepPlan`: where each foot lands and when
   (:mod:`.footsteps`);
2. :func:`~balance_env.footsteps.plan_trajectories`: per tick, the support phase, both
   sole poses and the reference ZMP (:mod:`.footsteps`);
3. :class:`~balance_env.preview.PreviewController`: the COG that realises the reference
   ZMP on the cart-table model, by Kajita's preview control (:mod:`.preview`);
4. :func:`walking_pattern` (here): the whole-body IK per tick (both sole poses, the COG,
   the trunk upright with the feet's mean yaw; :class:`balance_env.ik.WholeBodyIK`, the
   one the standing posture uses), warm-started from the previous tick, gives
   ``ᶜᵐᵈθ``; ``ᶜᵐᵈx_Z`` is the cart-table ZMP on the ground and
   ``ᶜᵐᵈf_z = m (g + z̈_G) = m g`` (constant COG height).

The names of stages 1–3 are re-exported here (``from balance_env.walking import
FootstepPlan`` works).

The IK moves the 12 leg joints and the floating base; the arms hold their standing
angles.  With the arms fixed, the 18 task rows (two sole poses, the COG, the trunk
orientation) determine the 18 unknowns exactly; the pull towards the standing angles
only acts when the solve is damped near a singularity.

**Ankle rolls (HOAP-1 specific numbers).**  With an upright trunk and flat soles each
leg's ankle roll equals minus its hip roll, i.e. the lateral lean of the leg, and
HOAP-1's ankle rolls have ±18°: 10° of margin leaves ±8°.  With the single-support ZMP
at the sole centre (±3.9 cm) and 0.56 s of single support the COG sways ±3.5 cm, the
trunk ±4.5 cm (it also balances the swing leg), and the ankles need 15°.  Two details
keep them inside: the single-support ZMP moved 2 cm towards the other foot (COG sway
±1.7 cm, ZMP still 12.5 mm inside the sole), and the swing sole rolled with its leg
at mid-swing (:func:`plan_walk`'s ``swing_roll``; it lands flat), which matters for
sideways steps.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from .constants import G, tick_or
from .errors import BalanceEnvRuntimeError, BalanceEnvValueError
from .footsteps import (
    _LEFT,
    SIDES,
    ZMP_INSET,
    Footstep,
    FootstepPlan,
    PlanTrajectories,
    _positive,
    _rot_z,
    _standing_data,
    _standing_soles,
    _yaw,
    check_footprints,
    plan_trajectories,
    smoothstep,
    standing_footsteps,
    swing_bump,
)
from .ik import IKTargets, WholeBodyIK
from .kinematics import forward_kinematics, rotation_error
from .pattern import Pattern
from .preview import PreviewController, PreviewResult
from .robot_spec import RobotSpec

__all__ = [
    "SIDES",
    "ZMP_INSET",
    "standing_footsteps",
    "check_footprints",
    "Footstep",
    "FootstepPlan",
    "PreviewController",
    "PreviewResult",
    "PlanTrajectories",
    "plan_trajectories",
    "smoothstep",
    "swing_bump",
    "WalkingResult",
    "plan_walk",
    "walking_pattern",
    "Consistency",
    "pattern_consistency",
    "limit_clearance",
]


class WalkingResult(NamedTuple):
    """Everything :func:`plan_walk` computed."""

    pattern: Pattern
    plan: FootstepPlan
    trajectories: PlanTrajectories
    preview: PreviewResult
    """The cart-table COG and ZMP (T, 2)."""
    controller: PreviewController
    qpos: np.ndarray
    """The IK's full configurations (T, nq), floating base included."""
    ik_error: np.ndarray
    """Largest task error (m or rad) left by the IK at each tick (T,)."""


def limit_clearance(spec: RobotSpec, theta: np.ndarray) -> np.ndarray:
    """Per joint, the smallest distance (rad) of ``theta`` (T, n) to either limit (n,)."""
    theta = np.atleast_2d(theta)
    return np.min(np.minimum(theta - spec.lower, spec.upper - theta), axis=0)


def _check_limits(spec: RobotSpec, theta: np.ndarray, margin: float, dt: float) -> None:
    clearance = np.minimum(theta - spec.lower, spec.upper - theta)
    if np.min(clearance) < margin:
        tick, joint = np.unravel_index(np.argmin(clearance), clearance.shape)
        raise BalanceEnvValueError(
            f"the walk needs {spec.joint_names[joint]} at {np.rad2deg(theta[tick, joint]):.1f}° at "
            f"t = {tick * dt:.3f} s, within {np.rad2deg(margin):.0f}° of its limits "
            f"[{np.rad2deg(spec.lower[joint]):.0f}°, {np.rad2deg(spec.upper[joint]):.0f}°]; "
            "take smaller steps, or move the single-support ZMP towards the other foot (zmp_inset)")


class _Targets(NamedTuple):
    """Per-tick IK targets (world frame)."""

    foot_pos: np.ndarray  # (T, 2, 3)
    foot_rot: np.ndarray  # (T, 2, 3, 3)
    com: np.ndarray  # (T, 3)
    trunk_rot: np.ndarray  # (T, 3, 3)


def _targets(stand_rot: np.ndarray, trunk_stand_rot: np.ndarray, traj: PlanTrajectories, com_xy: np.ndarray,
             z_com: float, ground: float) -> _Targets:
    """Soles at their planned poses, flat (their standing tilt ``stand_rot`` turned by
    the planned yaw); the COG at constant height; the trunk at its standing (upright)
    orientation ``trunk_stand_rot``, turned by the feet's mean yaw."""
    tilt = np.einsum("kij,kjl->kil", _rot_z(-np.array([_yaw(R) for R in stand_rot])), stand_rot)
    foot_rot = np.einsum("tkij,kjl->tkil", _rot_z(traj.feet[..., 2]), tilt)
    foot_pos = np.concatenate([traj.feet[..., :2], (ground + traj.lift)[..., None]], axis=2)
    com = np.column_stack([com_xy, np.full(len(com_xy), z_com)])
    trunk_rot = _rot_z(traj.feet[..., 2].mean(axis=1)) @ trunk_stand_rot
    return _Targets(foot_pos, foot_rot, com, trunk_rot)


def _solve_ik(spec: RobotSpec, targets: _Targets, tol: float, max_iter: int,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Full configurations (T, nq) tick by tick, each warm-started from the last; the
    largest task error per tick (T,).  Raises
    :class:`~balance_env.errors.BalanceEnvRuntimeError` if a tick does not converge.

    The IK moves the floating base and the leg joints, pulled towards their standing
    angles; the arms keep theirs."""
    legs = np.array(sorted(spec.leg_joints[0] + spec.leg_joints[1]), dtype=int)
    ik = WholeBodyIK(spec, spec.nominal_model, joints=legs, com_axes=3, regularisation=0.1)
    free = spec.free_qpos_adr
    T = len(targets.com)
    qpos, errors = np.empty((T, spec.nominal_model.nq)), np.empty(T)
    q = spec.stand_qpos.copy()
    for i in range(T):
        if i:  # predict the base from the COG's motion (the trunk carries most of it)
            q[free: free + 3] += targets.com[i] - targets.com[i - 1]
        tick = IKTargets(targets.foot_pos[i], targets.foot_rot[i], targets.com[i], targets.trunk_rot[i])
        q, errors[i], _ = ik.solve(q, tick, tol=tol, max_iter=max_iter)
        qpos[i] = q
    if np.max(errors) > 1e-6:
        worst = int(np.argmax(errors))
        raise BalanceEnvRuntimeError(f"walking IK did not converge at t = {worst * dt:.3f} s (task error "
                                     f"{errors[worst]:.2e}, at most 1e-06 allowed; ik_tol={tol!r}, "
                                     f"ik_max_iter={max_iter!r}): raise ik_max_iter or take smaller steps")
    return qpos, errors


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (…, 3, 3) by ``angle`` (…) about the unit ``axis`` (Rodrigues)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    a = np.asarray(angle)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def _roll_swing_soles(spec: RobotSpec, stand: mujoco.MjData, targets: _Targets, theta: np.ndarray,
                      envelope: np.ndarray, fraction: float) -> _Targets:
    """Turn each swing sole about the axis of its leg's last joint (the ankle roll) by
    ``fraction · envelope`` of that joint's excursion from its standing angle in
    ``theta``: the IK then needs that much less of the joint.  ``envelope`` (T, 2) is 0
    with zero slope at lift-off and touch-down, so the sole lands flat.  ``stand``: the
    standing posture's kinematics, where the joint axis is read."""
    model = spec.nominal_model
    foot_rot = targets.foot_rot.copy()
    for k, leg in enumerate(spec.leg_joints):
        last = max(leg, key=lambda j: spec.dof_adr[j])
        jid = model.dof_jntid[spec.dof_adr[last]]
        axis_world = stand.xmat[model.jnt_bodyid[jid]].reshape(3, 3) @ model.jnt_axis[jid]
        axis = stand.site_xmat[spec.sole_site_ids[k]].reshape(3, 3).T @ axis_world  # in the sole frame
        angle = fraction * envelope[:, k] * (spec.stand_joint_angles[last] - theta[:, last])
        foot_rot[:, k] = foot_rot[:, k] @ _axis_rotation(axis, angle)
    return targets._replace(foot_rot=foot_rot)


def plan_walk(
    spec: RobotSpec,
    plan: FootstepPlan | None = None,
    *,
    com_height: float | None = None,
    clearance: float = 0.02,
    zmp_inset: float = ZMP_INSET,
    swing_roll: float = 1.0,
    dt: float | None = None,
    horizon: float = 1.6,
    q_e: float = 1.0,
    r: float = 1e-6,
    ik_tol: float = 1e-9,
    ik_max_iter: int = 10,
    limit_margin: float = float(np.deg2rad(10.0)),
) -> WalkingResult:
    """Generate a walk and keep the intermediate results.

    Arguments as :func:`walking_pattern`, and:

    Args:
        zmp_inset: how far the single-support reference ZMP sits from the sole's centre
            towards the other foot (m).  The default 2 cm keeps HOAP-1's ankle rolls
            (±18°) 10° inside their limits: with the ZMP at the sole centre the COG
            sways ±3.5 cm, the trunk ±4.5 cm and the support ankle needs 15° of roll.
        swing_roll: the share of the swing ankle's roll that the swing sole takes over
            at mid-swing (:func:`_roll_swing_soles`; 0 keeps it flat).  Costs a second
            IK pass.
        horizon, q_e, r: the preview controller (:meth:`PreviewController.design`).
        ik_tol, ik_max_iter: the IK's task tolerance (m, rad) and iterations per tick.
        limit_margin: the least distance (rad) every joint keeps from its limits.
    """
    plan = plan if plan is not None else FootstepPlan.forward(spec)
    dt = tick_or(dt)
    _positive("dt", dt)
    if not 0.0 <= swing_roll <= 1.0:
        raise BalanceEnvValueError(f"swing_roll must lie in [0, 1], got {swing_roll!r}")
    max_inset = float(np.min(spec.sole_half_extents[:, 1])) - 0.005
    if not 0.0 <= zmp_inset <= max_inset:
        raise BalanceEnvValueError(f"zmp_inset must lie in [0, {max_inset:.4f}] m (5 mm inside the sole), "
                                   f"got {zmp_inset!r}")
    check_footprints(plan, spec.sole_half_extents)
    stand = _standing_data(spec)
    stand_pos, stand_rot = _standing_soles(stand, spec)
    ground = float(np.mean(stand_pos[:, 2]))
    com0 = stand.subtree_com[spec.root_body_id].copy()
    z_com = com0[2] if com_height is None else _positive("com_height", com_height) + ground
    traj = plan_trajectories(plan, dt=dt, clearance=clearance, zmp_inset=zmp_inset)
    controller = PreviewController.design(z_com - ground, dt=dt, horizon=horizon, q_e=q_e, r=r)
    preview = controller.track(traj.zmp_ref, com0=com0[:2])
    trunk_rot = stand.xmat[spec.trunk_body_id].reshape(3, 3)
    targets = _targets(stand_rot, trunk_rot, traj, preview.com, z_com, ground)
    qpos, errors = _solve_ik(spec, targets, ik_tol, ik_max_iter, dt)
    if swing_roll > 0.0:
        theta = qpos[:, spec.qpos_adr]
        targets = _roll_swing_soles(spec, stand, targets, theta, traj.swing, swing_roll)
        qpos, errors = _solve_ik(spec, targets, ik_tol, ik_max_iter, dt)
    theta = qpos[:, spec.qpos_adr]
    _check_limits(spec, theta, limit_margin, dt)

    T = len(theta)
    zmp = np.column_stack([preview.zmp, np.full(T, ground)])
    fz = np.full(T, spec.total_mass * G)  # m (g + z̈_G) with z̈_G = 0
    pattern = Pattern(dt=dt, theta=theta, com=targets.com, zmp=zmp, fz=fz, support=traj.support,
                      foot_pos=targets.foot_pos, foot_rot=targets.foot_rot, end="hold",
                      joint_names=spec.joint_names)
    return WalkingResult(pattern, plan, traj, preview, controller, qpos, errors)


def walking_pattern(
    spec: RobotSpec,
    plan: FootstepPlan | None = None,
    *,
    com_height: float | None = None,
    clearance: float = 0.02,
    dt: float | None = None,
    **options: float,
) -> Pattern:
    """A walking :class:`~balance_env.pattern.Pattern`, consistent in the cart-table model.

    Args:
        spec: the robot.
        plan: the footsteps (default :meth:`FootstepPlan.forward`: 10 steps of 4 cm).
        com_height: COG height above the ground (m); default the standing COG's.
        clearance: swing-foot lift at mid-swing (m).
        dt: the pattern period (s; ``None``: the control tick,
            :data:`balance_env.constants.TICK`); the preview controller is designed at it.
        options: ``zmp_inset`` (m), ``swing_roll``, ``horizon`` (s), ``q_e``, ``r``
            (preview weights), ``ik_tol``, ``ik_max_iter``, ``limit_margin`` (rad):
            see :func:`plan_walk`.

    ``ᶜᵐᵈx_G`` is the preview-control COG at constant height, ``ᶜᵐᵈx_Z`` its cart-table
    ZMP (on the ground), ``ᶜᵐᵈf_z = m g``; ``ᶜᵐᵈθ`` reproduces the COG and both sole
    poses to the IK's tolerance at every tick and stays ``limit_margin`` inside the
    joint limits (a :class:`~balance_env.errors.BalanceEnvValueError` otherwise).
    """
    return plan_walk(spec, plan, com_height=com_height, clearance=clearance, dt=dt, **options).pattern


# ====================================================================== checks
class Consistency(NamedTuple):
    """How well a pattern's angles reproduce its COG and soles (per tick, T,)."""

    com: np.ndarray
    """‖COG(θ) − ᶜᵐᵈx_G‖ (m)."""
    foot: np.ndarray
    """Position error of the non-anchored sole (m)."""
    foot_rot: np.ndarray
    """Orientation error of the non-anchored sole (rad)."""


def pattern_consistency(spec: RobotSpec, pattern: Pattern) -> Consistency:
    """Forward kinematics of ``pattern.theta`` with the support sole (the right one in
    double support) placed at its pattern pose; compares the COG and the other sole
    with the pattern.  Independent of the IK that made the pattern."""
    model = spec.nominal_model
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    n = len(pattern)
    com_err, foot_err, rot_err = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        data.qpos[spec.qpos_adr] = pattern.theta[i]
        forward_kinematics(model, data)
        k = 1 if pattern.support[i] == _LEFT else 0
        sk, so = spec.sole_site_ids[k], spec.sole_site_ids[1 - k]
        # world ← model: the rigid map putting sole k at its pattern pose
        R = pattern.foot_rot[i, k] @ data.site_xmat[sk].reshape(3, 3).T
        p = pattern.foot_pos[i, k] - R @ data.site_xpos[sk]
        com_err[i] = np.linalg.norm(R @ data.subtree_com[spec.root_body_id] + p - pattern.com[i])
        foot_err[i] = np.linalg.norm(R @ data.site_xpos[so] + p - pattern.foot_pos[i, 1 - k])
        R_other = R @ data.site_xmat[so].reshape(3, 3)
        rot_err[i] = np.linalg.norm(rotation_error(pattern.foot_rot[i, 1 - k], R_other))
    return Consistency(com_err, foot_err, rot_err)
