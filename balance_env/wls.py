"""Equality-constrained weighted least squares: the closed form of the paper's eq. 32.

    minimise ½ (x − ref)ᵀ W (x − ref)   subject to   A x = b

has the solution

    x = ref + W⁻¹ Aᵀ (A W⁻¹ Aᵀ)⁻¹ (b − A ref)

(the paper prints the correction with the opposite sign; method.md §4).  Near a
singular ``A`` the inner matrix is ill-conditioned; :func:`constrained_wls` then damps
it in the singularity-robust way of Nakamura and Hanafusa (1986): the damping is zero
while the smallest eigenvalue of ``A W⁻¹ Aᵀ`` stays above ``eps`` and grows smoothly
to ``max_damping`` as it goes to zero.  A damped solve no longer meets the constraint
exactly; the residual ``‖A x − b‖∞`` is returned so the caller can see it.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

_dposv = lapack.dposv
_dtrtri = lapack.dtrtri

__all__ = ["WLSResult", "constrained_wls", "sr_damping"]


class WLSResult(NamedTuple):
    """Solution of :func:`constrained_wls`."""

    x: np.ndarray
    """The minimiser."""
    residual: float
    """‖A x − b‖∞: zero (to rounding) unless the solve was damped."""
    damping: float
    """The damping λ² that was added to ``A W⁻¹ Aᵀ`` (0 for an exact solve)."""


def sr_damping(min_eig: float, eps: float, max_damping: float) -> float:
    """Singularity-robust damping λ² for a smallest eigenvalue ``min_eig``."""
    if min_eig >= eps:
        return 0.0
    r = max(min_eig, 0.0) / eps
    return max_damping * (1.0 - r * r)


def constrained_wls(
    ref: np.ndarray,
    w_inv: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    *,
    eps: float = 1e-8,
    max_damping: float = 1e-6,
) -> WLSResult:
    """Closest ``x`` to ``ref`` in the ``W`` norm with ``A x = b``.

    Args:
        ref: the preferred solution (n,).
        w_inv: the diagonal of ``W⁻¹`` (n,), all positive.
        A: constraint matrix (k, n).
        b: constraint right-hand side (k,).
        eps: smallest eigenvalue of ``A W⁻¹ Aᵀ`` below which the solve is damped.
        max_damping: damping λ² reached when that eigenvalue is zero.
    """
    ref = np.asarray(ref, dtype=float)
    w_inv = np.asarray(w_inv, dtype=float)
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    if A.ndim != 2 or A.shape[1] != ref.shape[0] or b.shape != (A.shape[0],):
        raise ValueError(
            f"shape mismatch: ref {ref.shape}, A {A.shape}, b {b.shape}; "
            "need A (k, n), ref (n,), b (k,)"
        )
    if w_inv.shape != ref.shape or not np.all(w_inv > 0):
        raise ValueError(f"w_inv must be a positive vector of shape {ref.shape}, got {w_inv!r}")
    if A.shape[0] == 0:
        return WLSResult(ref.copy(), 0.0, 0.0)
    return _solve(ref, w_inv, A, b, eps, max_damping)


def _solve(ref, w_inv, A, b, eps, max_damping) -> WLSResult:
    """The unchecked solve (the 1 kHz path calls this directly).

    Conditioning is checked cheaply and exactly: with ``M = A W⁻¹ Aᵀ = UᵀU``
    (Cholesky), ``tr(M⁻¹) = ‖U⁻¹‖²_F`` and ``λ_min ≥ 1 / tr(M⁻¹)``; only when that
    bound falls below ``eps`` is the exact eigenvalue computed for the damping.
    (Only unthreaded LAPACK calls on small matrices: a threaded inverse costs
    milliseconds on a loaded machine.)"""
    AW = A * w_inv  # A W⁻¹ (W diagonal)
    M = AW @ A.T
    rhs = b - A @ ref
    c, y, info = _dposv(M, rhs)
    lam = 0.0
    if info == 0:
        uinv = _dtrtri(c)[0]
        bound = 1.0 / np.sum((uinv * _upper_mask(len(b))) ** 2)
    if info != 0 or bound < eps:
        lam = sr_damping(float(np.linalg.eigvalsh(M)[0]), eps, max_damping)
        if lam > 0.0 or info != 0:
            Md = M + max(lam, 1e-300) * np.eye(M.shape[0])
            c, y, info = _dposv(Md, rhs)
            if info != 0:  # still not positive definite (lam tiny): fall back to lstsq
                y = np.linalg.lstsq(Md, rhs, rcond=None)[0]
    x = ref + y @ AW
    residual = float(np.max(np.abs(A @ x - b)))
    return WLSResult(x, residual, lam)


@functools.lru_cache(maxsize=32)
def _upper_mask(k: int) -> np.ndarray:
    return np.triu(np.ones((k, k)))
