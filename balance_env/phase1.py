"""Phase 1: the referential COG displacement (the paper's eqs. 12–14, 17–19).

Per tick ``i`` and per horizontal axis (method.md §2)::

    Δx_{i+1} = Δx_i + ζ_i (x_i − ᶜᵐᵈx_{Z,i}) Δt² + K Δᶜᵐᵈx_i + D Δ²ᶜᵐᵈx_i
    ζ_i = ᶜᵐᵈf_{z,i} / (m (z_i − ᶜᵐᵈz_{Z,i}))

and vertically ``Δz_{i+1} = Δz_i + (ᶜᵐᵈf_z/m − g) Δt² + K_z Δᶜᵐᵈz + D_z Δ²ᶜᵐᵈz``,
where ``Δᶜᵐᵈx_i = ᶜᵐᵈx_i − x_i`` is the COG error and ``Δ²ᶜᵐᵈx_i`` its change over the
tick.  The same law reads as a shifted referential ZMP and vertical force::

    ʳᵉᶠx_Z = ᶜᵐᵈx_Z − (K Δᶜᵐᵈx + D Δ²ᶜᵐᵈx) / (ζ Δt²)
    ʳᵉᶠf_z = ᶜᵐᵈf_z + m (K_z Δᶜᵐᵈz + D_z Δ²ᶜᵐᵈz) / Δt²

**How measurement enters (a design decision, method.md §7).**  ``x_i`` (in the pendulum
and PD terms) is the measured COG: a push reaches the controller through it.  The
carried displacement ``Δx_i`` is, by default, the *referential* displacement this object
output at the previous tick (``velocity_source="reference"``), not the measured COG
displacement.  With position servos the measured displacement lags the referential one;
feeding it back closes a positive loop through the servo lag that carries velocity
forward and diverges (``velocity_source="measured"`` keeps that variant for tests and
comparison).  With the referential carry, the loop is, in continuous form,
``ẍ = ζ (x − x_Z) + k_p e + k_d ė`` with the robot's COG following the referential COG
through stiff servos: stable iff ``k_p > ζ`` and ``k_d > 0`` (``K = k_p Δt²``,
``D = k_d Δt``).  That stiff-servo assumption is what soft servos break: the derivative
term then acts on the servos' own transient and pumps their mode
(docs/diagnosis.md §2 and §5); :class:`balance_env.balancer.BalancerConfig`'s
``tracking_filter`` conditions the COG given to this object (this law is unchanged).

**Clamped variant.**  With ``clamp=True`` the referential ZMP is clamped to the support
polygon (shrunk by ``zmp_margin``) and ``ʳᵉᶠf_z`` to at least ``fz_min_ratio·m g``;
the displacement is then recomputed from the clamped values.  The unclamped law is the
paper's (the reference "pure method").
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from ._jit import njit
from .constants import G, tick_or
from .errors import BalanceEnvValueError
from .support import ConvexPolygon, clamp_to_polygon_v0

__all__ = ["PendulumGains", "Phase1Output", "ReferentialCOG"]


@dataclasses.dataclass(frozen=True)
class PendulumGains:
    """Continuous-time PD gains per axis (x, y, z): ``k_p`` (s⁻²) and ``k_d`` (s⁻¹).
    The paper's discrete gains are ``K = k_p Δt²`` and ``D = k_d Δt``."""

    kp: tuple[float, float, float]
    kd: tuple[float, float, float]

    def __post_init__(self):
        for name in ("kp", "kd"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise BalanceEnvValueError(f"{name} must be 3 finite non-negative gains (x, y, z), "
                                           f"got {getattr(self, name)!r}")

    @classmethod
    def critically_damped(cls, com_height: float, *, ratio: float = 2.0, kz: float = 400.0) -> PendulumGains:
        """Gains for a COG at ``com_height``: ``k_p = ratio·ζ``, error dynamics
        critically damped (``k_d = 2 sqrt(k_p − ζ)``); ``ratio = 2`` makes the
        horizontal law a capture-point law (referential ZMP at ``2·(x + ẋ/ω)`` of the
        error) with a time constant ``1/ω``.  Vertical: ``k_p = kz``, critical ``k_d``."""
        zeta = G / com_height
        kp = ratio * zeta
        kd = 2.0 * np.sqrt(kp - zeta)
        return cls(kp=(kp, kp, kz), kd=(kd, kd, 2.0 * np.sqrt(kz)))

    def discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The paper's ``(K, D)`` at control period ``dt``."""
        return np.asarray(self.kp, dtype=float) * dt * dt, np.asarray(self.kd, dtype=float) * dt

    def scaled(self, kp_scale, kd_scale) -> PendulumGains:
        return PendulumGains(kp=tuple(np.asarray(self.kp) * kp_scale), kd=tuple(np.asarray(self.kd) * kd_scale))


class Phase1Output(NamedTuple):
    dx: np.ndarray
    """Referential COG displacement Δx_{G,i+1} (3,), world frame."""
    zmp_ref: np.ndarray
    """Referential ZMP (3,) (eq. 17–18; z is the commanded ZMP height)."""
    fz_ref: float
    """Referential vertical ground reaction (eq. 19), N."""
    zeta: float
    """ζ_i, s⁻²."""
    clamped: bool
    """Whether the clamp changed the referential ZMP or force this tick."""


class ReferentialCOG:
    """Phase 1 of the balancer for a robot of total mass ``mass``.

    State: the carried displacement ``Δx_i`` and the last COG error.  Call
    :meth:`reset` when the robot is (re)placed, then :meth:`step` once per tick."""

    def __init__(
        self,
        mass: float,
        gains: PendulumGains,
        dt: float | None = None,
        *,
        clamp: bool = False,
        zmp_margin: float = 0.005,
        fz_min_ratio: float = 0.1,
        velocity_source: str = "reference",
        g: float = G,
    ):
        if velocity_source not in ("reference", "measured"):
            raise BalanceEnvValueError(f"velocity_source must be 'reference' or 'measured', got {velocity_source!r}")
        dt = tick_or(dt)
        if not (mass > 0 and dt > 0):
            raise BalanceEnvValueError(f"mass (kg) and dt (s) must be positive, got mass={mass!r}, dt={dt!r}")
        self.mass = float(mass)
        self.dt = float(dt)
        self.g = float(g)
        self.clamp = bool(clamp)
        self.zmp_margin = float(zmp_margin)
        self.fz_min_ratio = float(fz_min_ratio)
        self.velocity_source = velocity_source
        self.set_gains(gains)
        self.dx = np.zeros(3)
        self.err = np.zeros(3)
        self._last_com = np.zeros(3)

    def set_gains(self, gains: PendulumGains) -> None:
        self._base_gains, self._scales = gains, None
        self._kp, self._kd = np.asarray(gains.kp, dtype=float), np.asarray(gains.kd, dtype=float)
        self.K, self.D = gains.discrete(self.dt)

    def scale_gains(self, kp_scale: np.ndarray, kd_scale: np.ndarray) -> None:
        """Use the gains last set, multiplied per axis by ``kp_scale`` and ``kd_scale``
        (3,): the same as ``set_gains(gains.scaled(kp_scale, kd_scale))`` without
        building and checking a :class:`PendulumGains` (an agent does this every step)."""
        kp_scale = np.array(kp_scale, dtype=float)  # copies: later changes by the caller do not leak in
        kd_scale = np.array(kd_scale, dtype=float)
        if kp_scale.shape != (3,) or kd_scale.shape != (3,) or not (
                np.isfinite(kp_scale).all() and np.isfinite(kd_scale).all()
                and (kp_scale >= 0).all() and (kd_scale >= 0).all()):
            raise BalanceEnvValueError(f"gain scales must be 3 finite non-negative numbers each, "
                                       f"got kp_scale={kp_scale!r}, kd_scale={kd_scale!r}")
        self._scales = (kp_scale, kd_scale)
        self.K = self._kp * kp_scale * self.dt * self.dt
        self.D = self._kd * kd_scale * self.dt

    @property
    def gains(self) -> PendulumGains:
        """The gains in use."""
        g = self._base_gains
        return g if self._scales is None else g.scaled(*self._scales)

    def reset(self, com: np.ndarray, com_cmd: np.ndarray, dx: np.ndarray | None = None) -> None:
        """Start from measured COG ``com`` with pattern COG ``com_cmd`` and carried
        displacement ``dx`` (default: at rest)."""
        self.dx = np.zeros(3) if dx is None else np.asarray(dx, dtype=float).copy()
        self.err = np.asarray(com_cmd, dtype=float) - np.asarray(com, dtype=float)
        self._last_com = np.asarray(com, dtype=float).copy()

    def step(
        self,
        com: np.ndarray,
        com_cmd: np.ndarray,
        zmp_cmd: np.ndarray,
        fz_cmd: float,
        polygon: np.ndarray | None = None,
    ) -> Phase1Output:
        """One tick: measured COG ``com``; pattern COG, ZMP and vertical force at
        this tick; the support polygon (needed only when clamping)."""
        try:  # the compiled code does not check shapes
            ok = com.shape == com_cmd.shape == zmp_cmd.shape == (3,)
        except AttributeError:
            ok = False
        if not ok:
            com, com_cmd, zmp_cmd = (np.asarray(v, dtype=float) for v in (com, com_cmd, zmp_cmd))
            if not com.shape == com_cmd.shape == zmp_cmd.shape == (3,):
                raise BalanceEnvValueError(f"com, com_cmd and zmp_cmd must have shape (3,), got {com.shape}, "
                                           f"{com_cmd.shape} and {zmp_cmd.shape}")
        fz_cmd = float(fz_cmd)
        carried = self.dx if self.velocity_source == "reference" else com - self._last_com
        clamped = False
        if not self.clamp:  # the paper's law: one compiled call
            err, zmp_ref, fz_ref, zeta, dx = _free_step(com, com_cmd, zmp_cmd, fz_cmd, self.K, self.D, self.err,
                                                        carried, self.mass, self.g, self.dt)
        else:
            err, zmp_ref, fz_ref, zeta = _reference(com, com_cmd, zmp_cmd, fz_cmd, self.K, self.D, self.err,
                                                    self.mass, self.dt)
            if polygon is None:
                raise BalanceEnvValueError("the clamped phase 1 (clamp=True) needs the support polygon; "
                                           "got polygon=None")
            if isinstance(polygon, ConvexPolygon):
                zc = polygon.clamp_v0(zmp_ref[:2], self.zmp_margin)
            else:
                zc = clamp_to_polygon_v0(polygon, zmp_ref[:2], self.zmp_margin)
            if zc[0] != zmp_ref[0] or zc[1] != zmp_ref[1]:
                zmp_ref[:2] = zc
                clamped = True
            fz_min = self.fz_min_ratio * self.mass * self.g
            if fz_ref < fz_min:
                fz_ref = fz_min
                clamped = True
            dx = _displacement(carried, zeta, com, zmp_ref, fz_ref, self.mass, self.g, self.dt)
        self.dx = dx
        self.err = err
        self._last_com = com.copy()
        return Phase1Output(dx.copy(), zmp_ref, float(fz_ref), float(zeta), clamped)


# The per-tick arithmetic, compiled (Numba): a few dozen scalar operations that cost
# far more as NumPy calls on 3-vectors than as machine code.
@njit
def _reference(com, com_cmd, zmp_cmd, fz_cmd, K, D, err_prev, m, dt):
    """COG error, referential ZMP (eqs. 17–18), ʳᵉᶠf_z (eq. 19) and ζ."""
    dt2 = dt * dt
    err = np.empty(3)
    pd = np.empty(3)
    for i in range(3):
        err[i] = com_cmd[i] - com[i]
        pd[i] = K[i] * err[i] + D[i] * (err[i] - err_prev[i])
    zeta = fz_cmd / (m * max(com[2] - zmp_cmd[2], 1e-3))
    zmp_ref = np.empty(3)
    zmp_ref[0] = zmp_cmd[0] - pd[0] / (zeta * dt2)
    zmp_ref[1] = zmp_cmd[1] - pd[1] / (zeta * dt2)
    zmp_ref[2] = zmp_cmd[2]
    fz_ref = fz_cmd + m * pd[2] / dt2
    return err, zmp_ref, fz_ref, zeta


@njit
def _displacement(carried, zeta, com, zmp_ref, fz_ref, m, g, dt):
    """Δx_{i+1} from the carried displacement and the referential ZMP and force."""
    dt2 = dt * dt
    dx = np.empty(3)
    dx[0] = carried[0] + zeta * (com[0] - zmp_ref[0]) * dt2
    dx[1] = carried[1] + zeta * (com[1] - zmp_ref[1]) * dt2
    dx[2] = carried[2] + (fz_ref / m - g) * dt2
    return dx


@njit
def _free_step(com, com_cmd, zmp_cmd, fz_cmd, K, D, err_prev, carried, m, g, dt):
    """:func:`_reference` then :func:`_displacement` (the unclamped law)."""
    err, zmp_ref, fz_ref, zeta = _reference(com, com_cmd, zmp_cmd, fz_cmd, K, D, err_prev, m, dt)
    return err, zmp_ref, fz_ref, zeta, _displacement(carried, zeta, com, zmp_ref, fz_ref, m, g, dt)
