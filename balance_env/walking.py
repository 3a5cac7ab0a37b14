"""Walking patterns: footsteps → reference ZMP → COG by ZMP preview control → joint angles.

The balancer modifies a pre-designed pattern that is *consistent in the
mass-concentrated model* (method.md §1): ``ᶜᵐᵈθ`` must reproduce ``ᶜᵐᵈx_G`` and the
planned soles, and ``ᶜᵐᵈx_Z`` must be the ZMP of ``ᶜᵐᵈx_G`` for that model.  This module
builds such a walk in four stages:

1. :class:`FootstepPlan`: where each foot lands (side, x, y, yaw) and the timing
   (step period, double-support fraction, initial and final double support).
2. :func:`plan_trajectories`: per control tick, the support phase, both sole poses
   (smooth swing trajectories with a ``clearance`` bump) and the **reference ZMP**: in
   single support on the support sole (its centre moved :data:`ZMP_INSET` towards the
   other foot, see below), moving by a quintic smoothstep from sole to sole in double
   support.
3. :class:`PreviewController`: the COG that realises the reference ZMP on the
   **cart-table model** (Kajita et al., "Biped walking pattern generation by using
   preview control of zero-moment point", ICRA 2003).  The robot is a cart of mass
   ``m`` on a massless table: the cart runs at the constant COG height ``z_c`` and the
   table's foot is the ZMP,

       p = x − (z_c / g) ẍ          (per horizontal axis)

   With the COG jerk ``u = x⃛`` as input and the state ``(x, ẋ, ẍ)`` this is a linear
   discrete system ``x_{k+1} = A x_k + B u_k``, ``p_k = C x_k``.  Kajita's servo adds
   the integral of the ZMP error (Katayama et al. 1985) and minimises
   ``Σ Q_e e² + Δxᵀ Q_x Δx + R Δu²``; the discrete algebraic Riccati equation gives
   the gains, and the known future reference enters through the preview gains:

       u_k = −G_i Σ_{i≤k} (p_i − p^ref_i) − G_x x_k − Σ_{j=1..N} G_d(j) p^ref_{k+j}

4. :func:`walking_pattern`: a floating-base Gauss–Newton IK per tick (both sole
   poses, the COG, the trunk upright with the feet's mean yaw), warm-started from the
   previous tick, gives ``ᶜᵐᵈθ``; ``ᶜᵐᵈx_Z`` is the cart-table ZMP on the ground and
   ``ᶜᵐᵈf_z = m (g + z̈_G) = m g`` (constant COG height).

The IK moves the 12 leg joints and the floating base; the arms hold their standing
angles.  With the arms fixed, the 18 task rows (two sole poses, the COG, the trunk
orientation) determine the 18 unknowns exactly; the pull towards the standing angles
only acts when the solve is damped near a singularity.

**Ankle rolls (HOAP-1 specific numbers).**  With an upright trunk and flat soles each
leg's ankle roll equals minus its hip roll, i.e. the lateral lean of the leg, and
HOAP-1's ankle rolls have ±18°: 10° of margin leaves ±8°.  With the single-support ZMP
at the sole centre (±3.9 cm) and 0.56 s of single support the COG sways ±3.5 cm, the
trunk ±4.5 cm (it also balances the swing leg), and the ankles need 15°.  Two details
keep them inside: the single-support ZMP moved 2 cm towards the other foot (COG sway
±1.7 cm, ZMP still 12.5 mm inside the sole), and the swing sole rolled with its leg
at mid-swing (:func:`plan_walk`'s ``swing_roll``; it lands flat), which matters for
sideways steps.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import mujoco
import numpy as np
import scipy.linalg

from .kinematics import forward_kinematics, rotation_error
from .pattern import SUPPORT_PHASES, Pattern
from .robot import RobotSpec
from .wls import constrained_wls

__all__ = [
    "SIDES",
    "ZMP_INSET",
    "standing_footsteps",
    "check_footprints",
    "Footstep",
    "FootstepPlan",
    "PreviewController",
    "PreviewResult",
    "PlanTrajectories",
    "plan_trajectories",
    "smoothstep",
    "swing_bump",
    "WalkingResult",
    "plan_walk",
    "walking_pattern",
    "Consistency",
    "pattern_consistency",
    "limit_clearance",
]

G = 9.81
#: Default shift (m) of the single-support reference ZMP from the sole centre towards
#: the other foot (see :func:`plan_walk`).
ZMP_INSET = 0.02
#: Foot sides in the order of every (2, …) array: (right, left).
SIDES = ("right", "left")
_DOUBLE, _RIGHT, _LEFT = (SUPPORT_PHASES.index(p) for p in ("double", "right", "left"))


# ====================================================================== footsteps
class Footstep(NamedTuple):
    """A sole pose on the ground: which foot, its sole-site position (m) and yaw (rad)."""

    side: str
    x: float
    y: float
    yaw: float

    @property
    def pose(self) -> np.ndarray:
        """``(x, y, yaw)`` as an array."""
        return np.array([self.x, self.y, self.yaw])


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return value


def _side_index(side: str) -> int:
    if side not in SIDES:
        raise ValueError(f"footstep side must be 'right' or 'left', got {side!r}")
    return SIDES.index(side)


@dataclasses.dataclass(frozen=True)
class FootstepPlan:
    """Where the feet go and when.

    Attributes:
        start: the (right, left) sole poses before the walk.
        steps: the landing pose of each swing foot, in order; sides alternate.
        step_period: time from one lift-off to the next (s): one single support and
            one double support.
        ds_fraction: the double-support share of ``step_period``, in (0, 1).
        initial_ds: double support before the first lift-off (s): the ZMP moves from
            between the feet onto the first support sole in its second half.
        final_ds: double support after the last touch-down (s): the ZMP moves back
            between the feet in its first half; the COG settles in the second.

    The walk lasts ``initial_ds + n (1 − ds_fraction) step_period + (n − 1)
    ds_fraction step_period + final_ds`` for ``n`` steps.
    """

    start: tuple[Footstep, Footstep]
    steps: tuple[Footstep, ...]
    step_period: float = 0.7
    ds_fraction: float = 0.2
    initial_ds: float = 1.5
    final_ds: float = 1.0

    def __post_init__(self) -> None:
        _positive("step_period", self.step_period)
        _positive("initial_ds", self.initial_ds)
        _positive("final_ds", self.final_ds)
        if not (math.isfinite(self.ds_fraction) and 0.0 < self.ds_fraction < 1.0):
            raise ValueError(f"ds_fraction must lie in (0, 1), got {self.ds_fraction!r}")
        if len(self.start) != 2 or tuple(f.side for f in self.start) != SIDES:
            raise ValueError(f"start must be the (right, left) sole poses, got {self.start!r}")
        if not self.steps:
            raise ValueError("a footstep plan needs at least one step")
        for k, step in enumerate((*self.start, *self.steps)):
            _side_index(step.side)
            if not np.all(np.isfinite(step.pose)):
                raise ValueError(f"footstep {k} has a non-finite pose: {step!r}")
        for k in range(1, len(self.steps)):
            if self.steps[k].side == self.steps[k - 1].side:
                raise ValueError(f"steps {k - 1} and {k} both swing the {self.steps[k].side} foot; "
                                 "sides must alternate")

    # ------------------------------------------------------------------ timing
    @property
    def ds_time(self) -> float:
        """Double-support time between two steps (s)."""
        return self.ds_fraction * self.step_period

    @property
    def ss_time(self) -> float:
        """Single-support (swing) time of one step (s)."""
        return (1.0 - self.ds_fraction) * self.step_period

    @property
    def duration(self) -> float:
        n = len(self.steps)
        return self.initial_ds + n * self.ss_time + (n - 1) * self.ds_time + self.final_ds

    # ------------------------------------------------------------------ geometry
    def final_feet(self) -> np.ndarray:
        """The (right, left) ``(x, y, yaw)`` after the last step (2, 3)."""
        feet = np.array([f.pose for f in self.start])
        for step in self.steps:
            feet[_side_index(step.side)] = step.pose
        return feet

    def displacement(self) -> np.ndarray:
        """Mean ``(x, y, yaw)`` displacement of the two feet over the walk (3,)."""
        start = np.array([f.pose for f in self.start])
        return np.mean(self.final_feet() - start, axis=0)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def forward(cls, spec: RobotSpec, n_steps: int = 10, step_length: float = 0.04, *,
                first_swing: str = "left", **timing: float) -> FootstepPlan:
        """Walk straight ahead: each step puts the swing foot ``step_length`` ahead of the
        other (a negative length walks backwards); the last step closes the feet side by
        side, so the walk covers ``(n_steps − 1) · step_length``.  ``timing`` sets the
        timing fields (``step_period``, ``ds_fraction``, ``initial_ds``, ``final_ds``)."""
        return cls._walk(spec, n_steps, (step_length, 0.0, 0.0), first_swing, closing=False, **timing)

    @classmethod
    def lateral(cls, spec: RobotSpec, n_steps: int = 6, step_width: float = 0.012,
                **timing: float) -> FootstepPlan:
        """Walk sideways (to the left for a positive ``step_width``): the leading foot
        steps out by ``step_width``, the trailing one closes to the nominal stance.
        ``n_steps`` (even) counts both; the walk covers ``n_steps / 2 · step_width``."""
        first = "left" if step_width >= 0 else "right"
        return cls._walk(spec, n_steps, (0.0, step_width, 0.0), first, closing=True, **timing)

    @classmethod
    def turn(cls, spec: RobotSpec, n_steps: int = 6, yaw_per_step: float = np.deg2rad(10.0),
             **timing: float) -> FootstepPlan:
        """Turn in place (to the left for a positive ``yaw_per_step``) about the point
        between the feet: the leading foot turns out by ``yaw_per_step``, the trailing
        one closes.  ``n_steps`` (even) counts both."""
        first = "left" if yaw_per_step >= 0 else "right"
        return cls._walk(spec, n_steps, (0.0, 0.0, yaw_per_step), first, closing=True, **timing)

    @classmethod
    def _walk(cls, spec: RobotSpec, n_steps: int, stride: tuple[float, float, float], first_swing: str, *,
              closing: bool, **timing: float) -> FootstepPlan:
        """Footsteps placed about a moving body frame (the point between the feet).

        The frame advances by ``stride`` (its own x, y, yaw) before every step
        (``closing=False``: passing steps) or before every step of the leading foot
        (``closing=True``: out-and-close steps); a foot lands at its stance offset from
        the frame.  The last step of either kind lands beside the other foot."""
        if int(n_steps) != n_steps or n_steps < 2 or (closing and n_steps % 2):
            kind = "an even number ≥ 2" if closing else "an integer ≥ 2"
            raise ValueError(f"n_steps must be {kind}, got {n_steps!r}")
        if not np.all(np.isfinite(stride)):
            raise ValueError(f"step sizes must be finite, got {stride!r}")
        start = standing_footsteps(spec)
        lead = _side_index(first_swing)
        body = np.array([0.5 * (start[0].x + start[1].x), 0.5 * (start[0].y + start[1].y),
                         0.5 * (start[0].yaw + start[1].yaw)])
        offsets = [_rotate(-body[2], np.array([f.x, f.y]) - body[:2]) for f in start]
        steps = []
        for k in range(int(n_steps)):
            side = (lead + k) % 2
            if k < n_steps - 1 and (not closing or side == lead):
                body = _compose(body, np.asarray(stride, dtype=float))
            xy = body[:2] + _rotate(body[2], offsets[side])
            steps.append(Footstep(SIDES[side], float(xy[0]), float(xy[1]), float(body[2])))
        return cls(start=start, steps=tuple(steps), **timing)


def standing_footsteps(spec: RobotSpec) -> tuple[Footstep, Footstep]:
    """The (right, left) sole poses of the standing posture ``spec.stand_qpos``."""
    pos, rot = _standing_soles(_standing_data(spec), spec)
    return tuple(Footstep(side, float(p[0]), float(p[1]), _yaw(R)) for side, p, R in zip(SIDES, pos, rot))


def _standing_data(spec: RobotSpec) -> mujoco.MjData:
    """Kinematics of the standing posture on the nominal model."""
    data = mujoco.MjData(spec.nominal_model)
    data.qpos[:] = spec.stand_qpos
    forward_kinematics(spec.nominal_model, data)
    return data


def _standing_soles(data: mujoco.MjData, spec: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    """Positions (2, 3) and rotations (2, 3, 3) of the (right, left) sole sites."""
    sids = list(spec.sole_site_ids)
    return data.site_xpos[sids].copy(), data.site_xmat[sids].reshape(2, 3, 3).copy()


def _rotate(yaw: float, v: np.ndarray) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _compose(pose: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``pose ⊕ delta`` for planar poses ``(x, y, yaw)`` (delta in the pose's frame)."""
    xy = pose[:2] + _rotate(pose[2], delta[:2])
    return np.array([xy[0], xy[1], pose[2] + delta[2]])


