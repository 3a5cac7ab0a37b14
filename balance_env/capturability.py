"""The N-step capturability bound of the linear inverted pendulum with a finite foot.

How hard a horizontal push can a robot take and still stop within N steps, if its COG
moves as a linear inverted pendulum (LIPM) over a centre of pressure (CoP) confined to
its sole, it cannot swing a foot faster than its servos allow, and it cannot step
further than its legs reach?  This module answers it for a robot described by a
:class:`~balance_env.robot_spec.RobotSpec` and a pattern state, following Koolen et al.
2012 ("Capturability-based analysis and control of legged locomotion, Part 1", the
3D-LIPM with a finite-sized foot, a minimum step time and a maximum step length), with
rectangular soles, a reach measured by the robot's own IK and a swing time from its
joint speed limit.  N = 0 is the existing yardstick ``J_cap``
(:func:`balance_env.support.capture_impulse`).

**The pendulum.**  ``ẍ = ω² (x − p)``, ``ω = √(g / z)`` (z: COG height above the sole).
The instantaneous capture point ``ξ = x + ẋ/ω`` obeys ``ξ̇ = ω (ξ − p)``, and ``x``
converges to ``ξ``; with ``p`` held for a time ``t``, ``ξ(t) = p + (ξ(0) − p) e^{ωt}``.
A push ``J`` along the unit ``u`` adds ``J u / m`` to ``ẋ``, so ``ξ`` jumps by
``J u / (m ω)``.

**0 steps.**  The robot can stop without stepping iff ``ξ`` lies in the support polygon
``P`` (the CoP then sits on ``ξ``, which stays); otherwise ``ξ`` runs away from every
point of ``P``.  So ``J_0(u) = m ω · dist(ξ_pre → ∂P along u)``, which for a robot at rest
(``ξ_pre`` = the COG's ground projection) is ``J_cap``.

**One more step.**  A step takes at least the swing time ``T``; meanwhile the CoP stays
in the stance sole ``P_s``.  For any CoP history, ``ξ(T) = e^{ωT} ξ(0) − (e^{ωT} − 1) p̄``
with ``p̄`` a weighted mean of the CoP, which is again a point of the (convex) ``P_s``.
The foot lands at ``c`` in the reach region ``R`` (landing spots of the swing sole's
centre, relative to the stance sole's centre); the state is then capturable in ``N − 1``
more steps iff ``ξ(T) − c ∈ C_{N−1}`` (that foot's own region).  Solving for ``ξ(0)``,
with ``e = e^{−ωT}`` (Minkowski sums ``⊕``):

    C_N = P_s ∪ [(1 − e) P_s ⊕ e R ⊕ e C_{N−1}],    C_0 = P_s.

Support functions ``h_X(n) = max_{x∈X} n·x`` add over ``⊕`` and scale with a factor, so
per outward normal ``n`` the bracket has ``h_N(n) = (1 − e) h_P(n) + e h_R(n) + e h_{N−1}(n)``.
For Koolen's round foot of radius ``r`` (``h_P = r``) and round reach ``l_max`` (``h_R = l``)
this is the scalar recursion of :func:`capture_distance`:

    d_0 = r,    d_N = (d_{N−1} − r + l_max) e + r = r + l_max Σ_{k=1}^{N} e^k,
    d_∞ = r + l_max e / (1 − e).

The same sum holds for polygons, one normal at a time: with steps ``1..k`` taken at
swing times ``T_1, T_2, T_2, …`` (``e_1``, ``e_2``), stance soles ``P_1, P_2, …`` (the feet
alternate) and reach regions ``R_1, R_2, …``,

    h_k(n) = (1−e_1) h_{P_1} + e_1 h_{R_1} + Σ_{j=2}^{k} e_1 e_2^{j−2} [(1−e_2) h_{P_j} + e_2 h_{R_j}]
             + e_1 e_2^{k−1} h_{P_{k+1}},

a geometric series as ``k → ∞`` (period two: left and right feet).  Each such region is a
convex polygon whose edge normals are among its summands', so the push's ray from
``ξ_pre`` along ``u`` leaves it at ``t = min_{n·u>0} (h(n) − n·ξ_pre)/(n·u)`` (and enters at
the max over ``n·u < 0``).  ``J_N(u) = m ω t*``, where ``t*`` ends the stretch of the ray,
from ``t = 0``, covered by the union over: 0..N steps, the first stance foot (both are
tried from double support) and the swing times (a grid: a longer swing reaches further
but lets ``ξ`` run further, ``e`` smaller).

**Robot inputs** (:func:`step_limits`, from the model): the reach per direction is the
longest displacement of the swing sole from its nominal landing spot (beside the stance
foot, at the current spacing) for which the leg IK (:class:`balance_env.ik.WholeBodyIK`:
both soles flat, trunk orientation kept, the COG at a given height and ground point)
converges inside the joint limits, capped on the inside so the soles never overlap (no
crossing); the fastest swing for a landing is a rest-to-rest trapezoid, at the servo
speed limit with the acceleration that the torque limit gives the slowest leg joint,
over the joint-space distance (largest joint change) from lift-off through a lifted
apex to touch-down.  The reach region ``R(T)`` for a swing time ``T`` is the hull of
the nominal spot and, per measured direction, the longest step that fast.  By default
the COG is held over the stance sole at its point nearest the landing spot
(``com_at="sole_edge"``: over the toe for a forward step), at the standing height: a
posture the stance leg can hold alone, and the least a capture step's touch-down has
(the pendulum has carried the COG that far by then).  From double support both feet
are tried as the first stance; from single support the swing foot steps from where
it is (in the air: straight down, no apex) and the COG stays where the pattern has it.
Steps after the first are measured from the standing posture (the swing sole starting
beside the stance sole), all at one swing time ``T_2``.

**What it ignores** (see ``docs/capturability.md``): angular momentum and rotation about
a sole edge (the statue beats ``J_0`` forward by 1.26×: :func:`statue_factors` scales the
bounds by that measured factor), the double support after touch-down (the new foot
alone holds the CoP, as in Koolen's model), the swing leg's own dynamics, and the time
to unload a foot.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from .constants import G
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .ik import IKTargets, WholeBodyIK
from .kinematics import forward_kinematics
from .options import positive_int, real
from .pattern import Pattern
from .robot_spec import RobotSpec
from .support import capture_impulse, clamp_to_polygon, convex_hull, ray_distance, sole_corners, support_polygon
from .world import HOAP_JOINT_SPEED_LIMIT

__all__ = [
    "DIRECTIONS",
    "DIRECTION_NAMES",
    "STEP_COUNTS",
    "COM_PLACEMENTS",
    "HOAP1_STATUE_LEVELS",
    "capture_distance",
    "capture_distances",
    "DistanceSensitivity",
    "capture_distance_sensitivity",
    "rest_to_rest_time",
    "StepLimits",
    "step_limits",
    "StepOption",
    "CaptureState",
    "capture_state",
    "CaptureBounds",
    "capture_bounds",
    "statue_factors",
    "scaled_bounds",
]

#: The 8 push directions of the benchmark's envelope (rad; 0 = forward +x, π/2 = left +y).
DIRECTIONS: tuple[float, ...] = tuple(2.0 * math.pi * k / 8 for k in range(8))
#: Their names, in the same order.
DIRECTION_NAMES: tuple[str, ...] = ("forward", "front-left", "left", "back-left", "backward", "back-right",
                                    "right", "front-right")
#: The step counts :func:`capture_bounds` reports by default.
STEP_COUNTS: tuple[float, ...] = (0, 1, 2, math.inf)

#: The locked-joint statue's largest survived 50 ms trunk push standing (N·s) by direction
#: (degrees): the ``open_loop`` row of the standing envelope in docs/results.md (nominal
#: world, bisection to 0.05 N·s).  Forward and backward 2.45, sideways 3.76.
HOAP1_STATUE_LEVELS: Mapping[float, float] = {0.0: 2.45, 45.0: 3.49, 90.0: 3.76, 135.0: 3.84, 180.0: 2.45,
                                              225.0: 3.84, 270.0: 3.76, 315.0: 3.49}

_SIDES = ("right", "left")

#: Named COG placements for the reach (:func:`step_limits`'s ``com_at``) and their
#: fractions of the way from the stance sole's centre to the landing spot (None: not a
#: fraction).
COM_PLACEMENTS: Mapping[str, float | None] = {"stance": 0.0, "midway": 0.5, "sole_edge": None, "hold": None}


# ====================================================================== the scalar model (Koolen)
def _steps_arg(n, name: str = "n") -> float:
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Real):
        raise BalanceEnvTypeError(f"{name} must be a step count: an integer >= 0 or math.inf, got {n!r}")
    if n == math.inf:
        return math.inf
    if not (math.isfinite(n) and n >= 0 and int(n) == n):
        raise BalanceEnvValueError(f"{name} must be a step count: an integer >= 0 or math.inf, got {n!r}")
    return int(n)


def _scalar_args(cop_reach, max_step, step_time, omega) -> tuple[float, float, float, float]:
    return (real(cop_reach, "cop_reach", lo=0.0, unit="m"), real(max_step, "max_step", lo=0.0, unit="m"),
            real(step_time, "step_time", lo=0.0, unit="s"), real(omega, "omega", lo=0.0, lo_open=True, unit="rad/s"))


def capture_distance(n, cop_reach: float, max_step: float, step_time: float, omega: float) -> float:
    """Koolen's ``d_N`` (m): how far the capture point may lie from the stance foot's
    reference point for the state to be capturable in ``n`` steps, closed form.

    ``d_N = r + l_max Σ_{k=1}^{N} e^k = r + l_max e (1 − e^N)/(1 − e)`` with
    ``e = exp(−ω Δt_s)``, ``r = cop_reach`` (the farthest the CoP gets from the reference
    point in the foot: d_0), ``l_max = max_step``, ``Δt_s = step_time``; ``n = math.inf``
    gives the limit ``d_∞ = r + l_max e / (1 − e)`` (infinite when ``step_time`` is 0)."""
    n = _steps_arg(n)
    r, l, t, w = _scalar_args(cop_reach, max_step, step_time, omega)
    e = math.exp(-w * t)
    if n == 0 or l == 0.0:
        return r
    if e == 1.0:
        return math.inf if n == math.inf else r + l * n
    if n == math.inf:
        return r + l * e / (1.0 - e)
    return r + l * e * (1.0 - e ** n) / (1.0 - e)


def capture_distances(n_max: int, cop_reach: float, max_step: float, step_time: float,
                      omega: float) -> np.ndarray:
    """``d_0 … d_{n_max}`` (m) by Koolen's recursion ``d_N = (d_{N−1} − r + l_max) e + r``
    (the step-by-step form of :func:`capture_distance`)."""
    n_max = _steps_arg(n_max, "n_max")
    if n_max == math.inf:
        raise BalanceEnvValueError("n_max must be a finite integer >= 0 (the recursion runs step by step), got inf")
    r, l, t, w = _scalar_args(cop_reach, max_step, step_time, omega)
    e = math.exp(-w * t)
    d = [r]
    for _ in range(n_max):
        d.append((d[-1] - r + l) * e + r)
    return np.array(d)


class DistanceSensitivity(NamedTuple):
    """``d_N`` and its partial derivatives (:func:`capture_distance_sensitivity`)."""

    distance: float
    """``d_N`` (m)."""
    d_cop_reach: float
    """∂d_N/∂r (1)."""
    d_max_step: float
    """∂d_N/∂l_max (1): what one more metre of reach buys."""
    d_step_time: float
    """∂d_N/∂Δt_s (m/s): what a slower swing costs (≤ 0)."""
    d_omega: float
    """∂d_N/∂ω (m·s)."""


def capture_distance_sensitivity(n, cop_reach: float, max_step: float, step_time: float,
                                 omega: float) -> DistanceSensitivity:
    """``d_N`` (:func:`capture_distance`) with its derivatives, analytic:
    ``∂/∂r = 1``, ``∂/∂l = S = Σ_{k≤N} e^k``, ``∂/∂Δt = −ω l Σ k e^k``,
    ``∂/∂ω = −Δt l Σ k e^k`` (``Σ_{k≥1} k e^k = e/(1−e)²`` for ``N = ∞``).  Multiplied by
    ``m ω`` they say how many N·s a centimetre of reach or 10 ms of swing are worth."""
    n = _steps_arg(n)
    r, l, t, w = _scalar_args(cop_reach, max_step, step_time, omega)
    d = capture_distance(n, r, l, t, w)
    e = math.exp(-w * t)
    if n == 0:
        s = sk = 0.0
    elif e == 1.0:
        s, sk = (math.inf, math.inf) if n == math.inf else (float(n), n * (n + 1) / 2.0)
    elif n == math.inf:
        s, sk = e / (1.0 - e), e / (1.0 - e) ** 2
    else:
        s = e * (1.0 - e ** n) / (1.0 - e)
        sk = e * (1.0 - (n + 1) * e ** n + n * e ** (n + 1)) / (1.0 - e) ** 2
    return DistanceSensitivity(d, 1.0, s, -w * l * sk, -t * l * sk)


def rest_to_rest_time(distance: float, speed: float, acceleration: float = math.inf) -> float:
    """Shortest time (s) to move a joint ``distance`` (rad) from rest to rest at most at
    ``speed`` (rad/s) and ``acceleration`` (rad/s²): the trapezoid ``d/v + v/a`` when the
    top speed is reached (``d ≥ v²/a``), else the triangle ``2 √(d/a)``."""
    d = real(distance, "distance", lo=0.0, unit="rad")
    v = real(speed, "joint speed limit", lo=0.0, lo_open=True, unit="rad/s")
    if acceleration != math.inf:
        a = real(acceleration, "joint acceleration limit", lo=0.0, lo_open=True, unit="rad/s²")
    else:
        a = math.inf
    if a == math.inf:
        return d / v
    return d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)


# ====================================================================== the robot's step limits
class StepLimits(NamedTuple):
    """Where and how fast one foot can step, from one stance (:func:`step_limits`).

    Positions are world-frame ground points relative to the stance sole's centre."""

    stance: str
    """The stance foot, ``"right"`` or ``"left"``; the other one swings."""
    nominal: np.ndarray
    """(2,) the swing sole's nominal landing spot: beside the stance sole, at the spacing
    (and fore–aft offset) the swing sole had when the step started."""
    directions: np.ndarray
    """(K,) step directions (rad, world frame: 0 = +x forward, π/2 = +y left)."""
    max_step_length: np.ndarray
    """(K,) reach: the longest displacement (m) of the swing sole from ``nominal`` along
    each direction."""
    limited_by: tuple[str, ...]
    """(K,) what stops it: a joint's name (the one nearest its limit when the IK stops
    converging), ``"crossing"`` (the soles would overlap) or ``"max_length"``."""
    lengths: np.ndarray
    """(K, M) step lengths (m) at which the swing time was evaluated (NaN padded), the
    last valid one being the reach."""
    swing_time: np.ndarray
    """(K, M) the fastest swing (s) to each of ``lengths``."""
    inward_limit: float
    """Largest displacement (m) towards the stance foot: current spacing − the two soles'
    half-widths − the clearance (no foot crossing)."""
    com_height: float
    """COG height above the stance sole (m) the reach was measured at."""
    com_at: str | float
    """Where the COG's ground point was during the step (:data:`COM_PLACEMENTS`, or a
    fraction of the way from the stance sole's centre to the landing spot)."""
    lift: float
    """Apex height (m) of the swing sole above the ground, midway (0: it started in the air)."""
    joint_speed_limit: float
    """Servo speed limit (rad/s)."""
    joint_acceleration_limit: float
    """Acceleration limit (rad/s²) of the swing profile."""

    def _time_curve(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        ok = np.isfinite(self.lengths[k]) & np.isfinite(self.swing_time[k])
        return self.lengths[k][ok], np.maximum.accumulate(self.swing_time[k][ok])

    def lengths_within(self, max_time: float) -> np.ndarray:
        """(K,) per direction the longest step (m) whose swing (made monotone in the
        length) takes at most ``max_time`` s; NaN where even a step in place is slower."""
        out = np.full(len(self.directions), np.nan)
        for k in range(len(self.directions)):
            L, t = self._time_curve(k)
            if t.size == 0 or max_time < t[0]:
                continue
            i = int(np.searchsorted(t, max_time, side="right")) - 1
            if i >= len(t) - 1:
                out[k] = L[-1]
            elif t[i + 1] > t[i]:
                out[k] = L[i] + (L[i + 1] - L[i]) * (max_time - t[i]) / (t[i + 1] - t[i])
            else:
                out[k] = L[i]
        return out

    def region(self, max_time: float = math.inf) -> np.ndarray:
        """Convex polygon (k, 2) of the landing spots (relative to the stance sole's centre)
        reachable with a swing of at most ``max_time`` s: the hull of ``nominal`` and the
        longest such step along each direction; (0, 2) if no step is that fast."""
        lengths = self.lengths_within(max_time)
        if not np.all(np.isfinite(lengths)):
            return np.zeros((0, 2))
        u = np.column_stack([np.cos(self.directions), np.sin(self.directions)])
        pts = np.vstack([self.nominal[None], self.nominal + lengths[:, None] * u])
        return convex_hull(pts)

    def reach(self, direction: float) -> float:
        """Longest step (m) from ``nominal`` along ``direction`` (rad) inside :meth:`region`
        (the polygon between the measured directions)."""
        poly = self.region()
        u = np.array([math.cos(direction), math.sin(direction)])
        return max(ray_distance(poly, self.nominal, u), 0.0)

    def min_swing_time(self, direction: float, length: float) -> float:
        """Fastest swing (s) for a step of ``length`` m along ``direction`` (rad):
        interpolated linearly in length, then between the two neighbouring measured
        directions; NaN beyond the reach."""
        K = len(self.directions)
        order = np.argsort(self.directions % (2 * math.pi))
        ang = self.directions[order] % (2 * math.pi)
        a = direction % (2 * math.pi)
        j = int(np.searchsorted(ang, a, side="right")) % K
        i = (j - 1) % K
        span = (ang[j] - ang[i]) % (2 * math.pi) or 2 * math.pi
        w = ((a - ang[i]) % (2 * math.pi)) / span
        total = 0.0
        for k, weight in ((order[i], 1.0 - w), (order[j], w)):
            if weight <= 0.0:
                continue
            L, t = self._time_curve(int(k))
            if not t.size or length > L[-1] + 1e-12:
                return math.nan
            total += weight * float(np.interp(length, L, t))
        return total


def _side(name: str, what: str = "stance") -> int:
    if name not in _SIDES:
        raise BalanceEnvValueError(f"{what} must be 'right' or 'left', got {name!r}")
    return _SIDES.index(name)


def _com_at_arg(com_at) -> float:
    """The fraction of a ``com_at`` (NaN for the placements that are not one)."""
    if isinstance(com_at, str):
        if com_at not in COM_PLACEMENTS:
            raise BalanceEnvValueError(f"com_at must be one of {', '.join(map(repr, COM_PLACEMENTS))} or a number "
                                       f"in [0, 1], got {com_at!r}")
        f = COM_PLACEMENTS[com_at]
        return math.nan if f is None else f
    return real(com_at, "com_at", lo=0.0, hi=1.0)


def _legs(spec: RobotSpec) -> np.ndarray:
    return np.array(sorted(spec.leg_joints[0] + spec.leg_joints[1]), dtype=int)


def _acceleration_limit(spec: RobotSpec, model: mujoco.MjModel, q: np.ndarray) -> float:
    """The smallest ``torque limit / joint inertia`` over the leg joints at ``q`` (rad/s²):
    the inertia is the joint-space mass matrix's diagonal (the subtree beyond the joint
    about its axis, armature included); actuators without a force limit are skipped."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    best = math.inf
    for k in _legs(spec):
        a = int(spec.actuator_ids[k])
        if not model.actuator_forcelimited[a]:
            continue
        tau = float(np.min(np.abs(model.actuator_forcerange[a])))
        best = min(best, tau / float(M[spec.dof_adr[k], spec.dof_adr[k]]))
    return best


def step_limits(
    spec: RobotSpec,
    stance: str = "right",
    *,
    qpos: np.ndarray | None = None,
    com_at: str | float = "sole_edge",
    com_height: float | None = None,
    lift: float = 0.02,
    n_directions: int = 16,
    length_step: float = 0.0025,
    max_length: float = 0.25,
    foot_clearance: float = 0.0,
    joint_speed_limit: float = HOAP_JOINT_SPEED_LIMIT,
    joint_acceleration_limit: float | None = None,
    tol: float = 1e-7,
    max_iter: int = 60,
) -> StepLimits:
    """The reach and the fastest swing of the foot other than ``stance``, from ``qpos``.

    Args:
        spec: the robot.
        stance: the foot that stays (``"right"`` or ``"left"``).
        qpos: the configuration the step starts from (full ``qpos``; default the standing
            posture).  Its stance sole must be flat on the ground; a swing sole more than
            1 mm above the stance sole is in the air (mid-swing: the swing goes straight
            down to the landing, no apex).
        com_at: the COG's ground point during the step: one of :data:`COM_PLACEMENTS`
            (``"stance"``: over the stance sole's centre; ``"sole_edge"``: over the point of
            the stance sole nearest the landing spot, e.g. the toe for a forward step;
            ``"midway"``: halfway to the landing spot, the double-support posture;
            ``"hold"``: where ``qpos`` has it), or a number in [0, 1], the fraction of the
            way from the stance sole's centre to the landing spot.
        com_height: COG height above the stance sole (m); default ``qpos``'s.  Lower it
            to see the reach open up.
        lift: apex of the swing sole above the ground (m), at the midpoint of lift-off
            and landing (the default walk's swing clearance, 0.02 m).
        n_directions: step directions measured, evenly spaced from 0 (forward).
        length_step: step-length resolution of the march (m); the reach itself is then
            refined by bisection to 1/256 of it.
        max_length: longest step tried (m).
        foot_clearance: gap kept between the soles (m) when stepping inwards.
        joint_speed_limit: servo speed limit (rad/s), HOAP's 5 by default.
        joint_acceleration_limit: rad/s²; default the slowest leg joint's torque limit
            over its inertia at ``qpos``.
        tol, max_iter: the IK's convergence test (largest task error, m or rad) and
            iteration cap per solve.

    The IK (:class:`balance_env.ik.WholeBodyIK` on the leg joints and the floating base,
    clamped to the joint limits) holds the stance sole, puts the swing sole flat (parallel
    to the stance sole) on the landing spot, keeps the trunk's orientation and puts the
    COG where ``com_at``/``com_height`` say; a landing is reachable when it
    converges.  The swing time is :func:`rest_to_rest_time` of the largest leg joint
    change from lift-off to the apex plus that from the apex to touch-down.
    """
    k = _side(stance)
    o = 1 - k
    n_directions = positive_int(n_directions, "n_directions")
    if n_directions < 3:
        raise BalanceEnvValueError(f"n_directions must be at least 3 (a polygon of landing spots), got {n_directions}")
    length_step = real(length_step, "length_step", lo=0.0, lo_open=True, unit="m")
    max_length = real(max_length, "max_length", lo=0.0, lo_open=True, unit="m")
    lift = real(lift, "lift", lo=0.0, unit="m")
    foot_clearance = real(foot_clearance, "foot_clearance", lo=0.0, unit="m")
    speed = real(joint_speed_limit, "joint_speed_limit", lo=0.0, lo_open=True, unit="rad/s")
    fraction = _com_at_arg(com_at)
    model = spec.nominal_model
    q0 = spec.stand_qpos.copy() if qpos is None else np.array(qpos, dtype=float)
    if q0.shape != (model.nq,) or not np.all(np.isfinite(q0)):
        raise BalanceEnvValueError(f"qpos must be {model.nq} finite numbers (a full configuration of "
                                   f"{spec.name!r}), got shape {q0.shape}")
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    forward_kinematics(model, data)
    sid_s, sid_w = spec.sole_site_ids[k], spec.sole_site_ids[o]
    ps, Rs = data.site_xpos[sid_s].copy(), data.site_xmat[sid_s].reshape(3, 3).copy()
    pw, Rw = data.site_xpos[sid_w].copy(), data.site_xmat[sid_w].reshape(3, 3).copy()
    com0 = data.subtree_com[spec.root_body_id].copy()
    trunk_rot = data.xmat[spec.trunk_body_id].reshape(3, 3).copy()
    if Rs[2, 2] < math.cos(math.radians(1.0)):
        raise BalanceEnvValueError(f"the {stance} (stance) sole must be flat on the ground in qpos; it is tilted "
                                   f"{math.degrees(math.acos(min(Rs[2, 2], 1.0))):.1f}° (at most 1° allowed)")
    in_air = pw[2] - ps[2] > 1e-3
    height = com0[2] - ps[2] if com_height is None else com_height
    height = real(height, "com_height", lo=0.0, lo_open=True, unit="m")
    nominal = pw[:2] - ps[:2]
    spacing = float(np.linalg.norm(nominal))
    if spacing < 1e-6:
        raise BalanceEnvValueError(f"the swing sole starts on top of the stance sole (spacing {spacing:g} m); "
                                   "it must start beside it")
    lateral = nominal / spacing
    half = np.asarray(spec.sole_half_extents)

    def half_width(R: np.ndarray, h: np.ndarray) -> float:  # support of a sole rectangle along `lateral`
        return float(np.max(sole_corners(np.zeros(3), R, h) @ lateral))

    inward = max(spacing - half_width(Rs, half[k]) - half_width(Rs, half[o]) - foot_clearance, 0.0)
    acc = _acceleration_limit(spec, model, q0) if joint_acceleration_limit is None else \
        real(joint_acceleration_limit, "joint_acceleration_limit", lo=0.0, lo_open=True, unit="rad/s²")

    legs = _legs(spec)
    leg_q = spec.qpos_adr[legs]
    ik = WholeBodyIK(spec, model, joints=legs, com_axes=3, regularisation=0.1, clip=(spec.lower, spec.upper))
    sole_pos, sole_rot = np.zeros((2, 3)), np.zeros((2, 3, 3))
    sole_pos[k], sole_rot[k] = ps, Rs
    stance_sole = convex_hull(sole_corners(ps, Rs, half[k]))

    def com_target(landing_xy: np.ndarray) -> np.ndarray:
        if com_at == "sole_edge":
            xy = clamp_to_polygon(stance_sole, landing_xy)
        elif com_at == "hold":
            xy = com0[:2]
        else:
            xy = ps[:2] + fraction * (landing_xy - ps[:2])
        return np.array([xy[0], xy[1], ps[2] + height])

    def solve(q: np.ndarray, swing_pos: np.ndarray, swing_rot: np.ndarray, com_xy_at: np.ndarray) -> bool:
        sole_pos[o], sole_rot[o] = swing_pos, swing_rot
        return ik.solve(q, IKTargets(sole_pos.copy(), sole_rot.copy(), com_target(com_xy_at), trunk_rot),
                        tol=tol, max_iter=max_iter).error < tol

    start_xy = pw[:2]
    q_start = q0.copy()
    if not solve(q_start, pw if in_air else np.array([pw[0], pw[1], ps[2]]), Rw if in_air else Rs, start_xy):
        raise BalanceEnvValueError(
            f"the step's start posture is out of the legs' reach: the {stance} foot standing, the COG "
            f"{height:.4f} m above it, com_at={com_at!r}; raise com_height or place the COG elsewhere")

    def attempt(q_land: np.ndarray, q_apex: np.ndarray, delta: np.ndarray) -> float:
        """Swing time to ``nominal + delta`` (NaN if unreachable); the IKs warm-start from
        and update ``q_land``/``q_apex`` in place."""
        land_xy = start_xy + delta
        if not solve(q_land, np.array([land_xy[0], land_xy[1], ps[2]]), Rs, land_xy):
            return math.nan
        if in_air:
            dist = float(np.max(np.abs(q_land[leg_q] - q_start[leg_q])))
        else:
            mid = start_xy + 0.5 * delta
            if not solve(q_apex, np.array([mid[0], mid[1], ps[2] + lift]), Rs, land_xy):
                return math.nan
            dist = float(np.max(np.abs(q_apex[leg_q] - q_start[leg_q])) + np.max(np.abs(q_land[leg_q] - q_apex[leg_q])))
        return rest_to_rest_time(dist, speed, acc)

    directions = np.array([2.0 * math.pi * i / n_directions for i in range(n_directions)])
    n_grid = int(math.floor(max_length / length_step + 1e-9)) + 2
    lengths = np.full((n_directions, n_grid), np.nan)
    times = np.full((n_directions, n_grid), np.nan)
    reach = np.zeros(n_directions)
    limited: list[str] = []
    for d, theta in enumerate(directions):
        u = np.array([math.cos(theta), math.sin(theta)])
        towards = float(-u @ lateral)
        cap = max_length if towards <= 1e-12 else min(max_length, inward / towards)
        ql, qa = q_start.copy(), q_start.copy()
        t0 = attempt(ql, qa, 0.0 * u)
        if not math.isfinite(t0):
            raise BalanceEnvValueError(f"a step in place of the {_SIDES[o]} foot is out of reach from this posture "
                                       f"(com_height={height:.4f} m, com_at={com_at!r}): the stance leg cannot "
                                       f"hold the COG there with the other foot lifted {lift:g} m; try "
                                       f"com_at='midway' or 'sole_edge'")
        lengths[d, 0], times[d, 0] = 0.0, t0
        good, m, why = 0.0, 1, "max_length" if cap == max_length else "crossing"
        last_ok = (ql.copy(), qa.copy())
        while True:
            L = min(m * length_step, cap)
            if L <= good:
                break
            ql, qa = last_ok[0].copy(), last_ok[1].copy()
            t = attempt(ql, qa, L * u)
            if not math.isfinite(t):  # bisect between the last reachable length and this one
                lo, hi = good, L
                for _ in range(8):
                    mid = 0.5 * (lo + hi)
                    ql, qa = last_ok[0].copy(), last_ok[1].copy()
                    tm = attempt(ql, qa, mid * u)
                    if math.isfinite(tm):
                        lo, last_ok = mid, (ql.copy(), qa.copy())
                        lengths[d, m], times[d, m] = mid, tm
                    else:
                        hi = mid
                good = lo
                clearance = np.minimum(last_ok[0][spec.qpos_adr] - spec.lower, spec.upper - last_ok[0][spec.qpos_adr])
                why = spec.joint_names[int(np.argmin(clearance))]
                break
            good, last_ok = L, (ql.copy(), qa.copy())
            lengths[d, m], times[d, m] = L, t
            m += 1
        reach[d] = good
        limited.append(why)
    return StepLimits(_SIDES[k], nominal, directions, reach, tuple(limited), lengths, times, float(inward),
                      float(height), com_at if isinstance(com_at, str) else fraction,
                      0.0 if in_air else float(lift), float(speed), float(acc))


# ====================================================================== a state to push
class StepOption(NamedTuple):
    """One way to start stepping: which foot stays first, and the limits of each step."""

    stance: str
    """The first stance foot."""
    stance_centre: np.ndarray
    """(2,) its sole's centre (world ground point)."""
    soles: tuple[np.ndarray, np.ndarray]
    """(stance, swing) sole rectangles (4, 2) relative to their centres: the CoP's regions."""
    first: StepLimits
    """The first step (from the state itself)."""
    later: tuple[StepLimits, StepLimits]
    """Steps 2, 4, … (the first swing foot stands, the first stance foot swings) and
    steps 3, 5, … (as the first), each from a standing-type start."""


class CaptureState(NamedTuple):
    """A robot's state for :func:`capture_bounds`: where the COG is and how it moves,
    where the CoP can be now, and how it can step."""

    name: str
    com: np.ndarray
    """(3,) COG (world)."""
    com_vel: np.ndarray
    """(3,) COG velocity (m/s)."""
    ground_z: float
    """Height of the stance sole(s) (m): the pendulum's length is ``com[2] − ground_z``."""
    mass: float
    """Total mass (kg)."""
    support: np.ndarray
    """(k, 2) the polygon holding the CoP now (both soles in double support)."""
    options: tuple[StepOption, ...]
    """The ways to step: both first stance feet in double support, the stance foot in single."""

    @property
    def omega(self) -> float:
        """``√(g / z)`` (rad/s), ``g`` = :data:`balance_env.constants.G`."""
        return math.sqrt(G / (self.com[2] - self.ground_z))

    @property
    def icp(self) -> np.ndarray:
        """(2,) the instantaneous capture point ``x_G + ẋ_G / ω`` before the push."""
        return self.com[:2] + self.com_vel[:2] / self.omega


def _pattern_qpos(spec: RobotSpec, pattern: Pattern, tick: int) -> np.ndarray:
    """The full configuration of ``pattern`` at ``tick``: its joint angles, the floating
    base placed so that its support sole (the right one in double support) sits at its
    pattern pose."""
    s = pattern.sample(tick)
    model = spec.nominal_model
    data = mujoco.MjData(model)
    q = spec.stand_qpos.copy()
    q[spec.qpos_adr] = s.theta
    data.qpos[:] = q
    forward_kinematics(model, data)
    k = 1 if s.support == "left" else 0
    sid = spec.sole_site_ids[k]
    R = s.feet.rot[k] @ data.site_xmat[sid].reshape(3, 3).T
    p = s.feet.pos[k] - R @ data.site_xpos[sid]
    fq = spec.free_qpos_adr
    q[fq: fq + 3] = R @ q[fq: fq + 3] + p
    rq, out = np.zeros(4), np.zeros(4)
    mujoco.mju_mat2Quat(rq, R.reshape(9))
    mujoco.mju_mulQuat(out, rq, q[fq + 3: fq + 7].copy())
    q[fq + 3: fq + 7] = out / np.linalg.norm(out)
    return q


def capture_state(spec: RobotSpec, pattern: Pattern, t: float, *, name: str | None = None,
                  com_at: str | float = "sole_edge", first_com_at: str | float | None = None,
                  later: Mapping[str, StepLimits] | None = None, **step_options) -> CaptureState:
    """The state of ``pattern`` at time ``t`` (s), with its step limits.

    The COG and its velocity (central difference) come from the pattern; the support
    polygon from its soles in contact.  In single support the stance foot is the only
    first stance; in double support both are tried.  The reach (:func:`step_limits`) of
    the first step starts from the pattern's posture with the COG at ``first_com_at``
    (``None``: ``"hold"`` in single support, where the walk has already shifted its
    weight, else ``com_at``); later steps start from the standing posture with the COG
    at ``com_at``.  ``later`` maps a stance side to such :class:`StepLimits` to reuse;
    missing ones are computed.  ``step_options`` go to :func:`step_limits`
    (``com_height``, ``lift``, ``n_directions``, …)."""
    if not isinstance(pattern, Pattern):
        raise BalanceEnvTypeError(f"pattern must be a balance_env.pattern.Pattern, got {type(pattern).__name__}")
    t = real(t, "t", lo=0.0, unit="s")
    tick = int(round(t / pattern.dt))  # past the end: the pattern's own rule (hold or loop)
    s = pattern.sample(tick)
    i0, i1 = pattern.index(max(tick - 1, 0)), pattern.index(tick + 1)
    vel = (pattern.com[i1] - pattern.com[i0]) / ((i1 - i0) * pattern.dt) if i1 != i0 else np.zeros(3)
    contact = s.contact
    support = support_polygon(s.feet.pos, s.feet.rot, spec.sole_half_extents, contact)
    stances = [sd for sd, c in zip(_SIDES, contact) if c]
    ground = float(np.mean([s.feet.pos[_SIDES.index(sd), 2] for sd in stances]))
    q = _pattern_qpos(spec, pattern, tick)
    cache = dict(later or {})
    first_at = first_com_at if first_com_at is not None else ("hold" if len(stances) == 1 else com_at)
    options = []
    for sd in stances:
        k = _SIDES.index(sd)
        first = step_limits(spec, sd, qpos=q, com_at=first_at, **step_options)
        if sd not in cache and first_at == com_at and np.allclose(q, spec.stand_qpos, atol=1e-12):
            cache[sd] = first  # the state is the standing posture: its first step is a standing-type one
        for side in _SIDES:
            if side not in cache:
                cache[side] = step_limits(spec, side, com_at=com_at, **step_options)
        corners = [sole_corners(np.zeros(3), s.feet.rot[j], spec.sole_half_extents[j]) for j in (k, 1 - k)]
        options.append(StepOption(sd, s.feet.pos[k, :2].copy(), (convex_hull(corners[0]), convex_hull(corners[1])),
                                  first, (cache[_SIDES[1 - k]], cache[sd])))
    label = name if name is not None else f"t={t:g}s"
    return CaptureState(label, np.array(s.com, dtype=float), np.asarray(vel, dtype=float), ground,
                        float(spec.total_mass), support, tuple(options))


# ====================================================================== the bound
class CaptureBounds(NamedTuple):
    """The largest push (N·s) per direction that leaves the state capturable in at most
    N steps (:func:`capture_bounds`)."""

    name: str
    directions: np.ndarray
    """(K,) push directions (rad, 0 = forward, π/2 = left)."""
    steps: tuple[float, ...]
    """(S,) the step counts N (``math.inf`` for no limit)."""
    impulse: np.ndarray
    """(K, S) ``J_N`` (N·s)."""
    j_cap: np.ndarray
    """(K,) :func:`balance_env.support.capture_impulse` on the support polygon at the COG
    (the velocity ignored): ``J_0`` for a state at rest."""
    omega: float
    mass: float
    icp: np.ndarray
    """(2,) the capture point before the push."""
    stance: np.ndarray
    """(K, S) the first stance foot of the binding region (``""`` without a step)."""
    n_taken: np.ndarray
    """(K, S) how many steps the binding region takes (``inf`` for the limit)."""
    swing_time: np.ndarray
    """(K, S) the first step's swing time (s) in the binding region (NaN without a step)."""
    step: np.ndarray
    """(K, S, 2) the first step's landing displacement from its nominal spot (m): the
    binding region's landing spot farthest along the binding edge's normal (ties: the
    one farthest along the push; NaN without a step)."""


def _edge_normals(poly: np.ndarray) -> np.ndarray:
    if len(poly) < 2:
        return np.zeros((0, 2))
    d = np.roll(poly, -1, axis=0) - poly
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)
    norm = np.linalg.norm(n, axis=1)
    return n[norm > 1e-12] / norm[norm > 1e-12, None]


def _support_values(poly: np.ndarray, normals: np.ndarray) -> np.ndarray:
    return np.max(poly @ normals.T, axis=0)


def _directions_arg(directions) -> np.ndarray:
    if directions is None:
        return np.array(DIRECTIONS)
    if isinstance(directions, numbers.Real) and not isinstance(directions, (bool, np.bool_)):
        directions = [directions]
    try:
        d = np.asarray(directions, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise BalanceEnvTypeError(f"directions must be angles in rad (a number or a sequence of numbers), "
                                  f"got {directions!r}") from exc
    if d.size == 0 or not np.all(np.isfinite(d)):
        raise BalanceEnvValueError(f"directions must be one or more finite angles (rad), got {directions!r}")
    return d


class _Regions(NamedTuple):
    """Every convex region of a union, as support values on shared normals."""

    normals: np.ndarray  # (Nn, 2) unit normals: all edge normals of every summand
    h: np.ndarray  # (R, Nn) support values (world frame)
    n_steps: np.ndarray  # (R,) steps the region takes (inf: the limit)
    option: np.ndarray  # (R,) index into CaptureState.options (-1: the support polygon)
    t1: np.ndarray  # (R,) first swing time (s; NaN: no step)
    first: np.ndarray  # (R,) index into `firsts` (-1: no step)
    firsts: list  # first-step landing polygons, relative to the stance sole's centre


#: Finite step counts that the ``N = ∞`` union also takes (it adds the limit region).
_FINITE_IN_LIMIT = 4


def _regions(state: CaptureState, counts: tuple[float, ...], samples: int, later_samples: int) -> _Regions:
    """The regions of the module docstring for the step ``counts``: the support polygon,
    then per first stance foot, first swing time and (for two steps or more) later swing
    time, the exactly-k-step regions (k up to the largest finite count, and up to
    :data:`_FINITE_IN_LIMIT` when ``inf`` is asked for) and the limit."""
    w = state.omega
    n_max = max(counts)
    k_max = max([int(c) for c in counts if c != math.inf] + ([_FINITE_IN_LIMIT] if n_max == math.inf else []))
    polys: list[np.ndarray] = [state.support]
    grids = []
    for opt in state.options:
        t1 = _time_grid(samples, opt.first)
        r1 = [opt.first.region(t) for t in t1]
        keep = [i for i, r in enumerate(r1) if len(r)]
        t1, r1 = t1[keep], [r1[i] for i in keep]
        t2, ra, rb = np.zeros(0), [], []
        if n_max >= 2:
            t2 = _time_grid(later_samples, *opt.later)
            ra, rb = [opt.later[0].region(t) for t in t2], [opt.later[1].region(t) for t in t2]
            keep = [j for j in range(len(t2)) if len(ra[j]) and len(rb[j])]
            t2, ra, rb = t2[keep], [ra[j] for j in keep], [rb[j] for j in keep]
        grids.append((t1, r1, t2, ra, rb))
        polys += [*opt.soles, *r1, *ra, *rb]
    normals = np.vstack([_edge_normals(p) for p in polys if len(p) >= 2])
    _, idx = np.unique(np.round(np.arctan2(normals[:, 1], normals[:, 0]), 10), return_index=True)
    normals = normals[np.sort(idx)]
    nn = len(normals)

    H = [_support_values(state.support, normals)[None]]
    meta = [(np.zeros(1), np.full(1, -1), np.full(1, np.nan), np.full(1, -1))]
    firsts: list[np.ndarray] = []
    finite = list(range(1, k_max + 1))
    for oi, (opt, (t1, r1, t2, ra, rb)) in enumerate(zip(state.options, grids)):
        if not len(t1):
            continue
        hs, hw = _support_values(opt.soles[0], normals), _support_values(opt.soles[1], normals)
        e1 = np.exp(-w * t1)[:, None]
        head = normals @ opt.stance_centre + (1 - e1) * hs + e1 * np.array([_support_values(r, normals) for r in r1])
        fi = len(firsts) + np.arange(len(t1))
        firsts += r1
        n1 = len(t1)

        def add(h, k, t1_rep, fi_rep, oi=oi):
            H.append(h.reshape(-1, nn))
            meta.append((np.full(len(t1_rep), k, dtype=float), np.full(len(t1_rep), oi), t1_rep, fi_rep))

        if 1 in finite:
            add(head + e1 * hw, 1, t1, fi)
        if not len(t2) or k_max < 2 and n_max != math.inf:
            continue
        e2 = np.exp(-w * t2)[:, None]
        a_even = (1 - e2) * hw + e2 * np.array([_support_values(r, normals) for r in ra])  # steps 2, 4, …
        a_odd = (1 - e2) * hs + e2 * np.array([_support_values(r, normals) for r in rb])  # steps 3, 5, …
        t1_rep, fi_rep = np.repeat(t1, len(t2)), np.repeat(fi, len(t2))
        acc = np.broadcast_to(head[:, None, :], (n1, len(t2), nn)).copy()
        scale = np.broadcast_to(e1[:, None, :], (n1, len(t2), 1)).copy()
        for k in range(2, k_max + 1):
            acc += scale * (a_even if k % 2 == 0 else a_odd)[None]
            scale = scale * e2[None]
            add(acc + scale * (hs if k % 2 == 0 else hw), k, t1_rep, fi_rep)
        if n_max == math.inf:
            add(head[:, None, :] + e1[:, None, :] * ((a_even + e2 * a_odd) / (1 - e2 * e2))[None], math.inf,
                t1_rep, fi_rep)
    cols = [np.concatenate(c) for c in zip(*meta)]
    return _Regions(normals, np.vstack(H), cols[0], cols[1].astype(int), cols[2], cols[3].astype(int), firsts)


def _time_grid(samples: int, *limits: StepLimits) -> np.ndarray:
    """Swing times from the slowest step in place to the slowest longest step of ``limits``."""
    if any(not np.any(np.isfinite(lim.swing_time[:, 0])) for lim in limits):
        return np.zeros(0)  # not even a step in place
    lo = max(float(np.max(lim.swing_time[:, 0][np.isfinite(lim.swing_time[:, 0])])) for lim in limits)
    hi = max(float(np.max(lim.swing_time[np.isfinite(lim.swing_time)])) for lim in limits)
    return np.linspace(lo, max(hi, lo), samples)


def _reach_along(normals: np.ndarray, H: np.ndarray, origin: np.ndarray,
                 u: np.ndarray) -> tuple[float, int, int]:
    """End ``t*`` of the stretch of the ray ``origin + t u`` (t ≥ 0) from t = 0 covered by
    the regions ``H`` (support values on ``normals``), the region that reaches it and its
    binding normal; ``(0, -1, -1)`` if no region holds ``origin``."""
    slack = H - normals @ origin  # n·x ≤ h  ⇔  t (n·u) ≤ slack
    nu = normals @ u
    pos, neg, par = nu > 1e-12, nu < -1e-12, np.abs(nu) <= 1e-12
    t_out = np.min(slack[:, pos] / nu[pos], axis=1) if np.any(pos) else np.full(len(H), np.inf)
    t_in = np.max(slack[:, neg] / nu[neg], axis=1) if np.any(neg) else np.full(len(H), -np.inf)
    ok = t_in <= t_out + 1e-12
    if np.any(par):
        ok &= np.all(slack[:, par] >= -1e-12, axis=1)
    cover = ok & (t_in <= 1e-12) & (t_out >= -1e-12)
    if not np.any(cover):
        return 0.0, -1, -1
    reach = float(np.max(t_out[cover]))
    best = int(np.flatnonzero(cover & (t_out == reach))[0])
    while True:
        more = ok & (t_in <= reach + 1e-12) & (t_out > reach + 1e-15)
        if not np.any(more):
            break
        reach = float(np.max(t_out[more]))
        best = int(np.flatnonzero(more & (t_out == reach))[0])
    cols = np.flatnonzero(pos)
    return max(reach, 0.0), best, int(cols[np.argmin(slack[best, pos] / nu[pos])])


def capture_bounds(state: CaptureState, directions=None, steps: Sequence[float] = STEP_COUNTS, *,
                   time_samples: int = 32, later_time_samples: int = 12) -> CaptureBounds:
    """``J_N`` (N·s) for a push along each of ``directions`` (rad; default the 8 of
    :data:`DIRECTIONS`) and each N of ``steps`` (integers ≥ 0 or ``math.inf``).

    The bound of the module docstring: the push's ray from the pre-push capture point,
    against the union of the capture regions of 0..N steps over the first stance foot
    and the swing times (``time_samples`` values of the first swing's time and
    ``later_time_samples`` of the later swings', each from the slowest step in place to
    the slowest longest step).  ``J_0`` is :func:`balance_env.support.capture_impulse`
    on the support polygon from the capture point (0 if the capture point is outside)."""
    if not isinstance(state, CaptureState):
        raise BalanceEnvTypeError(f"state must be a CaptureState (capturability.capture_state), "
                                  f"got {type(state).__name__}")
    dirs = _directions_arg(directions)
    if isinstance(steps, (str, bytes)) or not isinstance(steps, Sequence) or not steps:
        raise BalanceEnvTypeError(f"steps must be a non-empty sequence of step counts (integers >= 0 or math.inf), "
                                  f"got {steps!r}")
    counts = tuple(_steps_arg(n, "steps") for n in steps)
    samples = int(real(time_samples, "time_samples", lo=2))
    later_samples = int(real(later_time_samples, "later_time_samples", lo=2))
    reg = _regions(state, counts, samples, later_samples)
    normals = reg.normals
    w, m, icp = state.omega, state.mass, state.icp
    origin = np.array([icp[0], icp[1], state.com[2]])
    icp_inside = np.min(_support_values(state.support, normals) - normals @ icp) >= -1e-12
    K, S = len(dirs), len(counts)
    impulse, stance, taken = np.zeros((K, S)), np.full((K, S), "", dtype=object), np.zeros((K, S))
    t_used, step = np.full((K, S), np.nan), np.full((K, S, 2), np.nan)
    j_cap = np.zeros(K)
    masks = {n: np.flatnonzero(reg.n_steps <= n) for n in counts}
    for i, a in enumerate(dirs):
        u = np.array([math.cos(a), math.sin(a)])
        j_cap[i] = capture_impulse(state.support, state.com, u, m, ground_z=state.ground_z)
        for j, n in enumerate(counts):
            if n == 0:  # the support polygon alone
                impulse[i, j] = capture_impulse(state.support, origin, u, m, ground_z=state.ground_z) \
                    if icp_inside else 0.0
                continue
            rows = masks[n]
            reach, r_i, n_i = _reach_along(normals, reg.h[rows], icp, u)
            impulse[i, j] = m * w * reach
            if r_i < 0:
                continue
            r = int(rows[r_i])
            taken[i, j] = reg.n_steps[r]
            if reg.n_steps[r] == 0:
                continue
            opt = state.options[int(reg.option[r])]
            first = reg.firsts[int(reg.first[r])]
            stance[i, j], t_used[i, j] = opt.stance, reg.t1[r]
            along = first @ normals[n_i]  # the landing: extreme along the binding normal, ties
            tied = np.flatnonzero(along >= along.max() - 1e-9)  # broken towards the push
            step[i, j] = first[tied[np.argmax(first[tied] @ u)]] - opt.first.nominal
    return CaptureBounds(state.name, dirs, counts, impulse, j_cap, w, m, icp, stance, taken, t_used, step)


# ====================================================================== the statue's factor
def statue_factors(bounds: CaptureBounds, levels: Mapping[float, float] = HOAP1_STATUE_LEVELS) -> np.ndarray:
    """(K,) per direction of ``bounds`` the statue's factor: its measured critical push
    (``levels``: N·s by direction in degrees) over ``J_cap`` (``bounds.j_cap``).  The
    standing statue survives more than the pendulum's ``J_0`` by rotating about a sole
    edge; the factor carries that over to the stepping bounds (:func:`scaled_bounds`)."""
    if not isinstance(bounds, CaptureBounds):
        raise BalanceEnvTypeError(f"bounds must be CaptureBounds, got {type(bounds).__name__}")
    if not isinstance(levels, Mapping) or not levels:
        raise BalanceEnvTypeError(f"levels must be a non-empty mapping of direction (degrees) to N·s, got {levels!r}")
    table = {}
    for deg, lvl in levels.items():
        key = real(deg, "statue level direction", unit="degrees") % 360.0
        table[round(key, 6)] = real(lvl, f"statue level at {deg}°", lo=0.0, lo_open=True, unit="N·s")
    out = np.empty(len(bounds.directions))
    for i, a in enumerate(bounds.directions):
        key = round(math.degrees(a) % 360.0, 6)
        if key not in table:
            raise BalanceEnvValueError(f"no statue level for the direction {key:g}°; levels are given for "
                                       f"{sorted(table)} degrees")
        if bounds.j_cap[i] <= 0.0:
            raise BalanceEnvValueError(f"J_cap is 0 along {key:g}° (the COG is on the support polygon's edge): "
                                       "the statue's factor is undefined there")
        out[i] = table[key] / bounds.j_cap[i]
    return out


def scaled_bounds(bounds: CaptureBounds, factors) -> CaptureBounds:
    """``bounds`` with every ``J_N`` (and ``J_cap``) multiplied by its direction's factor
    (:func:`statue_factors`, e.g. the standing statue's, applied to a walking state)."""
    if not isinstance(bounds, CaptureBounds):
        raise BalanceEnvTypeError(f"bounds must be CaptureBounds, got {type(bounds).__name__}")
    f = np.asarray(factors, dtype=float).reshape(-1)
    if f.shape != (len(bounds.directions),) or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise BalanceEnvValueError(f"factors must be {len(bounds.directions)} finite numbers > 0 (one per "
                                   f"direction of the bounds), got {factors!r}")
    return bounds._replace(name=f"{bounds.name} (scaled)", impulse=bounds.impulse * f[:, None],
                           j_cap=bounds.j_cap * f)
