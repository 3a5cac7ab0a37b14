"""Issue 3: phase 1, the referential COG (eqs. 12-19), at unit level."""

import numpy as np
import pytest

from balance_env.phase1 import PendulumGains, ReferentialCOG
from balance_env.support import support_polygon

M, G, DT, Z = 6.5, 9.81, 0.001, 0.25
ZETA = G / Z


def _ideal_loop(p1, x0, com_cmd, zmp_cmd, n):
    """Phase 1 closed through an ideal servo: the COG goes where it is told."""
    x = np.array(x0, dtype=float)
    p1.reset(x, com_cmd)
    xs = [x.copy()]
    for _ in range(n):
        out = p1.step(x, com_cmd, zmp_cmd, M * G)
        x = x + out.dx
        xs.append(x.copy())
    return np.array(xs)


def test_zero_gains_follow_the_discrete_pendulum_exactly():
    p1 = ReferentialCOG(M, PendulumGains((0, 0, 0), (0, 0, 0)), DT)
    zmp = np.array([0.0, 0.0, 0.0])
    xs = _ideal_loop(p1, [0.002, -0.001, Z], np.array([0.0, 0.0, Z]), zmp, 500)
    # x_{i+1} = 2 x_i - x_{i-1} + zeta (x_i - x_Z) dt^2, with x_{-1} = x_0 (at rest)
    ref = [np.array([0.002, -0.001]), np.array([0.002, -0.001])]
    for _ in range(500):
        x, xp = ref[-1], ref[-2]
        ref.append(x + (x - xp) + ZETA * (x - zmp[:2]) * DT * DT)
    np.testing.assert_allclose(xs[:, :2], np.array(ref[1:]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(xs[:, 2], Z, atol=1e-15)  # f_z = m g: no vertical motion
    assert abs(xs[-1, 0]) > 0.002 * np.cosh(np.sqrt(ZETA) * 0.5) * 0.99  # it falls, as a pendulum


def test_referential_zmp_and_force_are_equivalent_forms():
    g = PendulumGains.critically_damped(Z)
    p1 = ReferentialCOG(M, g, DT)
    com_cmd = np.array([0.0, 0.0, Z])
    p1.reset(np.array([0.001, 0.0, Z - 0.001]), com_cmd)
    x = np.array([0.0012, 0.0003, Z - 0.0012])
    out = p1.step(x, com_cmd, np.zeros(3), M * G)
    K, D = g.discrete(DT)
    err = com_cmd - x
    d_err = err - (com_cmd - np.array([0.001, 0.0, Z - 0.001]))
    zeta = M * G / (M * x[2])
    # eq. 12 directly
    np.testing.assert_allclose(out.dx[:2], zeta * x[:2] * DT**2 + K[:2] * err[:2] + D[:2] * d_err[:2], rtol=1e-12)
    np.testing.assert_allclose(out.dx[2], K[2] * err[2] + D[2] * d_err[2], rtol=1e-12)
    # eqs. 17-19
    np.testing.assert_allclose(out.zmp_ref[:2], -(K[:2] * err[:2] + D[:2] * d_err[:2]) / (zeta * DT**2), rtol=1e-12)
    assert out.fz_ref == pytest.approx(M * G + M * (K[2] * err[2] + D[2] * d_err[2]) / DT**2, rel=1e-12)


def test_stable_gains_recover_a_step_in_the_pattern():
    g = PendulumGains((2 * ZETA, 2 * ZETA, 400.0), (2 * np.sqrt(ZETA), 2 * np.sqrt(ZETA), 40.0))
    p1 = ReferentialCOG(M, g, DT)
    step = np.array([0.01, -0.01, Z - 0.005])
    xs = _ideal_loop(p1, [0.0, 0.0, Z], step, np.array([0.01, -0.01, 0.0]), 3000)
    err = np.linalg.norm(xs - step, axis=1)
    assert err[0] > 0.01
    assert err[-1] < 1e-4 * err[0]
    assert np.all(np.diff(err[1500:]) <= 1e-12)  # monotone decay at the end (critically damped)


def test_gain_below_zeta_diverges():
    g = PendulumGains((0.8 * ZETA, 0.8 * ZETA, 400.0), (5.0, 5.0, 40.0))
    p1 = ReferentialCOG(M, g, DT)
    step = np.array([0.01, 0.0, Z])
    xs = _ideal_loop(p1, [0.0, 0.0, Z], step, np.array([0.01, 0.0, 0.0]), 3000)
    err = np.abs(xs[:, 0] - step[0])
    assert err[-1] > 10 * err[0]


def test_clamp_keeps_the_referential_zmp_in_the_support_polygon():
    g = PendulumGains.critically_damped(Z, ratio=20.0)
    p1 = ReferentialCOG(M, g, DT, clamp=True, zmp_margin=0.005)
    eye = np.eye(3)
    poly = support_polygon(np.array([[0, -0.04, 0], [0, 0.04, 0]]), np.stack([eye, eye]),
                           np.array([[0.0475, 0.0325]] * 2))
    p1.reset(np.array([0.0, 0.0, Z]), np.array([0.0, 0.0, Z]))
    out = p1.step(np.array([0.03, 0.0, Z]), np.array([0.0, 0.0, Z]), np.zeros(3), M * G, poly)
    assert out.clamped
    assert out.zmp_ref[0] == pytest.approx(0.0475 - 0.005, abs=1e-12)  # clamped to the toe
    assert out.dx[0] < 0  # the COG is accelerated back
    zeta = M * G / (M * Z)
    assert out.dx[0] == pytest.approx(zeta * (0.03 - out.zmp_ref[0]) * DT**2, rel=1e-12)
    with pytest.raises(ValueError, match="polygon"):
        p1.step(np.array([0.03, 0.0, Z]), np.array([0.0, 0.0, Z]), np.zeros(3), M * G)


def test_bad_arguments():
    with pytest.raises(ValueError, match="velocity_source"):
        ReferentialCOG(M, PendulumGains.critically_damped(Z), DT, velocity_source="guess")
    with pytest.raises(ValueError, match="kp"):
        PendulumGains((1.0, -1.0, 0.0), (0.0, 0.0, 0.0))