def _yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    """Rotation matrices about z, (…, 3, 3)."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(np.shape(yaw) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _footprint(pose: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Corners (4, 2) of a sole rectangle at ``(x, y, yaw)``."""
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
    return pose[:2] + local @ _rot_z(pose[2])[:2, :2].T


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    """Separating-axis gap between two convex polygons (negative: they overlap)."""
    best = -np.inf
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for n in np.stack([edges[:, 1], -edges[:, 0]], axis=1):
            n = n / np.linalg.norm(n)
            pa, pb = a @ n, b @ n
            best = max(best, pb.min() - pa.max(), pa.min() - pb.max())
    return float(best)


def check_footprints(plan: FootstepPlan, half_extents: np.ndarray, min_gap: float = 0.002) -> None:
    """Raise ``ValueError`` if a landing sole comes within ``min_gap`` of the support sole."""
    feet = np.array([f.pose for f in plan.start])
    for k, step in enumerate(plan.steps):
        s = _side_index(step.side)
        feet[s] = step.pose
        gap = _gap(_footprint(feet[0], half_extents[0]), _footprint(feet[1], half_extents[1]))
        if gap < min_gap:
            raise ValueError(f"step {k} ({step.side} foot to {step.pose.round(4).tolist()}) leaves the soles "
                             f"{gap * 1e3:.1f} mm apart (at least {min_gap * 1e3:.1f} mm needed)")


