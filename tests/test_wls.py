"""Issue 3: the closed-form equality-constrained weighted least squares (eq. 32)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from balance_env.wls import constrained_wls


def _kkt(ref, w, A, b):
    n, k = len(ref), len(b)
    K = np.zeros((n + k, n + k))
    K[:n, :n] = np.diag(w)
    K[:n, n:] = A.T
    K[n:, :n] = A
    rhs = np.concatenate([w * ref, b])
    return np.linalg.solve(K, rhs)[:n]


finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(4, 20),
    k=st.integers(1, 4),
    seed=st.integers(0, 2**31 - 1),
)
def test_matches_the_full_kkt_solve_and_meets_constraints(n, k, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(k, n))
    ref = rng.normal(size=n)
    b = rng.normal(size=k)
    w = rng.uniform(0.1, 10.0, size=n)
    res = constrained_wls(ref, 1.0 / w, A, b)
    if np.linalg.svd(A, compute_uv=False)[-1] < 1e-3:
        return  # near-singular draws are covered by the damped test
    assert res.damping == 0.0
    # the residual of a backward-stable solve scales with |A|·|x|: with σ_min(A) down to 1e-3,
    # |x| reaches ~500 (seed 630: a residual of 1.2e-10 here, 1.5e-10 with LAPACK's dposv)
    scale = max(1.0, np.max(np.abs(A)) * np.max(np.abs(res.x)))
    assert np.max(np.abs(A @ res.x - b)) < 1e-11 * scale
    np.testing.assert_allclose(res.x, _kkt(ref, w, A, b), atol=1e-9 * scale)


@settings(max_examples=100, deadline=None)
@given(ref=arrays(float, 12, elements=finite), seed=st.integers(0, 2**31 - 1))
def test_feasible_ref_comes_back_unchanged(ref, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(5, 12))
    b = A @ ref
    res = constrained_wls(ref, rng.uniform(0.1, 10, 12), A, b)
    np.testing.assert_allclose(res.x, ref, atol=1e-12)


def test_weights_steer_the_correction():
    A = np.array([[1.0, 1.0]])
    heavy_first = constrained_wls(np.zeros(2), 1.0 / np.array([100.0, 1.0]), A, np.array([1.0])).x
    assert abs(heavy_first[0]) < abs(heavy_first[1])
    np.testing.assert_allclose(heavy_first, [1 / 101, 100 / 101])


def test_singular_constraints_are_damped_and_reported():
    A = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])  # rank 1, inconsistent
    b = np.array([1.0, 1.0])
    res = constrained_wls(np.zeros(3), np.ones(3), A, b)
    assert np.all(np.isfinite(res.x))
    assert res.damping > 0.0
    assert res.residual == pytest.approx(np.max(np.abs(A @ res.x - b)))
    assert res.residual > 0.1  # it cannot be met, and says so


def test_bad_shapes_are_errors():
    with pytest.raises(ValueError, match="shape mismatch"):
        constrained_wls(np.zeros(3), np.ones(3), np.zeros((2, 4)), np.zeros(2))
    with pytest.raises(ValueError, match="positive"):
        constrained_wls(np.zeros(3), np.array([1.0, 0.0, 1.0]), np.zeros((2, 3)), np.zeros(2))
