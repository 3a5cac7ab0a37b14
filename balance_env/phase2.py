"""Phase 2: whole-body cooperative motion through the COG Jacobian (eqs. 28–33).

    minimise ½ (Δᶜᵐᵈθ − Δθ)ᵀ W (Δᶜᵐᵈθ − Δθ)
    subject to  J_G Δθ = Δx_G  (COG, relative to the support sole)
                J_C Δθ = c     (the other sole's pose relative to the support sole)
    ʳᵉᶠθ_{i+1} = θ_i + Δθ,     Δᶜᵐᵈθ = ᶜᵐᵈθ_{i+1} − θ_i

solved in closed form by :func:`balance_env.wls.wls_kernel` (the solve behind
:func:`balance_env.wls.constrained_wls`).

* **Split of the tick.** MuJoCo computes the kinematics and the raw Jacobians of
  ``θ_i`` on the controller's own model (:meth:`WholeBodySolver._jacobians`); one
  compiled call (Numba) then assembles ``J_U`` and ``u``, solves, and repeats the solve
  for the joint limits.  The NumPy-level cost of a tick is a handful of calls.

* **Joint choice.** Only the ``joints`` given take part; every other joint follows the
  pattern (``Δθ = Δᶜᵐᵈθ``), its contribution moved to the right-hand side.
* **Task constraint with drift correction.** ``c`` is the whole remaining error of the
  other sole's pose against the pattern's (one Gauss–Newton step per tick), so the
  relative pose error never accumulates: in double support the feet keep the pattern's
  relation, in single support the swing foot follows its trajectory.
* **Joint limits.** A position servo clamps its target to its range, which would
  silently break the constraint.  The solve is repeated with every joint whose
  solution leaves ``[lower + margin, upper − margin]`` frozen at that bound, until
  none does: the returned ``ʳᵉᶠθ`` never asks for an angle a servo will clamp.
* **Singular poses.** The inner matrix is damped in the singularity-robust way; the
  constraint residual is reported.

Base of integration ``θ_i``: the last **referential** angles (what the servos were
told), not the measured ones.  A position servo under load sits a little away from its
target (``τ/k_p``); re-basing on the measured angle every tick would move the target to
where the joint sagged and integrate the sag tick after tick.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from ._jit import BoundViews, njit
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .kinematics import _side as _side_index
from .kinematics import forward_kinematics, rotation_error_kernel
from .pattern import FootTargets
from .robot_spec import RobotSpec
from .wls import wls_kernel

__all__ = ["Phase2Result", "WholeBodySolver"]

class Phase2Result(NamedTuple):
    theta_ref: np.ndarray
    """ʳᵉᶠθ_{i+1} (n,)."""
    residual: float
    """‖J_U Δθ − u‖∞ of the final solve (0 to rounding unless damped or infeasible)."""
    limited: np.ndarray
    """Joint indices frozen at a limit this tick."""
    com_kin: np.ndarray
    """COG of θ_i in the world, with the support sole at its target pose."""
    damping: float


class WholeBodySolver(BoundViews):
    """Phase-2 solver on the controller's nominal model of ``spec``.

    Args:
        spec: the robot.
        joints: indices (``spec.joint_names`` order) of the joints that take part.
        weights: the diagonal of ``W`` (n,), all positive; only the entries of
            ``joints`` matter.
        limit_margin: how far inside its limits (rad) a solved joint must stay.
        foot_gain: fraction of the other sole's pose error corrected per tick.
        model: the nominal model (default: ``spec.nominal_model``).
    """

    def __init__(
        self,
        spec: RobotSpec,
        joints: np.ndarray | None = None,
        weights: np.ndarray | None = None,
        *,
        limit_margin: float = np.deg2rad(1.0),
        foot_gain: float = 1.0,
        model: mujoco.MjModel | None = None,
        eps: float = 1e-7,
        max_damping: float = 1e-6,
    ):
        self.spec = spec
        self.model = model if model is not None else spec.nominal_model
        self.data = mujoco.MjData(self.model)
        nv = self.model.nv
        self._P = np.zeros((9, nv))
        self._Q = np.zeros((9, nv))
        self._scratch = np.zeros((3, nv))
        n = spec.n_joints
        self.joints = np.arange(n) if joints is None else np.asarray(joints, dtype=int)
        if self.joints.size == 0 or np.any(self.joints < 0) or np.any(self.joints >= n):
            raise BalanceEnvValueError(f"joints must be a non-empty subset of 0..{n - 1}, got {joints!r}")
        self.set_weights(np.ones(n) if weights is None else weights)
        self.lo = spec.lower + limit_margin
        self.hi = spec.upper - limit_margin
        self.foot_gain = float(foot_gain)
        self.eps, self.max_damping = eps, max_damping
        self._fq = spec.free_qpos_adr
        self.data.qpos[:] = spec.stand_qpos
        self.data.qpos[self._fq: self._fq + 7] = [0, 0, 0, 1, 0, 0, 0]
        self._dof = np.ascontiguousarray(spec.dof_adr, dtype=np.int64)
        self._free = np.zeros(n, dtype=bool)
        self._free[self.joints] = True
        self._qadr = spec.index_cache.qpos
        self.A = np.empty((9, n))
        self.b = np.empty(9)
        self._bind()

    _VIEWS = ("_mj_args", "_kernel_args")

    def _bind(self) -> None:
        """Views into the buffers, made once (MjData's arrays never move): per support
        side k, the arguments of the MuJoCo calls and of the compiled system build."""
        spec, data, P, Q = self.spec, self.data, self._P, self._Q
        x_g = data.subtree_com[spec.root_body_id]
        other = [spec.sole_site_ids[1 - k] for k in (0, 1)]
        self._mj_args = [(P[0:3], P[3:6], P[6:9], Q[0:3], Q[6:9], Q[3:6], x_g, data.site_xpos[other[k]], other[k],
                          spec.foot_body_ids[k]) for k in (0, 1)]
        self._kernel_args = [(P, Q, self._dof, x_g, data.site_xpos, data.site_xmat, spec.sole_site_ids[k],
                              spec.sole_site_ids[1 - k]) for k in (0, 1)]

    def set_weights(self, weights: np.ndarray) -> None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (self.spec.n_joints,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise BalanceEnvValueError(f"weights must be {self.spec.n_joints} finite positive numbers, got {weights!r}")
        self.w_inv = 1.0 / w

    def _jacobians(self, theta: np.ndarray, k: int) -> None:
        """Kinematics of ``theta`` and the raw Jacobians (MuJoCo's part of the tick)."""
        model, data = self.model, self.data
        P_com, P_o, P_or, Q_com, Q_comr, Q_o, x_g, p_o, so, fb = self._mj_args[k]
        data.qpos[self._qadr] = theta
        forward_kinematics(model, data)
        mujoco.mj_jacSubtreeCom(model, data, P_com, self.spec.root_body_id)
        mujoco.mj_jacSite(model, data, P_o, P_or, so)
        mujoco.mj_jac(model, data, Q_com, Q_comr, x_g, fb)
        mujoco.mj_jac(model, data, Q_o, self._scratch, p_o, fb)

    def constraint_system(
        self,
        theta: np.ndarray,
        dx_com: np.ndarray,
        support: str,
        feet: FootTargets,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(J_U, u, com_kin)`` at ``theta`` with the support sole at its target pose.

        ``J_U`` (9, n) = [J_G; J_rel] and ``u`` = [Δx_G; c] are expressed in the frame
        of the controller's model data (floating base at the origin); the solution Δθ
        does not depend on the frame.  ``com_kin`` is the world COG of ``theta``.

        ``J_G = J_com − J_F(x_G)``, where ``J_F(x_G)`` is the Jacobian of the point of
        the support sole's body that coincides with the COG: the same as
        ``J_com − J_F + [x_G − p_F]× J_Fω``, in one MuJoCo call.  (Views of buffers
        reused by the next call.)"""
        k = _side_index(support)
        feet, (dx_com,) = _as_feet(feet), _as_arrays(dx_com)  # (an inspection call: not the 1 kHz path)
        if dx_com.shape != (3,):
            raise BalanceEnvValueError(f"dx_com must have shape (3,), got {dx_com.shape}")
        self._jacobians(theta, k)
        com_kin = _build_system(*self._kernel_args[k], feet.pos, feet.rot, k, dx_com, self.foot_gain, self.A, self.b)
        return self.A, self.b, com_kin

    def solve(
        self,
        theta: np.ndarray,
        theta_cmd_next: np.ndarray,
        dx_com: np.ndarray,
        support: str,
        feet: FootTargets,
    ) -> Phase2Result:
        """``ʳᵉᶠθ_{i+1}`` from base ``theta`` (θ_i), the pattern's next angles, the
        referential COG displacement, the support side and the pattern's sole poses."""
        k = _side_index(support)
        try:  # the compiled code checks neither shapes nor dtypes: check them here, cheaply
            ok = (theta.shape == theta_cmd_next.shape == self.lo.shape and dx_com.shape == (3,)
                  and feet.pos.shape == (2, 3) and feet.rot.shape == (2, 3, 3)
                  and theta.dtype == theta_cmd_next.dtype == dx_com.dtype == feet.pos.dtype == feet.rot.dtype
                  == np.float64)
        except AttributeError:
            ok = False
        if not ok:
            feet = _as_feet(feet)
            dx_com, theta, theta_cmd_next = _as_arrays(dx_com, theta, theta_cmd_next)
            n = self.lo.shape
            if theta.shape != n or theta_cmd_next.shape != n or dx_com.shape != (3,):
                raise BalanceEnvValueError(f"need theta and theta_cmd_next of shape {n} and dx_com of shape (3,), got "
                                           f"{theta.shape}, {theta_cmd_next.shape} and {dx_com.shape}")
        self._jacobians(theta, k)
        out = _solve_kernel(*self._kernel_args[k], feet.pos, feet.rot, k, dx_com, self.foot_gain, self.A, self.b,
                            theta, theta_cmd_next, self.w_inv, self.lo, self.hi, self._free, self.eps, self.max_damping)
        return Phase2Result(*out)


def _as_arrays(*values) -> tuple[np.ndarray, ...]:
    out = []
    for v in values:
        try:
            out.append(np.ascontiguousarray(v, dtype=float))
        except (TypeError, ValueError) as exc:
            raise BalanceEnvTypeError(f"expected an array of numbers (float64-convertible), got {v!r}") from exc
    return tuple(out)


def _as_feet(feet) -> FootTargets:
    pos, rot = _as_arrays(feet[0], feet[1])
    if pos.shape != (2, 3) or rot.shape != (2, 3, 3):
        raise BalanceEnvValueError(f"feet must be positions (2, 3) and rotations (2, 3, 3), "
                                   f"got {pos.shape} and {rot.shape}")
    return FootTargets(pos, rot)


@njit
def _build_system(P, Q, dof, x_g, site_xpos, site_xmat, sf, so, feet_pos, feet_rot, k, dx_com, foot_gain, A, b):
    """Fill ``A`` = J_U and ``b`` = u; return the world COG ``com_kin`` (see
    :meth:`WholeBodySolver.constraint_system`)."""
    for i in range(9):
        for j in range(dof.size):
            A[i, j] = P[i, dof[j]] - Q[i, dof[j]]
    # world <- model-data frame: the map that puts the support sole at its target
    Rf = site_xmat[sf]
    Ft = feet_rot[k]
    RtT = np.empty((3, 3))  # (R_fw R_fᵀ)ᵀ = R_f R_targetᵀ
    for i in range(3):
        for j in range(3):
            RtT[i, j] = Rf[3 * i] * Ft[j, 0] + Rf[3 * i + 1] * Ft[j, 1] + Rf[3 * i + 2] * Ft[j, 2]
    o = 1 - k
    Ro = np.empty((3, 3))
    Rdes = np.empty((3, 3))
    com_kin = np.empty(3)
    for i in range(3):
        b[i] = RtT[i, 0] * dx_com[0] + RtT[i, 1] * dx_com[1] + RtT[i, 2] * dx_com[2]
        s = 0.0
        for j in range(3):
            s += RtT[i, j] * (feet_pos[o, j] - feet_pos[k, j])
        b[3 + i] = foot_gain * (s - (site_xpos[so, i] - site_xpos[sf, i]))
        for j in range(3):
            Ro[i, j] = site_xmat[so, 3 * i + j]
            Rdes[i, j] = RtT[i, 0] * feet_rot[o, 0, j] + RtT[i, 1] * feet_rot[o, 1, j] + RtT[i, 2] * feet_rot[o, 2, j]
        c = feet_pos[k, i]
        for j in range(3):
            c += RtT[j, i] * (x_g[j] - site_xpos[sf, j])
        com_kin[i] = c
    w = rotation_error_kernel(Rdes, Ro)
    for i in range(3):
        b[6 + i] = foot_gain * w[i]
    return com_kin


@njit
def _solve_kernel(P, Q, dof, x_g, site_xpos, site_xmat, sf, so, feet_pos, feet_rot, k, dx_com, foot_gain, A, b,
                  theta, theta_cmd_next, w_inv, lo, hi, free0, eps, max_damping):
    """The constraint system, then the solve with joints frozen at their limits until
    none leaves them: ``(ʳᵉᶠθ, residual, limited joints, com_kin, λ²)``."""
    com_kin = _build_system(P, Q, dof, x_g, site_xpos, site_xmat, sf, so, feet_pos, feet_rot, k, dx_com, foot_gain,
                            A, b)
    n = theta.size
    m = A.shape[0]
    # joints outside the set follow the (limit-clamped) pattern
    dtheta = np.empty(n)
    for j in range(n):
        dtheta[j] = min(max(theta_cmd_next[j], lo[j]), hi[j]) - theta[j]
    free = free0.copy()
    limited = np.zeros(n, dtype=np.bool_)
    residual, lam = 0.0, 0.0
    for _ in range(n + 1):
        nf = 0
        for j in range(n):
            if free[j]:
                nf += 1
        if nf == 0:
            residual = 0.0
            for i in range(m):
                s = -b[i]
                for j in range(n):
                    s += A[i, j] * dtheta[j]
                if abs(s) > residual or s != s:  # NaN propagates
                    residual = abs(s)
            break
        idx = np.empty(nf, dtype=np.int64)
        c = 0
        for j in range(n):
            if free[j]:
                idx[c] = j
                c += 1
        Ai = np.empty((m, nf))
        rhs = b.copy()
        for i in range(m):
            for j in range(n):
                if not free[j]:
                    rhs[i] -= A[i, j] * dtheta[j]
            for c in range(nf):
                Ai[i, c] = A[i, idx[c]]
        x, residual, lam = wls_kernel(dtheta[idx], w_inv[idx], Ai, rhs, eps, max_damping)
        violated = False
        for c in range(nf):
            j = idx[c]
            v = theta[j] + x[c]
            if v > hi[j]:
                dtheta[j] = hi[j] - theta[j]
            elif v < lo[j]:
                dtheta[j] = lo[j] - theta[j]
            else:
                continue
            free[j] = False
            limited[j] = True
            violated = True
        if not violated:
            for c in range(nf):
                dtheta[idx[c]] = x[c]
            break
    new = theta + dtheta
    return new, residual, np.flatnonzero(limited), com_kin, lam
