"""Issue 3: phase 2 on HOAP-1: joint choice, constraints, limits, the Jacobian it uses."""

import mujoco
import numpy as np
import pytest

from balance_env.kinematics import cog_jacobian, forward_kinematics, relative_foot_jacobian
from balance_env.pattern import FootTargets
from balance_env.phase2 import WholeBodySolver


def _feet_now(spec, theta):
    """The sole poses of ``theta`` with the floating base at the origin."""
    m = spec.make_model()
    d = mujoco.MjData(m)
    d.qpos[:] = spec.stand_qpos
    fq = spec.free_qpos_adr
    d.qpos[fq: fq + 7] = [0, 0, 0, 1, 0, 0, 0]
    d.qpos[spec.qpos_adr] = theta
    forward_kinematics(m, d)
    ids = list(spec.sole_site_ids)
    return FootTargets(d.site_xpos[ids].copy(), d.site_xmat[ids].reshape(2, 3, 3).copy()), m, d


def test_constraint_matrix_is_the_cog_jacobian(spec):
    theta = spec.stand_joint_angles + np.random.default_rng(0).uniform(-0.1, 0.1, spec.n_joints)
    feet, m, d = _feet_now(spec, theta)
    solver = WholeBodySolver(spec)
    A, b, _ = solver.constraint_system(theta, np.zeros(3), "right", feet)
    np.testing.assert_allclose(A[:3], cog_jacobian(spec, m, d, "right"), atol=1e-14)
    np.testing.assert_allclose(A[3:], relative_foot_jacobian(spec, m, d, "right"), atol=1e-14)
    np.testing.assert_allclose(b[3:], 0.0, atol=1e-12)  # the feet are where they should be


@pytest.mark.parametrize("support", ["right", "left"])
def test_constraints_met_and_pattern_kept_close(spec, support):
    theta = spec.stand_joint_angles.copy()
    feet, _, _ = _feet_now(spec, theta)
    solver = WholeBodySolver(spec)
    dx = np.array([2e-4, -1e-4, 5e-5])
    cmd = theta + 1e-3 * np.random.default_rng(1).normal(size=spec.n_joints)
    A, b, _ = solver.constraint_system(theta, dx, support, feet)
    A, b = A.copy(), b.copy()
    res = solver.solve(theta, cmd, dx, support, feet)
    assert res.residual < 1e-10
    assert np.max(np.abs(A @ (res.theta_ref - theta) - b)) < 1e-10
    assert res.limited.size == 0


def test_feasible_command_comes_back_unchanged(spec):
    theta = spec.stand_joint_angles.copy()
    feet, _, _ = _feet_now(spec, theta)
    solver = WholeBodySolver(spec)
    res = solver.solve(theta, theta, np.zeros(3), "right", feet)
    np.testing.assert_array_equal(res.theta_ref, theta)
    # a displacement along the null space of all constraints is feasible too
    A, _, _ = solver.constraint_system(theta, np.zeros(3), "right", feet)
    null = np.linalg.svd(A)[2][-1]
    cmd = theta + 1e-4 * null
    res = solver.solve(theta, cmd, A[:3] @ (cmd - theta), "right", feet)
    np.testing.assert_allclose(res.theta_ref, cmd, atol=1e-12)


@pytest.mark.parametrize("group", ["legs", "ankles", "arms"])
def test_joints_outside_the_set_follow_the_pattern(spec, group):
    theta = spec.stand_joint_angles.copy()
    feet, _, _ = _feet_now(spec, theta)
    joints = spec.joint_group(group)
    solver = WholeBodySolver(spec, joints)
    cmd = theta + 1e-3 * np.random.default_rng(2).normal(size=spec.n_joints)
    res = solver.solve(theta, cmd, np.array([1e-4, 0, 0]), "right", feet)
    outside = np.setdiff1d(np.arange(spec.n_joints), joints)
    np.testing.assert_array_equal(res.theta_ref[outside], cmd[outside])
    assert np.any(res.theta_ref[joints] != cmd[joints])


def test_joint_limits_are_respected(spec):
    theta = spec.stand_joint_angles.copy()
    # put the right ankle roll right at its (margin-reduced) limit
    solver = WholeBodySolver(spec, limit_margin=np.deg2rad(1.0))
    k = spec.joint_index(["r_ankle_roll"])[0]
    theta[k] = solver.hi[k]
    feet, _, _ = _feet_now(spec, theta)
    hit = False
    for dx in (np.array([0, 3e-3, 0]), np.array([0, -3e-3, 0]), np.array([3e-3, 0, -2e-3])):
        res = solver.solve(theta, theta, dx, "right", feet)
        assert np.all(res.theta_ref <= solver.hi + 1e-15) and np.all(res.theta_ref >= solver.lo - 1e-15)
        assert np.all(res.theta_ref <= spec.upper) and np.all(res.theta_ref >= spec.lower)
        if k in res.limited:
            hit = True
            assert res.theta_ref[k] == solver.hi[k]
            assert res.residual < 1e-10  # the other joints still realise the COG displacement
    assert hit, "one of the displacements should drive the ankle roll into its limit"


def test_singular_pose_is_damped_not_exploded(spec):
    theta = spec.stand_joint_angles.copy()
    knees = spec.joint_index(["r_knee", "l_knee"])
    hips = spec.joint_index(["r_hip_pitch", "l_hip_pitch"])
    ankles = spec.joint_index(["r_ankle_pitch", "l_ankle_pitch"])
    theta[knees], theta[hips], theta[ankles] = 0.0, 0.0, 0.0  # straight legs: z singular for the legs
    feet, _, _ = _feet_now(spec, theta)
    solver = WholeBodySolver(spec, spec.joint_group("ankles"), limit_margin=0.0)
    res = solver.solve(theta, theta, np.array([0.0, 0.0, 1e-3]), "right", feet)
    assert np.all(np.isfinite(res.theta_ref))
    assert np.max(np.abs(res.theta_ref - theta)) < 0.5
    assert res.residual > 0  # reported


def test_bad_arguments(spec):
    with pytest.raises(ValueError, match="weights"):
        WholeBodySolver(spec, weights=np.zeros(spec.n_joints))
    with pytest.raises(ValueError, match="joints"):
        WholeBodySolver(spec, joints=np.array([99]))
    solver = WholeBodySolver(spec)
    feet, _, _ = _feet_now(spec, spec.stand_joint_angles)
    with pytest.raises(ValueError, match="'both'"):
        solver.solve(spec.stand_joint_angles, spec.stand_joint_angles, np.zeros(3), "both", feet)
