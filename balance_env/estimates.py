"""The balancer's COG estimate as a sequence of stages, and its output stage on the targets.

Each tick phase 1 of :class:`balance_env.balancer.Balancer` sees one COG.  That COG is the
measured one passed through a short sequence of **COG stages**, each one concept with its
own state, ``reset`` and ``step``; the joint targets phase 2 returns pass through the
**output stages**.  :func:`balance_env.balancer.build_stages` makes both from a
:class:`~balance_env.balancer.BalancerConfig` (its fields are the recipe), always in this
order (a stage is left out where its field is off):

1. :class:`ZMPObserver` (``zmp_correction``, ``zmp_correction_limit``), in the world,
   where the ZMP is measured;
2. :class:`SoleFrame` (``com_frame="support_sole"``): from the world to the support sole
   at its pattern pose;
3. :class:`RelativeHeight` (``vertical="relative"``), in phase 1's frame;

   (here the contact guard, ``contact_guard``, looks: its guarded step takes the COG of
   stages 1–3)

4. :class:`TrackingFilter` (``tracking_filter``, ``tracking_tolerance``), in phase 1's
   frame;

and the output stage :class:`ServoDamping` (``servo_damping``) on the joint targets.

Why this order: the observer's cart-table relation holds where the ZMP is measured, in
the world, so it corrects the sensed COG before the sole frame moves it; the sole frame
then places the corrected COG where the COG Jacobian assumes the support sole is; the
height bias is found at reset in that frame and removed in it; the tracking filter
compares with the kinematic COG of the balancer's own ʳᵉᶠθ, which is in that frame
too, and runs only on the ticks the balancer's own law runs (it is *after the guard*: on
a guarded tick it is not stepped, and it forgets its carried kinematics).

**The array contract.**  A stage's ``step(com, meas, now, polygon)`` returns the COG it
passes on: the array it was given, changed in place (a stage with ``writes_input``), or
a new one (``returns_new``).  The balancer hands the first stage a copy of the
measurement's COG only where a stage writes in place before any stage has made a new
array, so the measurement is never written and no array is copied that need not be.
The arithmetic of every stage is that of the balancer's law, operation for operation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._jit import njit
from .constants import G, tick_or
from .options import real
from .pattern import PatternSample
from .sensing import ZMPOffsetObserver
from .sensors import Measurement
from .support import ConvexPolygon

__all__ = ["CogStage", "OutputStage", "ZMPObserver", "SoleFrame", "RelativeHeight", "TrackingFilter",
           "ServoDamping", "OBSERVER_MARGIN", "needs_copy"]

#: How far inside the support polygon (m) the measured ZMP must be for the ZMP observer
#: to learn from a tick (at the edge the sole tips and the cart-table relation fails).
OBSERVER_MARGIN = 0.005


class CogStage:
    """One step of the COG estimate (module docstring).

    Class attributes: ``writes_input`` (``step`` changes the array it is given),
    ``returns_new`` (``step`` returns a new array), ``after_guard`` (stepped only on the
    ticks the contact guard does not hold; such stages come after every other)."""

    writes_input = False
    returns_new = False
    after_guard = False

    def reset(self, com: np.ndarray, meas: Measurement, sample: PatternSample) -> np.ndarray:
        """Start an episode from ``meas`` (``com``: the COG the earlier stages pass on at
        reset, under the array contract); returns what this stage passes on at reset,
        learning nothing."""
        return com

    def step(self, com: np.ndarray, meas: Measurement, now: PatternSample,
             polygon: ConvexPolygon | None) -> np.ndarray:
        """This tick's COG from the earlier stages' ``com`` (``polygon``: the pattern's
        support polygon, where the balancer needs it)."""
        raise NotImplementedError

    def hold(self) -> None:
        """The contact guard holds the motion this tick (the balancer's law does not run)."""

    def solved(self, com_kin: np.ndarray, dx: np.ndarray) -> None:
        """Phase 2 has solved the tick: ``com_kin`` the kinematic COG of ʳᵉᶠθ_i, ``dx``
        the COG displacement it realised."""


class OutputStage:
    """One step on the joint targets sent to the servos (not on the balancer's ʳᵉᶠθ)."""

    def targets(self, theta: np.ndarray, prev: np.ndarray, meas: Measurement) -> np.ndarray:
        """The targets from ``theta`` (this tick's), ``prev`` (ʳᵉᶠθ_i) and ``meas``."""
        raise NotImplementedError


def needs_copy(stages) -> bool:
    """Whether the COG given to ``stages`` must be a copy of the measurement's: some stage
    writes its input before any stage has returned a new array."""
    for stage in stages:
        if stage.writes_input:
            return True
        if stage.returns_new:
            return False
    return False


class ZMPObserver(CogStage):
    """The pattern-aware ZMP observer (``BalancerConfig.zmp_correction``): the horizontal
    COG plus an offset ``ô`` corrected by the cart-table innovation
    ``ν = x_Z,measured − (x_G + ô − (z_G − z_Z) ẍ_G / g)``, ``ô += Δt/τ ν``, on ticks where
    the soles carry ``min_force`` (N) or more and the measured ZMP lies
    :data:`OBSERVER_MARGIN` inside the support polygon; ``ẍ_G`` is the change of the
    sensed COG velocity over the tick.  ``limit`` (m, 0: none) keeps ``ô`` within that
    radius (``zmp_correction_limit``).  A tick held by the contact guard restarts the
    acceleration (the next tick only records the velocity)."""

    writes_input = True

    def __init__(self, tau: float, limit: float = 0.0, *, min_force: float, dt: float | None = None):
        self.filter = ZMPOffsetObserver(tau)
        self.limit = real(limit, "zmp_correction_limit", lo=0.0, unit="m")
        self.min_force = float(min_force)
        self._dt = float(tick_or(dt))
        self._last_vel: np.ndarray | None = None

    @property
    def offset(self) -> np.ndarray:
        """The learnt horizontal offset ``ô`` (2,), m."""
        return self.filter.offset

    def reset(self, com, meas, sample):
        self.filter.reset()
        self._last_vel = None
        com[:2] += self.filter.offset
        return com

    def step(self, com, meas, now, polygon):
        vel = np.asarray(meas.com_vel, dtype=float)
        obs = self.filter
        if self._last_vel is not None:
            loaded = float(meas.sole_force[0] + meas.sole_force[1]) >= self.min_force
            if loaded and np.isfinite(meas.zmp[0]) and polygon.margin(meas.zmp) > OBSERVER_MARGIN:
                # cart-table: x_Z = x_G - (z_G - z_Z) ẍ_G / g, with ẍ_G from the sensed COG velocity
                acc = (vel[:2] - self._last_vel[:2]) / self._dt
                h = float(com[2] - meas.zmp[2])
                expected = com[:2] + obs.offset - (h / G) * acc
                obs.correct(np.asarray(meas.zmp[:2]) - expected, self._dt)
                if self.limit > 0.0:
                    norm = float(np.hypot(obs.offset[0], obs.offset[1]))
                    if norm > self.limit:
                        obs.offset = obs.offset * (self.limit / norm)
        self._last_vel = vel.copy()
        com[:2] += obs.offset
        return com

    def hold(self) -> None:
        self._last_vel = None


class SoleFrame(CogStage):
    """The COG relative to the actual support sole, placed at the sole's pattern pose
    (``com_frame="support_sole"``): the fixed-foot frame the COG Jacobian assumes,
    ``p* + R* Rᵀ (x − p)`` with (p, R) the support sole's measured pose and (p*, R*) its
    pattern pose.  The support sole is the pattern's (``PatternSample.support_foot``)."""

    returns_new = True

    def reset(self, com, meas, sample):
        return self.step(com, meas, sample, None)

    def step(self, com, meas, now, polygon):
        return _in_sole_frame(com, meas.sole_pos, meas.sole_rot, now.feet.pos, now.feet.rot,
                              0 if now.support_foot == "right" else 1)


class RelativeHeight(CogStage):
    """The COG height relative to the offset found at reset (``vertical="relative"``):
    the difference between the COG the earlier stages pass on at reset and the
    pattern's is the model's error, kept as a bias ``b``, and phase 1 sees ``z − b``, so
    only changes of height are fed back."""

    writes_input = True

    def __init__(self):
        self.bias = 0.0

    def reset(self, com, meas, sample):
        self.bias = float(com[2] - sample.com[2])
        com[2] -= self.bias
        return com

    def step(self, com, meas, now, polygon):
        com[2] -= self.bias
        return com

    def unbiased(self, com: np.ndarray) -> np.ndarray:
        """A copy of ``com`` with the bias taken off its height (phase 1's start)."""
        out = np.array(com, dtype=float)
        out[2] -= self.bias
        return out


class TrackingFilter(CogStage):
    """The servo-tracking filter (``BalancerConfig.tracking_filter``): the kinematic COG
    ``x_kin`` of the balancer's own ʳᵉᶠθ_i plus the deviation of the sensed COG from it
    low-passed with time constant ``tau``, ``d̂ += Δt/τ (x − x_kin − d̂)``; with a
    ``tolerance`` δ (m, 0: none) the deviation is fed back with the per-axis weight
    ``clip(|d̂|/δ − 1, 0, 1)``.  ``kinematics(now)`` gives ``x_kin`` afresh (after reset
    and after the contact guard held the motion); otherwise it is carried as the last
    tick's plus the displacement phase 2 realised (``J_G Δθ = Δx``)."""

    returns_new = True
    after_guard = True

    def __init__(self, tau: float, tolerance: float = 0.0, *,
                 kinematics: Callable[[PatternSample], np.ndarray], dt: float | None = None):
        self.tau = real(tau, "tracking_filter", lo=0.0, lo_open=True, unit="s")
        self.tolerance = real(tolerance, "tracking_tolerance", lo=0.0, unit="m")
        self.kinematics = kinematics
        self._alpha = float(tick_or(dt)) / self.tau
        self.kin: np.ndarray | None = None
        """The kinematic COG of ʳᵉᶠθ_i (None: to compute from ``kinematics``)."""
        self.deviation: np.ndarray | None = None
        """The filtered deviation ``d̂`` (3,) (None: none yet)."""

    def reset(self, com, meas, sample):
        self.kin = self.deviation = None
        return com

    def step(self, com, meas, now, polygon):
        if self.kin is None:
            self.kin = self.kinematics(now)
        dev = np.asarray(com, dtype=float) - self.kin
        if self.deviation is None:
            self.deviation = dev
        else:
            self.deviation = self.deviation + self._alpha * (dev - self.deviation)
        if self.tolerance > 0.0:
            return self.kin + _gate(self.deviation, self.tolerance)
        return self.kin + self.deviation

    def hold(self) -> None:
        self.kin = None

    def solved(self, com_kin, dx):
        self.kin = com_kin + dx


class ServoDamping(OutputStage):
    """Target-side servo damping (``BalancerConfig.servo_damping``): the targets minus
    ``c (θ̇_measured − θ̇_ref)``, ``θ̇_ref = (θ − ʳᵉᶠθ_i)/Δt``, clipped to ``[lower,
    upper]``, so a position servo also resists the joints' velocity away from the
    reference with ``k_p c``."""

    def __init__(self, c: float, lower: np.ndarray, upper: np.ndarray, dt: float | None = None):
        self.c = real(c, "servo_damping", lo=0.0, lo_open=True, unit="s")
        self._c_over_dt = self.c / float(tick_or(dt))
        self.lower, self.upper = lower, upper

    def targets(self, theta, prev, meas):
        return _damp_targets(theta, prev, np.asarray(meas.dtheta, dtype=float), self._c_over_dt, self.c,
                             self.lower, self.upper)


@njit
def _damp_targets(theta, prev, dtheta, c_over_dt, c, lo, hi):
    """``clip(θ − c (θ̇ − (θ − θ_prev)/Δt), lo, hi)`` per joint (new array)."""
    out = np.empty(theta.shape[0])
    for i in range(theta.shape[0]):
        v = theta[i] - c * dtheta[i] + c_over_dt * (theta[i] - prev[i])
        out[i] = min(max(v, lo[i]), hi[i])
    return out


@njit
def _gate(d, tol):
    """The tolerance gate ``clip(|d|/δ − 1, 0, 1) d`` per component (new array)."""
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        w = abs(d[i]) / tol - 1.0
        if w <= 0.0:
            out[i] = 0.0
        elif w >= 1.0:
            out[i] = d[i]
        else:
            out[i] = w * d[i]
    return out


@njit
def _in_pattern_sole_frame(com, sole_pos, sole_rot, target_pos, target_rot):
    """The COG moved with the support sole from its measured pose to its pattern pose:
    ``target_pos + target_rot sole_rotᵀ (com − sole_pos)``."""
    local = np.empty(3)
    for j in range(3):
        local[j] = (sole_rot[0, j] * (com[0] - sole_pos[0]) + sole_rot[1, j] * (com[1] - sole_pos[1])
                    + sole_rot[2, j] * (com[2] - sole_pos[2]))
    out = np.empty(3)
    for i in range(3):
        out[i] = target_pos[i] + target_rot[i, 0] * local[0] + target_rot[i, 1] * local[1] + target_rot[i, 2] * local[2]
    return out


@njit
def _in_sole_frame(com, sole_pos, sole_rot, target_pos, target_rot, k):
    """:func:`_in_pattern_sole_frame` for sole ``k`` of the (2, ...) arrays of both soles
    (the same arithmetic, without making the four views)."""
    local = np.empty(3)
    for j in range(3):
        local[j] = (sole_rot[k, 0, j] * (com[0] - sole_pos[k, 0]) + sole_rot[k, 1, j] * (com[1] - sole_pos[k, 1])
                    + sole_rot[k, 2, j] * (com[2] - sole_pos[k, 2]))
    out = np.empty(3)
    for i in range(3):
        out[i] = (target_pos[k, i] + target_rot[k, i, 0] * local[0] + target_rot[k, i, 1] * local[1]
                  + target_rot[k, i, 2] * local[2])
    return out
