"""Phase 2: whole-body cooperative motion through the COG Jacobian (eqs. 28–33).

    minimise ½ (Δᶜᵐᵈθ − Δθ)ᵀ W (Δᶜᵐᵈθ − Δθ)
    subject to  J_G Δθ = Δx_G  (COG, relative to the support sole)
                J_C Δθ = c     (the other sole's pose relative to the support sole)
    ʳᵉᶠθ_{i+1} = θ_i + Δθ,     Δᶜᵐᵈθ = ᶜᵐᵈθ_{i+1} − θ_i

solved in closed form by :func:`balance_env.wls.constrained_wls`.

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

from .kinematics import forward_kinematics, rotation_error
from .robot import RobotSpec
from .wls import _solve

__all__ = ["Phase2Result", "WholeBodySolver", "FootTargets"]

_NONE = np.zeros(0, dtype=int)
_NONE.setflags(write=False)


class FootTargets(NamedTuple):
    """World poses of the (right, left) soles the pattern wants: positions (2, 3) and
    rotation matrices (2, 3, 3)."""

    pos: np.ndarray
    rot: np.ndarray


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


class WholeBodySolver:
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
            raise ValueError(f"joints must be a non-empty subset of 0..{n - 1}, got {joints!r}")
        self.set_weights(np.ones(n) if weights is None else weights)
        self.lo = spec.lower + limit_margin
        self.hi = spec.upper - limit_margin
        self.foot_gain = float(foot_gain)
        self.eps, self.max_damping = eps, max_damping
        fj = self.model.body_jntadr[spec.trunk_body_id]
        self._fq = int(self.model.jnt_qposadr[fj])
        self.data.qpos[:] = spec.stand_qpos
        self.data.qpos[self._fq: self._fq + 7] = [0, 0, 0, 1, 0, 0, 0]
        d = spec.dof_adr
        contiguous = bool(np.all(np.diff(d) == 1))
        self._dof = slice(int(d[0]), int(d[-1]) + 1) if contiguous else d
        self._free = np.zeros(n, dtype=bool)
        self._free[self.joints] = True
        self._all_free = bool(self._free.all())
        self._qadr = spec.qpos_adr
        self.A = np.empty((9, n))
        self.b = np.empty(9)

    def set_weights(self, weights: np.ndarray) -> None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (self.spec.n_joints,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError(f"weights must be {self.spec.n_joints} finite positive numbers, got {weights!r}")
        self.w_inv = 1.0 / w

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
        ``J_com − J_F + [x_G − p_F]× J_Fω``, in one MuJoCo call."""
        spec, model, data = self.spec, self.model, self.data
        if support == "right":
            k = 0
        elif support == "left":
            k = 1
        else:
            raise ValueError(f"support must be 'right' or 'left', got {support!r}")
        data.qpos[self._qadr] = theta
        forward_kinematics(model, data)
        sf, so = spec.sole_site_ids[k], spec.sole_site_ids[1 - k]
        fb = spec.foot_body_ids[k]
        P, Q = self._P, self._Q
        x_g = data.subtree_com[spec.root_body_id]
        p_o = data.site_xpos[so]
        p_f = data.site_xpos[sf]
        mujoco.mj_jacSubtreeCom(model, data, P[0:3], spec.root_body_id)
        mujoco.mj_jacSite(model, data, P[3:6], P[6:9], so)
        mujoco.mj_jac(model, data, Q[0:3], Q[6:9], x_g, fb)
        mujoco.mj_jac(model, data, Q[3:6], self._scratch, p_o, fb)
        np.subtract(P[:, self._dof], Q[:, self._dof], out=self.A)
        # world <- model-data frame: the map that puts the support sole at its target
        R_f = data.site_xmat[sf].reshape(3, 3)
        R_tT = R_f @ feet.rot[k].T  # (R_fw R_fᵀ)ᵀ
        b = self.b
        b[0:3] = R_tT @ dx_com
        b[3:6] = self.foot_gain * (R_tT @ (feet.pos[1 - k] - feet.pos[k]) - (p_o - p_f))
        b[6:9] = self.foot_gain * rotation_error(R_tT @ feet.rot[1 - k], data.site_xmat[so].reshape(3, 3))
        com_kin = feet.pos[k] + R_tT.T @ (x_g - p_f)
        return self.A, b, com_kin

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
        A, b, com_kin = self.constraint_system(theta, dx_com, support, feet)
        lo, hi = self.lo, self.hi
        target = np.minimum(np.maximum(theta_cmd_next, lo), hi)
        dtheta = target - theta  # joints outside the set follow the (limit-clamped) pattern
        if self._all_free:  # the common case, without index bookkeeping
            res = _solve(dtheta, self.w_inv, A, b, self.eps, self.max_damping)
            new = theta + res.x
            if not ((new > hi).any() or (new < lo).any()):
                return Phase2Result(new, res.residual, _NONE, com_kin, res.damping)
        free = self._free.copy()
        limited: list[int] = []
        residual, lam = 0.0, 0.0
        for _ in range(self.spec.n_joints + 1):
            idx = np.flatnonzero(free)
            if idx.size == 0:
                residual = float(np.max(np.abs(A @ dtheta - b)))
                break
            if idx.size == free.size:
                rhs, Ai = b, A
            else:
                fixed = ~free
                rhs = b - A[:, fixed] @ dtheta[fixed]
                Ai = A[:, idx]
            res = _solve(dtheta[idx], self.w_inv[idx], Ai, rhs, self.eps, self.max_damping)
            new = theta[idx] + res.x
            high, low = new > hi[idx], new < lo[idx]
            residual, lam = res.residual, res.damping
            if not (high.any() or low.any()):
                dtheta[idx] = res.x
                break
            for j in idx[high]:
                dtheta[j] = hi[j] - theta[j]
                free[j] = False
                limited.append(int(j))
            for j in idx[low]:
                dtheta[j] = lo[j] - theta[j]
                free[j] = False
                limited.append(int(j))
        return Phase2Result(theta + dtheta, residual, np.array(sorted(limited), dtype=int), com_kin, lam)
