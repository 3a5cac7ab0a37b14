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

The solve itself (:func:`wls_kernel`) is compiled with Numba: it runs every 1 ms
tick on a 9-row system, where a dozen NumPy/LAPACK calls would cost more in Python
overhead than in arithmetic.  Its inner matrix is factored by a plain Cholesky
decomposition written out here, which is exact, allocation-light and deterministic.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._jit import njit
from .errors import BalanceEnvValueError

__all__ = ["WLSResult", "constrained_wls", "sr_damping", "wls_kernel"]


class WLSResult(NamedTuple):
    """Solution of :func:`constrained_wls`."""

    x: np.ndarray
    """The minimiser."""
    residual: float
    """‖A x − b‖∞: zero (to rounding) unless the solve was damped."""
    damping: float
    """The damping λ² that was added to ``A W⁻¹ Aᵀ`` (0 for an exact solve)."""


@njit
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
    ref = np.ascontiguousarray(ref, dtype=float)
    w_inv = np.ascontiguousarray(w_inv, dtype=float)
    A = np.ascontiguousarray(A, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    if ref.ndim != 1 or A.ndim != 2 or A.shape[1] != ref.shape[0] or b.shape != (A.shape[0],):
        raise BalanceEnvValueError(
            f"shape mismatch: ref {ref.shape}, A {A.shape}, b {b.shape}; "
            "need A (k, n), ref (n,), b (k,)"
        )
    if w_inv.shape != ref.shape or not np.all(w_inv > 0):
        raise BalanceEnvValueError(f"w_inv must be a positive vector of shape {ref.shape}, got {w_inv!r}")
    if A.shape[0] == 0:
        return WLSResult(ref.copy(), 0.0, 0.0)
    x, residual, damping = wls_kernel(ref, w_inv, A, b, eps, max_damping)
    return WLSResult(x, residual, damping)


@njit
def _cholesky(M, L):
    """Lower Cholesky factor of ``M`` into ``L``; False if ``M`` is not positive definite."""
    k = M.shape[0]
    for j in range(k):
        s = M[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, k):
            s = M[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit
def _cholesky_solve(L, r, y):
    """``y = (L Lᵀ)⁻¹ r``."""
    k = L.shape[0]
    for i in range(k):
        s = r[i]
        for p in range(i):
            s -= L[i, p] * y[p]
        y[i] = s / L[i, i]
    for i in range(k - 1, -1, -1):
        s = y[i]
        for p in range(i + 1, k):
            s -= L[p, i] * y[p]
        y[i] = s / L[i, i]


@njit
def _inverse_trace_bound(L):
    """``1 / tr(M⁻¹)`` for ``M = L Lᵀ``: a lower bound on ``M``'s smallest eigenvalue.
    ``tr(M⁻¹) = ‖L⁻¹‖²_F``; ``L⁻¹`` is found column by column by forward substitution."""
    k = L.shape[0]
    col = np.empty(k)
    total = 0.0
    for j in range(k):
        for i in range(k):
            if i < j:
                col[i] = 0.0
                continue
            s = 1.0 if i == j else 0.0
            for p in range(j, i):
                s -= L[i, p] * col[p]
            col[i] = s / L[i, i]
            total += col[i] * col[i]
    return 1.0 / total


@njit
def wls_kernel(ref, w_inv, A, b, eps, max_damping):
    """The unchecked solve: ``(x, ‖A x − b‖∞, λ²)`` (the 1 kHz path calls this directly).

    With ``M = A W⁻¹ Aᵀ = L Lᵀ`` (Cholesky), conditioning is checked cheaply and
    exactly: ``λ_min ≥ 1 / tr(M⁻¹)``; only when that bound falls below ``eps`` (or the
    factorisation fails) is the exact smallest eigenvalue computed for the damping."""
    k, n = A.shape
    AW = np.empty((k, n))  # A W⁻¹ (W diagonal)
    for i in range(k):
        for j in range(n):
            AW[i, j] = A[i, j] * w_inv[j]
    M = np.empty((k, k))
    for i in range(k):
        for j in range(i + 1):
            s = 0.0
            for p in range(n):
                s += AW[i, p] * A[j, p]
            M[i, j] = s
            M[j, i] = s
    rhs = np.empty(k)
    for i in range(k):
        s = b[i]
        for p in range(n):
            s -= A[i, p] * ref[p]
        rhs[i] = s
    L = np.empty((k, k))
    y = np.empty(k)
    lam = 0.0
    ok = _cholesky(M, L)
    if not ok and not np.isfinite(M).all():  # NaN/inf in: NaN out, as NumPy would give
        x = np.full(n, np.nan)
        return x, np.nan, max_damping
    if not ok or _inverse_trace_bound(L) < eps:
        lam = sr_damping(np.linalg.eigvalsh(M)[0], eps, max_damping)
        if lam > 0.0 or not ok:
            Md = M.copy()
            for i in range(k):
                Md[i, i] += max(lam, 1e-300)
            ok = _cholesky(Md, L)
            if not ok:  # still not positive definite (λ² tiny): least squares
                y[:] = np.linalg.lstsq(Md, rhs)[0]
    if ok:
        _cholesky_solve(L, rhs, y)
    x = ref.copy()
    for i in range(k):
        for p in range(n):
            x[p] += y[i] * AW[i, p]
    residual = 0.0
    for i in range(k):
        s = -b[i]
        for p in range(n):
            s += A[i, p] * x[p]
        a = abs(s)
        if a > residual or a != a:  # NaN propagates
            residual = a
    return x, residual, lam
