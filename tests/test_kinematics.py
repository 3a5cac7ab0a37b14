"""Issue 3: the COG Jacobian against finite differences, on two robots."""

import mujoco
import numpy as np
import pytest

from balance_env.kinematics import (
    cog_jacobian,
    cog_jacobian_full,
    forward_kinematics,
    relative_foot_jacobian,
    relative_foot_jacobian_full,
)


def _random_qpos(spec, model, rng):
    q = model.qpos0.copy()
    fq = spec.free_qpos_adr
    q[fq: fq + 3] = rng.uniform(-0.5, 0.5, 3)
    quat = rng.normal(size=4)
    q[fq + 3: fq + 7] = quat / np.linalg.norm(quat)  # any base pose: J_G must not care
    q[spec.qpos_adr] = rng.uniform(spec.lower, spec.upper)
    return q


def _foot_relative(spec, model, data, q, side, R0):
    """COG relative to the support sole, in the sole's own frame, mapped by the sole's
    orientation at the linearisation point: the quantity J_G differentiates."""
    data.qpos[:] = q
    forward_kinematics(model, data)
    k = 0 if side == "right" else 1
    s = spec.sole_site_ids[k]
    R = data.site_xmat[s].reshape(3, 3)
    x = data.subtree_com[spec.root_body_id] - data.site_xpos[s]
    return R0 @ (R.T @ x)


def _other_relative(spec, model, data, q, side, R0):
    data.qpos[:] = q
    forward_kinematics(model, data)
    k = 0 if side == "right" else 1
    sf, so = spec.sole_site_ids[k], spec.sole_site_ids[1 - k]
    R = data.site_xmat[sf].reshape(3, 3)
    return R0 @ (R.T @ (data.site_xpos[so] - data.site_xpos[sf]))


def _central_differences(spec, model, q, h, f):
    """Central differences of ``f(qpos)`` along each joint, stepping with mj_integratePos."""
    cols = []
    for dof in spec.dof_adr:
        dv = np.zeros(model.nv)
        dv[dof] = h
        qp, qm = q.copy(), q.copy()
        mujoco.mj_integratePos(model, qp, dv, 1.0)
        mujoco.mj_integratePos(model, qm, dv, -1.0)
        cols.append((f(qp) - f(qm)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("robot", ["spec", "spec2"])
@pytest.mark.parametrize("side", ["right", "left"])
def test_cog_jacobian_matches_central_differences(robot, side, request):
    spec = request.getfixturevalue(robot)
    model = spec.make_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1 if side == "right" else 2)
    h = 1e-6
    worst = 0.0
    for _ in range(20):
        q = _random_qpos(spec, model, rng)
        data.qpos[:] = q
        forward_kinematics(model, data)
        R0 = data.site_xmat[spec.sole_site_ids[0 if side == "right" else 1]].reshape(3, 3).copy()
        J = cog_jacobian(spec, model, data, side)
        assert J.shape == (3, spec.n_joints)
        fd = _central_differences(spec, model, q, h, lambda qq, R0=R0: _foot_relative(spec, model, data, qq, side, R0))
        worst = max(worst, float(np.max(np.abs(J - fd))))
    assert worst < 1e-8


@pytest.mark.parametrize("robot", ["spec", "spec2"])
def test_free_joint_columns_cancel(robot, request):
    spec = request.getfixturevalue(robot)
    model = spec.make_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    fd = spec.free_dof_adr
    for _ in range(20):
        data.qpos[:] = _random_qpos(spec, model, rng)
        forward_kinematics(model, data)
        for side in ("right", "left"):
            Jf = cog_jacobian_full(spec, model, data, side)
            assert np.max(np.abs(Jf[:, fd: fd + 6])) < 1e-12
            Jr = relative_foot_jacobian_full(spec, model, data, side)
            assert np.max(np.abs(Jr[:, fd: fd + 6])) < 1e-12


def test_relative_foot_jacobian_matches_central_differences(spec):
    model = spec.make_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(5):
        q = _random_qpos(spec, model, rng)
        data.qpos[:] = q
        forward_kinematics(model, data)
        R0 = data.site_xmat[spec.sole_site_ids[0]].reshape(3, 3).copy()
        J = relative_foot_jacobian(spec, model, data, "right")[:3]
        def rel(qq, R0=R0):
            return _other_relative(spec, model, data, qq, "right", R0)

        fd = _central_differences(spec, model, q, h, rel)
        assert np.max(np.abs(J - fd)) < 1e-8


def test_unknown_support_is_an_error(spec):
    model = spec.make_model()
    data = mujoco.MjData(model)
    with pytest.raises(ValueError, match="'middle'"):
        cog_jacobian(spec, model, data, "middle")
