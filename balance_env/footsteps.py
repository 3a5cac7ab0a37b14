"""Footstep plans and their per-tick trajectories: the first two stages of a walk.

1. :class:`FootstepPlan`: where each foot lands (side, x, y, yaw) and the timing
   (step period, double-support fraction, initial and final double support).
2. :func:`plan_trajectories`: per control tick, the support phase, both sole poses
   (smooth swing trajectories with a ``clearance`` bump) and the **reference ZMP**: in
   single support on the support sole (its centre moved :data:`ZMP_INSET` towards the
   other foot, see :mod:`.walking`), moving by a quintic smoothstep from sole to sole
   in double support.

The preview control of the COG is in :mod:`.preview`, the IK and the pattern in
:mod:`.walking`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import mujoco
import numpy as np

from .constants import tick_or
from .errors import BalanceEnvValueError
from .kinematics import forward_kinematics
from .pattern import SUPPORT_PHASES
from .robot_spec import RobotSpec

__all__ = [
    "SIDES",
    "ZMP_INSET",
    "Footstep",
    "FootstepPlan",
    "standing_footsteps",
    "check_footprints",
    "smoothstep",
    "swing_bump",
    "PlanTrajectories",
    "plan_trajectories",
]

#: Default shift (m) of the single-support reference ZMP from the sole centre towards
#: the other foot (see :func:`balance_env.walking.plan_walk`).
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
        raise BalanceEnvValueError(f"{name} must be a finite positive number, got {value!r}")
    return value


def _side_index(side: str) -> int:
    if side not in SIDES:
        raise BalanceEnvValueError(f"footstep side must be 'right' or 'left', got {side!r}")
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
            raise BalanceEnvValueError(f"ds_fraction must lie in (0, 1), got {self.ds_fraction!r}")
        if len(self.start) != 2 or tuple(f.side for f in self.start) != SIDES:
            raise BalanceEnvValueError(f"start must be the (right, left) sole poses (two Footsteps, sides 'right' "
                                       f"then 'left'), got {self.start!r}")
        if not self.steps:
            raise BalanceEnvValueError(f"a footstep plan needs at least one step, got steps={self.steps!r}")
        for k, step in enumerate((*self.start, *self.steps)):
            _side_index(step.side)
            if not np.all(np.isfinite(step.pose)):
                raise BalanceEnvValueError(f"footstep {k} has a non-finite pose (x, y, yaw must be finite): {step!r}")
        for k in range(1, len(self.steps)):
            if self.steps[k].side == self.steps[k - 1].side:
                raise BalanceEnvValueError(f"steps {k - 1} and {k} both swing the {self.steps[k].side} foot; "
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
            raise BalanceEnvValueError(f"n_steps must be {kind}, got {n_steps!r}")
        if not np.all(np.isfinite(stride)):
            raise BalanceEnvValueError(f"step sizes (x, y, yaw) must be finite, got {stride!r}")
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
    """Raise :class:`~balance_env.errors.BalanceEnvValueError` if a landing sole comes within
    ``min_gap`` (m) of the support sole."""
    feet = np.array([f.pose for f in plan.start])
    for k, step in enumerate(plan.steps):
        s = _side_index(step.side)
        feet[s] = step.pose
        gap = _gap(_footprint(feet[0], half_extents[0]), _footprint(feet[1], half_extents[1]))
        if gap < min_gap:
            raise BalanceEnvValueError(f"step {k} ({step.side} foot to {step.pose.round(4).tolist()}) leaves the soles "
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


def plan_trajectories(plan: FootstepPlan, *, dt: float | None = None, clearance: float = 0.02,
                      zmp_inset: float = ZMP_INSET) -> PlanTrajectories:
    """Sample ``plan`` every ``dt`` (s; ``None``: the control tick,
    :data:`balance_env.constants.TICK`): support phases, sole poses and the reference ZMP.

    The swing foot moves in ``(x, y, yaw)`` by :func:`smoothstep` and rises by
    ``clearance ·`` :func:`swing_bump`; the reference ZMP sits in single support at the
    support sole's centre moved ``zmp_inset`` towards the other foot, and moves by
    :func:`smoothstep` between two such points in double support (so it stays inside
    the support polygon: every point of the segment between two points of the hull is
    at least as far inside it as its shallower end)."""
    dt = tick_or(dt)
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