# ====================================================================== profiles
def smoothstep(s: np.ndarray) -> np.ndarray:
    """Quintic ``0 → 1`` on ``s ∈ [0, 1]`` with zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def swing_bump(s: np.ndarray) -> np.ndarray:
    """Swing-height profile ``64 s³ (1 − s)³``: 0 at lift-off and touch-down with zero
    velocity and acceleration there, 1 at mid-swing."""
    s = np.clip(s, 0.0, 1.0)
    return 64.0 * (s * (1.0 - s)) ** 3


# ====================================================================== trajectories
class _Phase(NamedTuple):
    """One support phase of the timeline, on integer ticks ``[start, end)``."""

    start: int
    end: int
    support: int
    swing: int  # −1 in double support
    feet0: np.ndarray  # (2, 3) (x, y, yaw) at the start
    feet1: np.ndarray  # (2, 3) at the end
    zmp0: np.ndarray  # (2,)
    zmp1: np.ndarray  # (2,)
    shift: tuple[float, float]  # the share of the phase over which the ZMP moves


class PlanTrajectories(NamedTuple):
    """A footstep plan sampled every tick (``T`` ticks)."""

    support: np.ndarray
    """Support-phase codes (T,) int8 (:data:`balance_env.pattern.SUPPORT_PHASES`)."""
    feet: np.ndarray
    """Planar sole poses (T, 2, 3): (x, y, yaw) of (right, left)."""
    swing: np.ndarray
    """Swing envelope of each sole (T, 2): :func:`swing_bump` of the swing phase, 0 on the ground."""
    lift: np.ndarray
    """Height of each sole above the ground (T, 2): ``clearance · swing``."""
    zmp_ref: np.ndarray
    """Reference ZMP (T, 2)."""


def _zmp_point(pose: np.ndarray, side: int, inset: float) -> np.ndarray:
    """The single-support reference ZMP of a sole at ``(x, y, yaw)``: its centre moved
    ``inset`` towards the other foot (the sole's +y for the right foot, −y for the left)."""
    toward = inset if side == 0 else -inset
    return pose[:2] + _rotate(pose[2], np.array([0.0, toward]))


def _phases(plan: FootstepPlan, dt: float, zmp_inset: float) -> list[_Phase]:
    def tick(t: float) -> int:
        return int(round(t / dt))

    feet = np.array([f.pose for f in plan.start])
    between = 0.5 * (feet[0, :2] + feet[1, :2])
    first_support = 1 - _side_index(plan.steps[0].side)
    phases = [_Phase(0, tick(plan.initial_ds), _DOUBLE, -1, feet, feet, between,
                     _zmp_point(feet[first_support], first_support, zmp_inset), (0.5, 1.0))]
    t = plan.initial_ds
    for k, step in enumerate(plan.steps):
        swing = _side_index(step.side)
        support = 1 - swing
        landed = feet.copy()
        landed[swing] = step.pose
        centre = _zmp_point(feet[support], support, zmp_inset)
        code = _RIGHT if support == 0 else _LEFT
        phases.append(_Phase(tick(t), tick(t + plan.ss_time), code, swing, feet, landed, centre, centre,
                             (0.0, 1.0)))
        t += plan.ss_time
        feet = landed
        if k + 1 < len(plan.steps):
            phases.append(_Phase(tick(t), tick(t + plan.ds_time), _DOUBLE, -1, feet, feet, centre,
                                 _zmp_point(feet[swing], swing, zmp_inset), (0.0, 1.0)))
            t += plan.ds_time
    between = 0.5 * (feet[0, :2] + feet[1, :2])
    phases.append(_Phase(tick(t), tick(t + plan.final_ds) + 1, _DOUBLE, -1, feet, feet, phases[-1].zmp1,
                         between, (0.0, 0.5)))
    return phases


def plan_trajectories(plan: FootstepPlan, *, dt: float = 0.001, clearance: float = 0.02,
                      zmp_inset: float = ZMP_INSET) -> PlanTrajectories:
    """Sample ``plan`` every ``dt``: support phases, sole poses and the reference ZMP.

    The swing foot moves in ``(x, y, yaw)`` by :func:`smoothstep` and rises by
    ``clearance ·`` :func:`swing_bump`; the reference ZMP sits in single support at the
    support sole's centre moved ``zmp_inset`` towards the other foot, and moves by
    :func:`smoothstep` between two such points in double support (so it stays inside
    the support polygon: every point of the segment between two points of the hull is
    at least as far inside it as its shallower end)."""
    _positive("dt", dt)
    _positive("clearance", clearance)
    phases = _phases(plan, dt, zmp_inset)
    T = phases[-1].end
    support = np.empty(T, dtype=np.int8)
    feet = np.empty((T, 2, 3))
    swing = np.zeros((T, 2))
    zmp = np.empty((T, 2))
    for ph in phases:
        i = slice(ph.start, ph.end)
        s = (np.arange(ph.start, ph.end) - ph.start) / max(ph.end - ph.start, 1)
        support[i] = ph.support
        feet[i] = ph.feet0 + smoothstep(s)[:, None, None] * (ph.feet1 - ph.feet0)
        if ph.swing >= 0:
            swing[i, ph.swing] = swing_bump(s)
        a, b = ph.shift
        zmp[i] = ph.zmp0 + smoothstep((s - a) / (b - a))[:, None] * (ph.zmp1 - ph.zmp0)
    return PlanTrajectories(support, feet, swing, clearance * swing, zmp)


# ====================================================================== preview control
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
    def design(cls, com_height: float, *, dt: float = 0.001, horizon: float = 1.6, q_e: float = 1.0,
               q_x: float = 0.0, r: float = 1e-6, g: float = G) -> PreviewController:
        """Solve the Riccati equation (``scipy.linalg.solve_discrete_are``) and the
        preview gains for a COG ``com_height`` above the ground.

        Args:
            com_height: ``z_c`` (m).
            dt: design and output period (s).
            horizon: preview length (s); ``N = round(horizon / dt)`` gains.
            q_e: weight of the ZMP error (per tick).
            q_x: weight of the state increment ``Δx`` (all three components).
            r: weight of the jerk increment ``Δu``.
            g: gravity (m/s²).
        """
        for name, v in (("com_height", com_height), ("dt", dt), ("horizon", horizon), ("q_e", q_e), ("r", r),
                        ("g", g)):
            _positive(name, v)
        if not (math.isfinite(q_x) and q_x >= 0.0):
            raise ValueError(f"q_x must be finite and non-negative, got {q_x!r}")
        n_preview = int(round(horizon / dt))
        if n_preview < 1:
            raise ValueError(f"horizon {horizon!r} s is shorter than one period dt = {dt!r} s")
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
            raise ValueError(f"zmp_ref must be a finite (T,) or (T, k) array, got shape {np.shape(zmp_ref)}")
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


# ====================================================================== whole-body IK
class _WalkingIK:
    """Floating-base Gauss–Newton IK on both sole poses, the COG and the trunk orientation.

    Each iteration solves the linearised task with :func:`balance_env.wls.constrained_wls`
    (as :mod:`.posture` does) over the floating base and the leg joints; the arms keep
    their angles."""

    def __init__(self, spec: RobotSpec, *, tol: float, max_iter: int, regularisation: float = 0.1):
        self.spec = spec
        self.model = spec.nominal_model
        self.data = mujoco.MjData(self.model)
        nv = self.model.nv
        free = self.model.body_jntadr[spec.trunk_body_id]
        fd = int(self.model.jnt_dofadr[free])
        legs = np.array(sorted(spec.leg_joints[0] + spec.leg_joints[1]), dtype=int)
        self.legs = legs
        self.cols = np.concatenate([np.arange(fd, fd + 6), spec.dof_adr[legs]])
        self.w_inv = np.concatenate([np.full(6, 1e6), np.ones(len(legs))])  # the base moves freely
        self.stand = spec.stand_joint_angles[legs]
        self.tol, self.max_iter, self.reg = tol, max_iter, regularisation
        self.jp, self.jr = np.zeros((3, nv)), np.zeros((3, nv))
        self.A = np.zeros((18, nv))
        self.e = np.zeros(18)

    def _task(self, q: np.ndarray, feet_pos: np.ndarray, feet_rot: np.ndarray, com: np.ndarray,
              trunk_rot: np.ndarray) -> float:
        """Fill the Jacobian and the error at ``q``; return the largest error."""
        spec, model, data, A, e = self.spec, self.model, self.data, self.A, self.e
        data.qpos[:] = q
        forward_kinematics(model, data)
        for k, sid in enumerate(spec.sole_site_ids):
            r = 6 * k
            mujoco.mj_jacSite(model, data, A[r: r + 3], A[r + 3: r + 6], sid)
            e[r: r + 3] = feet_pos[k] - data.site_xpos[sid]
            e[r + 3: r + 6] = rotation_error(feet_rot[k], data.site_xmat[sid].reshape(3, 3))
        mujoco.mj_jacSubtreeCom(model, data, A[12:15], spec.root_body_id)
        e[12:15] = com - data.subtree_com[spec.root_body_id]
        mujoco.mj_jacBody(model, data, self.jp, A[15:18], spec.trunk_body_id)
        e[15:18] = rotation_error(trunk_rot, data.xmat[spec.trunk_body_id].reshape(3, 3))
        return float(np.max(np.abs(e)))

    def solve(self, q: np.ndarray, feet_pos: np.ndarray, feet_rot: np.ndarray, com: np.ndarray,
              trunk_rot: np.ndarray) -> tuple[np.ndarray, float]:
        """Refine ``q`` (full qpos, modified in place) towards the targets; returns
        ``(q, largest remaining task error)``."""
        qadr = self.spec.qpos_adr[self.legs]
        for _ in range(self.max_iter):
            err = self._task(q, feet_pos, feet_rot, com, trunk_rot)
            if err < self.tol:
                return q, err
            ref = np.zeros(len(self.cols))
            ref[6:] = self.reg * (self.stand - q[qadr])
            dq = np.zeros(self.model.nv)
            dq[self.cols] = constrained_wls(ref, self.w_inv, self.A[:, self.cols], self.e).x
            mujoco.mj_integratePos(self.model, q, dq, 1.0)
        return q, self._task(q, feet_pos, feet_rot, com, trunk_rot)


# ====================================================================== the walk
class WalkingResult(NamedTuple):
    """Everything :func:`plan_walk` computed."""

    pattern: Pattern
    plan: FootstepPlan
    trajectories: PlanTrajectories
    preview: PreviewResult
    """The cart-table COG and ZMP (T, 2)."""
    controller: PreviewController
    qpos: np.ndarray
    """The IK's full configurations (T, nq), floating base included."""
    ik_error: np.ndarray
    """Largest task error (m or rad) left by the IK at each tick (T,)."""


def limit_clearance(spec: RobotSpec, theta: np.ndarray) -> np.ndarray:
    """Per joint, the smallest distance (rad) of ``theta`` (T, n) to either limit (n,)."""
    theta = np.atleast_2d(theta)
    return np.min(np.minimum(theta - spec.lower, spec.upper - theta), axis=0)


def _check_limits(spec: RobotSpec, theta: np.ndarray, margin: float, dt: float) -> None:
    clearance = np.minimum(theta - spec.lower, spec.upper - theta)
    if np.min(clearance) < margin:
        tick, joint = np.unravel_index(np.argmin(clearance), clearance.shape)
        raise ValueError(
            f"the walk needs {spec.joint_names[joint]} at {np.rad2deg(theta[tick, joint]):.1f}° at "
            f"t = {tick * dt:.3f} s, within {np.rad2deg(margin):.0f}° of its limits "
            f"[{np.rad2deg(spec.lower[joint]):.0f}°, {np.rad2deg(spec.upper[joint]):.0f}°]; "
            "take smaller steps, or move the single-support ZMP towards the other foot (zmp_inset)")


class _Targets(NamedTuple):
    """Per-tick IK targets (world frame)."""

    foot_pos: np.ndarray  # (T, 2, 3)
    foot_rot: np.ndarray  # (T, 2, 3, 3)
    com: np.ndarray  # (T, 3)
    trunk_rot: np.ndarray  # (T, 3, 3)


def _targets(stand_rot: np.ndarray, trunk_stand_rot: np.ndarray, traj: PlanTrajectories, com_xy: np.ndarray,
             z_com: float, ground: float) -> _Targets:
    """Soles at their planned poses, flat (their standing tilt ``stand_rot`` turned by
    the planned yaw); the COG at constant height; the trunk at its standing (upright)
    orientation ``trunk_stand_rot``, turned by the feet's mean yaw."""
    tilt = np.einsum("kij,kjl->kil", _rot_z(-np.array([_yaw(R) for R in stand_rot])), stand_rot)
    foot_rot = np.einsum("tkij,kjl->tkil", _rot_z(traj.feet[..., 2]), tilt)
    foot_pos = np.concatenate([traj.feet[..., :2], (ground + traj.lift)[..., None]], axis=2)
    com = np.column_stack([com_xy, np.full(len(com_xy), z_com)])
    trunk_rot = _rot_z(traj.feet[..., 2].mean(axis=1)) @ trunk_stand_rot
    return _Targets(foot_pos, foot_rot, com, trunk_rot)


def _solve_ik(spec: RobotSpec, targets: _Targets, tol: float, max_iter: int,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Full configurations (T, nq) tick by tick, each warm-started from the last; the
    largest task error per tick (T,).  Raises ``RuntimeError`` if a tick does not converge."""
    ik = _WalkingIK(spec, tol=tol, max_iter=max_iter)
    model = spec.nominal_model
    free = model.jnt_qposadr[model.body_jntadr[spec.trunk_body_id]]
    T = len(targets.com)
    qpos, errors = np.empty((T, model.nq)), np.empty(T)
    q = spec.stand_qpos.copy()
    for i in range(T):
        if i:  # predict the base from the COG's motion (the trunk carries most of it)
            q[free: free + 3] += targets.com[i] - targets.com[i - 1]
        q, errors[i] = ik.solve(q, targets.foot_pos[i], targets.foot_rot[i], targets.com[i],
                                targets.trunk_rot[i])
        qpos[i] = q
    if np.max(errors) > 1e-6:
        worst = int(np.argmax(errors))
        raise RuntimeError(f"walking IK did not converge at t = {worst * dt:.3f} s "
                           f"(task error {errors[worst]:.2e})")
    return qpos, errors


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (…, 3, 3) by ``angle`` (…) about the unit ``axis`` (Rodrigues)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    a = np.asarray(angle)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def _roll_swing_soles(spec: RobotSpec, stand: mujoco.MjData, targets: _Targets, theta: np.ndarray,
                      envelope: np.ndarray, fraction: float) -> _Targets:
    """Turn each swing sole about the axis of its leg's last joint (the ankle roll) by
    ``fraction · envelope`` of that joint's excursion from its standing angle in
    ``theta``: the IK then needs that much less of the joint.  ``envelope`` (T, 2) is 0
    with zero slope at lift-off and touch-down, so the sole lands flat.  ``stand``: the
    standing posture's kinematics, where the joint axis is read."""
    model = spec.nominal_model
    foot_rot = targets.foot_rot.copy()
    for k, leg in enumerate(spec.leg_joints):
        last = max(leg, key=lambda j: spec.dof_adr[j])
        jid = model.dof_jntid[spec.dof_adr[last]]
        axis_world = stand.xmat[model.jnt_bodyid[jid]].reshape(3, 3) @ model.jnt_axis[jid]
        axis = stand.site_xmat[spec.sole_site_ids[k]].reshape(3, 3).T @ axis_world  # in the sole frame
        angle = fraction * envelope[:, k] * (spec.stand_joint_angles[last] - theta[:, last])
        foot_rot[:, k] = foot_rot[:, k] @ _axis_rotation(axis, angle)
    return targets._replace(foot_rot=foot_rot)


def plan_walk(
    spec: RobotSpec,
    plan: FootstepPlan | None = None,
    *,
    com_height: float | None = None,
    clearance: float = 0.02,
    zmp_inset: float = ZMP_INSET,
    swing_roll: float = 1.0,
    dt: float = 0.001,
    horizon: float = 1.6,
    q_e: float = 1.0,
    r: float = 1e-6,
    ik_tol: float = 1e-9,
    ik_max_iter: int = 10,
    limit_margin: float = float(np.deg2rad(10.0)),
) -> WalkingResult:
    """Generate a walk and keep the intermediate results.

    Arguments as :func:`walking_pattern`, and:

    Args:
        zmp_inset: how far the single-support reference ZMP sits from the sole's centre
            towards the other foot (m).  The default 2 cm keeps HOAP-1's ankle rolls
            (±18°) 10° inside their limits: with the ZMP at the sole centre the COG
            sways ±3.5 cm, the trunk ±4.5 cm and the support ankle needs 15° of roll.
        swing_roll: the share of the swing ankle's roll that the swing sole takes over
            at mid-swing (:func:`_roll_swing_soles`; 0 keeps it flat).  Costs a second
            IK pass.
        horizon, q_e, r: the preview controller (:meth:`PreviewController.design`).
        ik_tol, ik_max_iter: the IK's task tolerance (m, rad) and iterations per tick.
        limit_margin: the least distance (rad) every joint keeps from its limits.
    """
    plan = plan if plan is not None else FootstepPlan.forward(spec)
    _positive("dt", dt)
    if not 0.0 <= swing_roll <= 1.0:
        raise ValueError(f"swing_roll must lie in [0, 1], got {swing_roll!r}")
    max_inset = float(np.min(spec.sole_half_extents[:, 1])) - 0.005
    if not 0.0 <= zmp_inset <= max_inset:
        raise ValueError(f"zmp_inset must lie in [0, {max_inset:.4f}] m (5 mm inside the sole), "
                         f"got {zmp_inset!r}")
    check_footprints(plan, spec.sole_half_extents)
    stand = _standing_data(spec)
    stand_pos, stand_rot = _standing_soles(stand, spec)
    ground = float(np.mean(stand_pos[:, 2]))
    com0 = stand.subtree_com[spec.root_body_id].copy()
    z_com = com0[2] if com_height is None else _positive("com_height", com_height) + ground
    traj = plan_trajectories(plan, dt=dt, clearance=clearance, zmp_inset=zmp_inset)
    controller = PreviewController.design(z_com - ground, dt=dt, horizon=horizon, q_e=q_e, r=r)
    preview = controller.track(traj.zmp_ref, com0=com0[:2])
    trunk_rot = stand.xmat[spec.trunk_body_id].reshape(3, 3)
    targets = _targets(stand_rot, trunk_rot, traj, preview.com, z_com, ground)
    qpos, errors = _solve_ik(spec, targets, ik_tol, ik_max_iter, dt)
    if swing_roll > 0.0:
        theta = qpos[:, spec.qpos_adr]
        targets = _roll_swing_soles(spec, stand, targets, theta, traj.swing, swing_roll)
        qpos, errors = _solve_ik(spec, targets, ik_tol, ik_max_iter, dt)
    theta = qpos[:, spec.qpos_adr]
    _check_limits(spec, theta, limit_margin, dt)

    T = len(theta)
    zmp = np.column_stack([preview.zmp, np.full(T, ground)])
    fz = np.full(T, spec.total_mass * G)  # m (g + z̈_G) with z̈_G = 0
    pattern = Pattern(dt=dt, theta=theta, com=targets.com, zmp=zmp, fz=fz, support=traj.support,
                      foot_pos=targets.foot_pos, foot_rot=targets.foot_rot, end="hold",
                      joint_names=spec.joint_names)
    return WalkingResult(pattern, plan, traj, preview, controller, qpos, errors)


def walking_pattern(
    spec: RobotSpec,
    plan: FootstepPlan | None = None,
    *,
    com_height: float | None = None,
    clearance: float = 0.02,
    dt: float = 0.001,
    **options: float,
) -> Pattern:
    """A walking :class:`~balance_env.pattern.Pattern`, consistent in the cart-table model.

    Args:
        spec: the robot.
        plan: the footsteps (default :meth:`FootstepPlan.forward`: 10 steps of 4 cm).
        com_height: COG height above the ground (m); default the standing COG's.
        clearance: swing-foot lift at mid-swing (m).
        dt: the pattern period (s); the preview controller is designed at it.
        options: ``zmp_inset`` (m), ``swing_roll``, ``horizon`` (s), ``q_e``, ``r``
            (preview weights), ``ik_tol``, ``ik_max_iter``, ``limit_margin`` (rad):
            see :func:`plan_walk`.

    ``ᶜᵐᵈx_G`` is the preview-control COG at constant height, ``ᶜᵐᵈx_Z`` its cart-table
    ZMP (on the ground), ``ᶜᵐᵈf_z = m g``; ``ᶜᵐᵈθ`` reproduces the COG and both sole
    poses to the IK's tolerance at every tick and stays ``limit_margin`` inside the
    joint limits (a ``ValueError`` otherwise).
    """
    return plan_walk(spec, plan, com_height=com_height, clearance=clearance, dt=dt, **options).pattern


# ====================================================================== checks
class Consistency(NamedTuple):
    """How well a pattern's angles reproduce its COG and soles (per tick, T,)."""

    com: np.ndarray
    """‖COG(θ) − ᶜᵐᵈx_G‖ (m)."""
    foot: np.ndarray
    """Position error of the non-anchored sole (m)."""
    foot_rot: np.ndarray
    """Orientation error of the non-anchored sole (rad)."""


def pattern_consistency(spec: RobotSpec, pattern: Pattern) -> Consistency:
    """Forward kinematics of ``pattern.theta`` with the support sole (the right one in
    double support) placed at its pattern pose; compares the COG and the other sole
    with the pattern.  Independent of the IK that made the pattern."""
    model = spec.nominal_model
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    n = len(pattern)
    com_err, foot_err, rot_err = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        data.qpos[spec.qpos_adr] = pattern.theta[i]
        forward_kinematics(model, data)
        k = 1 if pattern.support[i] == _LEFT else 0
        sk, so = spec.sole_site_ids[k], spec.sole_site_ids[1 - k]
        # world ← model: the rigid map putting sole k at its pattern pose
        R = pattern.foot_rot[i, k] @ data.site_xmat[sk].reshape(3, 3).T
        p = pattern.foot_pos[i, k] - R @ data.site_xpos[sk]
        com_err[i] = np.linalg.norm(R @ data.subtree_com[spec.root_body_id] + p - pattern.com[i])
        foot_err[i] = np.linalg.norm(R @ data.site_xpos[so] + p - pattern.foot_pos[i, 1 - k])
        R_other = R @ data.site_xmat[so].reshape(3, 3)
        rot_err[i] = np.linalg.norm(rotation_error(pattern.foot_rot[i, 1 - k], R_other))
    return Consistency(com_err, foot_err, rot_err)
