"""ZMP preview control of the COG on the cart-table model: the third stage of a walk.

:class:`PreviewController` gives the COG that realises a reference ZMP on the
**cart-table model** (Kajita et al., "Biped walking pattern generation by using
preview control of zero-moment point", ICRA 2003).  The robot is a cart of mass ``m`` on
a massless table: the cart runs at the constant COG height ``z_c`` and the table's foot
is the ZMP,

    p = x − (z_c / g) ẍ          (per horizontal axis)

With the COG jerk ``u = x⃛`` as input and the state ``(x, ẋ, ẍ)`` this is a linear
discrete system ``x_{k+1} = A x_k + B u_k``, ``p_k = C x_k``.  Kajita's servo adds the
integral of the ZMP error (Katayama et al. 1985) and minimises
``Σ Q_e e² + Δxᵀ Q_x Δx + R Δu²``; the discrete algebraic Riccati equation gives the
gains, and the known future reference enters through the preview gains:

    u_k = −G_i Σ_{i≤k} (p_i − p^ref_i) − G_x x_k − Σ_{j=1..N} G_d(j) p^ref_{k+j}
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

from .constants import G, tick_or
from .errors import BalanceEnvValueError
from .footsteps import _positive

__all__ = ["G", "PreviewController", "PreviewResult"]


class PreviewResult(NamedTuple):
    """Cart-table trajectories (T, k) for ``k`` independent horizontal axes."""

    com: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    jerk: np.ndarray
    zmp: np.ndarray
    """The cart-table ZMP ``x − (z_c/g) ẍ``."""


@dataclasses.dataclass(frozen=True, eq=False)
class PreviewController:
    """Kajita et al. (2003)'s ZMP preview servo for the cart-table model at period ``dt``.

    Build it with :meth:`design`.  Attributes ``A``, ``B``, ``C`` are the cart-table
    system (state ``(x, ẋ, ẍ)``, jerk input, ZMP output); ``P`` solves the Riccati
    equation of the error-integrating system ``(Ã, B̃)`` (state ``(e, Δx)``);
    ``gain_integral`` (``G_i``), ``gain_state`` (``G_x``, 3) and ``gain_preview``
    (``G_d(1…N)``) are the control law of the module docstring; ``closed_loop`` is
    ``Ã − B̃ [G_i G_x]`` (4, 4)."""

    dt: float
    com_height: float
    horizon: float
    q_e: float
    q_x: float
    r: float
    g: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    P: np.ndarray
    gain_integral: float
    gain_state: np.ndarray
    gain_preview: np.ndarray
    closed_loop: np.ndarray

    @classmethod
    def design(cls, com_height: float, *, dt: float | None = None, horizon: float = 1.6, q_e: float = 1.0,
               q_x: float = 0.0, r: float = 1e-6, g: float = G) -> PreviewController:
        """Solve the Riccati equation (``scipy.linalg.solve_discrete_are``) and the
        preview gains for a COG ``com_height`` above the ground.

        Args:
            com_height: ``z_c`` (m).
            dt: design and output period (s); ``None``: the control tick
                (:data:`balance_env.constants.TICK`).
            horizon: preview length (s); ``N = round(horizon / dt)`` gains.
            q_e: weight of the ZMP error (per tick).
            q_x: weight of the state increment ``Δx`` (all three components).
            r: weight of the jerk increment ``Δu``.
            g: gravity (m/s²); the nominal model's :data:`balance_env.constants.G`.
        """
        dt = tick_or(dt)
        for name, v in (("com_height", com_height), ("dt", dt), ("horizon", horizon), ("q_e", q_e), ("r", r),
                        ("g", g)):
            _positive(name, v)
        if not (math.isfinite(q_x) and q_x >= 0.0):
            raise BalanceEnvValueError(f"q_x must be finite and non-negative, got {q_x!r}")
        n_preview = int(round(horizon / dt))
        if n_preview < 1:
            raise BalanceEnvValueError(f"horizon must be at least one period dt = {dt!r} s, got {horizon!r} s")
        A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        B = np.array([dt ** 3 / 6.0, 0.5 * dt * dt, dt])
        C = np.array([1.0, 0.0, -com_height / g])
        At = np.zeros((4, 4))
        At[0, 0], At[0, 1:], At[1:, 1:] = 1.0, C @ A, A
        Bt = np.concatenate([[C @ B], B])
        Q = np.diag([q_e, q_x, q_x, q_x])
        P = scipy.linalg.solve_discrete_are(At, Bt[:, None], Q, np.array([[r]]))
        S = r + float(Bt @ P @ Bt)
        K = (Bt @ P @ At) / S  # [G_i, G_x]
        Ac = At - np.outer(Bt, K)
        gain_preview = np.empty(n_preview)
        X = -Ac.T @ P[:, 0]  # X(1) = −Ãcᵀ P Ĩ
        gain_preview[0] = -K[0]  # G_d(1) = −G_i
        for j in range(1, n_preview):
            gain_preview[j] = float(Bt @ X) / S
            X = Ac.T @ X
        for arr in (A, B, C, P, K, Ac, gain_preview):
            arr.setflags(write=False)
        return cls(dt=float(dt), com_height=float(com_height), horizon=float(horizon), q_e=float(q_e),
                   q_x=float(q_x), r=float(r), g=float(g), A=A, B=B, C=C, P=P, gain_integral=float(K[0]),
                   gain_state=K[1:], gain_preview=gain_preview, closed_loop=Ac)

    @property
    def spectral_radius(self) -> float:
        """Largest eigenvalue modulus of :attr:`closed_loop` (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop))))

    def track(self, zmp_ref: np.ndarray, com0: np.ndarray | None = None) -> PreviewResult:
        """The COG that makes the cart-table ZMP follow ``zmp_ref`` (T,) or (T, k).

        The cart starts at rest at ``com0`` (default: ``zmp_ref[0]``); past its end the
        reference is held at its last value for the preview.  The law runs in
        deviations from ``zmp_ref[0]`` (the incremental form summed from rest, so the
        integral action sees no offset)."""
        ref = np.asarray(zmp_ref, dtype=float)
        squeeze = ref.ndim == 1
        ref = ref[:, None] if squeeze else ref
        if ref.ndim != 2 or len(ref) == 0 or not np.all(np.isfinite(ref)):
            raise BalanceEnvValueError(f"zmp_ref must be a finite non-empty (T,) or (T, k) array, "
                                       f"got shape {np.shape(zmp_ref)}"
                                       + ("" if np.all(np.isfinite(ref)) else " with non-finite values"))
        origin = ref[0].copy()
        T, N = len(ref), len(self.gain_preview)
        padded = np.vstack([ref, np.repeat(ref[-1:], N, axis=0)]) - origin
        feedforward = np.stack([np.correlate(padded[1:, a], self.gain_preview, mode="valid")
                                for a in range(ref.shape[1])], axis=1)
        x = np.zeros((3, ref.shape[1]))
        if com0 is not None:
            x[0] = np.asarray(com0, dtype=float) - origin
        states = np.empty((T, 3, ref.shape[1]))
        jerk = np.empty((T, ref.shape[1]))
        e_sum = np.zeros(ref.shape[1])
        A, B, C, gi, gx = self.A, self.B, self.C, self.gain_integral, self.gain_state
        for k in range(T):
            e_sum += C @ x - padded[k]
            u = -gi * e_sum - gx @ x - feedforward[k]
            states[k], jerk[k] = x, u
            x = A @ x + np.outer(B, u)
        com, vel, acc = states[:, 0] + origin, states[:, 1], states[:, 2]
        zmp = com - (self.com_height / self.g) * acc
        out = PreviewResult(com, vel, acc, jerk, zmp)
        return PreviewResult(*(a[:, 0] for a in out)) if squeeze else out
