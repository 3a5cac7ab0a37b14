"""The stepping layer: capture steps on top of the method (issue 21, item 1).

A stage between the motion generator and phase 1.  While the robot can hold its capture
point on its planted feet it passes the pattern through untouched (the base controller
runs exactly as without it); when a push throws the capture point out of that region it
takes over the pattern and regenerates it online, so that the base controller (the
paper's balancer, any of its variants, or open loop) keeps running phase 1 and phase 2
on a pattern in which a foot steps to catch the body.

**The estimate.**  The capture point (DCM) ``ξ = x_G + ẋ_G/ω``, ``ω = √(g / z)``, from the
measurement the base controller reads (the world's sensing: oracle or estimated, with
its noise and delay): the COG and its velocity in the world, so that the body tipping
about a sole edge, which the fixed-foot COG Jacobian cannot see, is seen here.

**The decision** (:meth:`Stepper.step`).  In double support, when ``ξ`` lies more than
``trigger_margin`` outside the planted feet's support polygon, step.  Each foot is tried
as the swing foot: with the stance foot's centre of pressure held at the point of its
sole (shrunk by ``cop_inset``) nearest ``ξ``, the LIPM predicts the capture point at
touch-down, ``ξ_T = p + (ξ − p) e^{ω T}`` (``T`` the swing time); the landing spot is
``ξ_T`` moved back towards the stance foot by ``landing_offset``, then kept inside the
reach region (:func:`balance_env.capturability.step_limits`: the leg IK's reach with
both soles flat, the knee's and the ±18° ankle rolls' limits, no foot crossing, and
``foot_clearance`` between the soles), shrunk by ``reach_margin``.  The foot whose spot
needs the least clipping swings (ties: the right).  Up to ``max_steps`` steps follow one
another while ``ξ`` stays out of reach.

**The online pattern.**  During the swing the stance sole keeps its pose, the swing
sole moves from its lift-off pose to the landing spot (horizontally on a minimum-jerk
profile, vertically ``16 h s² (1 − s)²``, apex ``swing_height``, zero velocity at both
ends), and the pattern's COG, ZMP and vertical force stay the standing pattern's: the
base controller keeps the body as it had it relative to the stance sole, and the step
does the catching (the COG-Jacobian solve carries the new swing-sole target tick by
tick; no offline IK).  The landing spot is re-planned from the measured capture point
every tick until ``freeze`` of the swing has passed.  The swing-sole target is adapted
to the body's tilt: it is the desired world pose (flat, at its height above the floor)
seen from the *measured* stance sole and placed relative to the stance sole's pattern
pose, so the foot lands flat where it was sent even when the robot pivots about its
stance toe.  Touch-down is the end of the swing, or earlier the swing sole carrying
``touchdown_force`` of the weight after half of it; the landed sole's pattern pose is
then the measured one (in the floor plane), so that phase 2 does not pull the feet
together or apart.  Then the COG reference moves, on a smooth-step over
``settle_time``, to the middle of the new feet: the robot comes back to standing where
its feet landed.

**Joint pattern.**  A balancer base stays nearest to the standing posture (its phase 2
holds the soles to their pattern poses, so it carries the swing).  Open loop has no
such solve: its stepper (``open_loop_step``, the step alone, without the COG-Jacobian
modification) gets its joint pattern from a kinematic solve of the same kind, the
COG held on the pattern's and the soles on theirs, without feedback.

**Walking.**  Not yet: on a pattern that moves (a walk), the layer passes the pattern
through and never steps (``docs/stepping.md``: what is missing).
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from typing import Any, NamedTuple

import numpy as np

from .capturability import StepLimits, step_limits
from .constants import G, tick_or
from .errors import BalanceEnvValueError
from .options import real
from .pattern import FootTargets, PatternSample
from .phase2 import WholeBodySolver
from .robot_spec import RobotSpec
from .sensors import Measurement
from .support import ConvexPolygon, clamp_to_polygon, convex_hull, edge_margin, shrink_polygon, sole_corners

__all__ = ["StepConfig", "StepState", "StepRecord", "Stepper", "reach_regions", "STEP_PHASES"]

#: The stepping layer's phases: ``idle`` (the pattern passed through), ``swing``, ``settle``
#: (after a touch-down, back to standing), ``stand`` (standing where the feet landed).
STEP_PHASES = ("idle", "swing", "settle", "stand")
_SIDES = ("right", "left")
#: The least COG height (m) the pendulum's ω is computed from (a guard against a degenerate pattern).
_MIN_COM_HEIGHT = 0.01
#: :attr:`StepConfig.settle_reference`'s values.
SETTLE_REFERENCES = ("hold", "touchdown", "pendulum")
#: :attr:`StepConfig.touchdown_frame`'s values.
TOUCHDOWN_FRAMES = ("stance", "measured")


@dataclasses.dataclass(frozen=True)
class StepConfig:
    """How the stepping layer decides and steps (hashable; :class:`Stepper` checks it).

    Attributes:
        swing_time: the swing's duration (s).  HOAP-1's fastest swing for a 6 cm step
            under the 5 rad/s servo limit is about 0.22 s (:func:`step_limits`).
        swing_height: apex of the swing sole above the floor (m).
        trigger_margin: step when the capture point is this far outside the planted
            feet's support polygon (m).  0 steps as soon as the LIPM says the feet
            cannot hold it; the statue holds a little more by tipping (1.26× forward).
        trigger_scale: the polygon is first scaled by this about the middle of the feet: the
            locked-joint statue holds pushes 1.26–1.39× the LIPM's no-step bound by tipping on
            a sole edge (docs/capturability.md), and a step where the statue stands is a risk
            taken for nothing; but a step started late is short (default 1.15, measured on
            development grids between 1.1 and 1.18 with the same outcome; 1.26 loses the
            1.1× backward pushes, 1.0 steps and falls where the statue stands on the diagonals).
        trigger_tilt: also step when the capture point is outside the feet themselves and
            the soles tip by more than this (rad; 0: never): a push just above the statue's
            level tips the robot slowly, its capture point creeping past the scaled polygon
            only when it is too late to step (0.3 s after a 1.05× backward push, the soles
            at 9°).  Off by default: at 4° (development seed 0) it steps, and falls, on the
            back diagonals at 1.0× where the statue stands, and loses 1.1× backward.
        cop_inset: the stance sole's centre of pressure assumed this far inside its
            edge in the prediction (m).
        landing_offset: the landing spot this far behind the predicted capture point,
            towards the stance foot (m): the capture point then lands inside the new
            sole, ahead of its centre.
        capture_tolerance: step only if the predicted capture point lies inside the feet
            after touch-down, or at most this far outside them (m); otherwise stand.
        reach_margin: the reach region shrunk by this much (m).
        foot_clearance: the least gap between the soles (m): no foot crossing or clipping.
        freeze: the fraction of the swing after which the landing spot is no longer
            re-planned.
        touchdown_force: the swing sole's normal force, a fraction of the robot's weight,
            that counts as touch-down after half of the swing.
        settle_time: the COG reference's move to the middle of the new feet (s).
        min_double_support: the least time on both feet before another step (s).
        loaded_fraction: a foot whose sole carries more than this fraction of the measured
            normal force does not swing (the push has put the robot on it).
        max_steps: the most steps taken in one episode.
        replan_period: the landing spot is re-planned every this many ticks of the swing
            (5: at 200 Hz; a tick's re-plan costs about as much as the balancer's tick).
        tilt_adapt: the swing target seen from the measured stance sole (see the module).
        settle_reference: the COG reference after a touch-down, moving on the settle's
            smooth-step to the middle of the feet from: ``hold`` (default) the reference
            the swing had (the standing pattern's COG), ``touchdown`` the measured COG at
            touch-down (kept inside the feet), ``pendulum`` the LIPM's own motion from the
            touch-down state towards the capture point.  Measured (docs/stepping.md):
            ``hold`` survives the largest sagittal pushes; the other two pull less and the
            robot falls after the step.
        touchdown_frame: the landed sole's pattern pose: ``stance`` (default) its measured
            pose relative to the measured stance sole, placed at the stance sole's pattern
            pose; ``measured`` both soles re-anchored at their measured poses.
    """

    swing_time: float = 0.22
    swing_height: float = 0.015
    trigger_margin: float = 0.0
    trigger_scale: float = 1.15
    trigger_tilt: float = 0.0
    cop_inset: float = 0.01
    landing_offset: float = 0.02
    capture_tolerance: float = 0.0
    reach_margin: float = 0.005
    foot_clearance: float = 0.005
    freeze: float = 0.5
    touchdown_force: float = 0.25
    settle_time: float = 0.6
    min_double_support: float = 0.05
    loaded_fraction: float = 0.8
    max_steps: int = 4
    replan_period: int = 5
    tilt_adapt: bool = True
    settle_reference: str = "hold"
    touchdown_frame: str = "stance"

    def check(self) -> StepConfig:
        for name, lo, lo_open in (("swing_time", 0.0, True), ("swing_height", 0.0, False), ("cop_inset", 0.0, False),
                                  ("reach_margin", 0.0, False), ("foot_clearance", 0.0, False),
                                  ("touchdown_force", 0.0, True), ("settle_time", 0.0, True),
                                  ("min_double_support", 0.0, False), ("loaded_fraction", 0.5, False)):
            real(getattr(self, name), name, lo=lo, lo_open=lo_open)
        real(self.trigger_margin, "trigger_margin")
        real(self.trigger_scale, "trigger_scale", lo=1.0)
        real(self.trigger_tilt, "trigger_tilt", lo=0.0, unit="rad")
        real(self.landing_offset, "landing_offset")
        real(self.capture_tolerance, "capture_tolerance")
        real(self.freeze, "freeze", lo=0.0, hi=1.0)
        for name, allowed in (("settle_reference", SETTLE_REFERENCES), ("touchdown_frame", TOUCHDOWN_FRAMES)):
            if getattr(self, name) not in allowed:
                raise BalanceEnvValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, "
                                           f"got {getattr(self, name)!r}")
        if not (isinstance(self.max_steps, int) and not isinstance(self.max_steps, bool) and self.max_steps >= 0):
            raise BalanceEnvValueError(f"max_steps must be a non-negative integer, got {self.max_steps!r}")
        if not (isinstance(self.replan_period, int) and not isinstance(self.replan_period, bool)
                and self.replan_period >= 1):
            raise BalanceEnvValueError(f"replan_period must be a positive number of ticks, got {self.replan_period!r}")
        return self


class StepState(NamedTuple):
    """The stepping layer's state after a tick (the env's observation extras read it)."""

    phase: str
    """One of :data:`STEP_PHASES`."""
    capture_point: np.ndarray
    """The measured capture point (2,), world."""
    landing: np.ndarray
    """The planned (or last) landing spot of the swing sole's centre (2,), world; NaN before any step."""
    time_to_touchdown: float
    """Seconds to the planned touch-down (0 outside a swing)."""
    swing: str | None
    """The swinging (or last swung) foot."""
    steps: int
    """Steps taken so far this episode."""


class StepRecord(NamedTuple):
    """What :meth:`Stepper.step` returns beside the joint targets."""

    base: Any
    """The base controller's record (a :class:`~balance_env.balancer.BalancerRecord`, or ``None``)."""
    state: StepState


# ---------------------------------------------------------------------------- reach
_REACH_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def reach_regions(spec: RobotSpec) -> dict[str, StepLimits]:
    """The reach of each foot from standing (:func:`step_limits`, ``stance`` -> limits;
    about 1 s each, computed once per spec object)."""
    try:
        return _REACH_CACHE[spec]
    except KeyError:
        pass
    out = {side: step_limits(spec, side) for side in _SIDES}
    _REACH_CACHE[spec] = out
    return out


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """``a`` and ``b`` are the same memory (two views of one pattern row, say)."""
    return a is b or (a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
                      and a.shape == b.shape and a.strides == b.strides)


def _min_jerk(s: float) -> float:
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _yaw(rot: np.ndarray) -> float:
    return math.atan2(rot[1, 0], rot[0, 0])


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _log_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation vector of ``R``."""
    c = min(max(0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0), -1.0), 1.0)
    a = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return 0.5 * v if a < 1e-9 else v * (a / (2.0 * math.sin(a)))


def _exp_rotation(v: np.ndarray) -> np.ndarray:
    """The rotation of rotation vector ``v`` (Rodrigues)."""
    a = math.sqrt(float(v @ v))
    if a < 1e-12:
        return np.eye(3)
    k = v / a
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * K + (1.0 - math.cos(a)) * (K @ K)


class _Swing(NamedTuple):
    swing: int
    t0: float
    start: np.ndarray  # (3,) world, the swing sole at lift-off (its pattern pose)
    start_yaw: float


class Stepper:
    """The stepping layer over ``base`` (any :class:`~balance_env.controllers.Controller`).

    Args:
        base: the controller that runs on the (possibly regenerated) pattern.
        spec: the robot.
        config: the :class:`StepConfig`.
        kinematic: regenerate the joint pattern by a kinematic solve (for a base without
            its own whole-body solve: open loop).
        dt: the control tick (s).

    ``step(meas, now, nxt, step_offset=None, **kw)``: ``step_offset`` (2,) m, if given,
    shifts the landing spot (in the stance sole's frame: forward, left) before it is
    kept inside the reach region; zero (or ``None``) is the analytic stepper bit for
    bit.  Other keywords go to the base controller.
    """

    def __init__(self, base: Any, spec: RobotSpec, config: StepConfig | None = None, *,
                 kinematic: bool = False, dt: float | None = None):
        self.base, self.spec = base, spec
        self.config = (config or StepConfig()).check()
        self.dt = float(tick_or(dt))
        self.kinematic = bool(kinematic)
        limits = reach_regions(spec)
        cfg = self.config
        self._reach = {}
        for k, side in enumerate(_SIDES):
            lim = limits[side]
            poly = lim.region()
            # shrink the region, and keep the soles apart by the clearance (beyond the IK's no-overlap limit)
            sign = 1.0 if side == "right" else -1.0  # the other foot lies at +y of a right stance
            inward = (lim.nominal[1] * sign - lim.inward_limit + cfg.foot_clearance) * sign
            self._reach[k] = (shrink_polygon(poly, cfg.reach_margin), inward, sign)
        self._half = np.asarray(spec.sole_half_extents, dtype=float)
        self._weight = spec.total_mass * G
        self._solver = WholeBodySolver(spec) if self.kinematic else None
        self.reset_state()

    # ------------------------------------------------------------------ state
    def reset_state(self) -> None:
        self.phase = "idle"
        self.steps = 0
        self._now_t = 0.0
        self._force = np.zeros(2)
        self._tilt = 0.0
        self._trigger_key = None
        self._ticks = 0
        self._memo = None
        self._swing: _Swing | None = None
        self._landing = np.full(2, np.nan)
        self._landing_yaw = 0.0
        self._xi = np.zeros(2)
        self._feet_pos: np.ndarray | None = None
        self._feet_rot: np.ndarray | None = None
        self._base_sample: PatternSample | None = None
        self._t_double = -math.inf
        self._swing_com = None
        self._com0 = self._rest0 = self._com1 = None
        self._theta_kin = None
        self._stand_theta = None
        self._omega = None  # from the pattern's COG height, at reset

    @property
    def state(self) -> StepState:
        ttd = 0.0
        if self.phase == "swing":
            ttd = max(self._swing.t0 + self.config.swing_time - self._now_t, 0.0)
        # (ξ and the landing spot are fresh arrays whenever they change: no copy needed)
        return StepState(self.phase, self._xi, self._landing, ttd,
                         None if self._swing is None else _SIDES[self._swing.swing], self.steps)

    def reset(self, meas: Measurement, sample: PatternSample) -> None:
        self.reset_state()
        self._now_t = sample.t
        self._omega = math.sqrt(G / max(float(sample.com[2] - sample.zmp[2]), _MIN_COM_HEIGHT))
        self.base.reset(meas, sample)

    # ------------------------------------------------------------------ the tick
    def step(self, meas: Measurement, now: PatternSample, nxt: PatternSample,
             step_offset: np.ndarray | None = None, **kw: Any) -> tuple[np.ndarray, StepRecord]:
        self._now_t = now.t
        w = self._omega
        cv = meas.com_vel
        self._xi = np.array([meas.com[0] + cv[0] / w, meas.com[1] + cv[1] / w])
        self._force = meas.sole_force
        if self.config.trigger_tilt > 0.0:  # the larger sole tilt (rad): the angle of its normal from vertical
            r = meas.sole_rot
            self._tilt = math.acos(min(1.0, float(min(r[0, 2, 2], r[1, 2, 2]))))
        if self.phase == "idle":
            choice = None
            if self._may_step(now, nxt) and self._outside(now.feet.pos, now.feet.rot):
                self._feet_pos = np.array(now.feet.pos, dtype=float)
                self._feet_rot = np.array(now.feet.rot, dtype=float)
                choice = self._choose(step_offset)
            if choice is not None:
                self._take_over(now)
                self._start_swing(meas, now.t, choice)
            else:
                theta, rec = self.base.step(meas, now, nxt, **kw)
                return theta, StepRecord(rec, self.state)
        elif self.phase in ("settle", "stand"):
            if (self.steps < self.config.max_steps and now.t - self._t_double >= self.config.min_double_support
                    and self._outside(self._feet_pos, self._feet_rot)):
                choice = self._choose(step_offset)
                if choice is not None:
                    self._start_swing(meas, now.t, choice)
        if self.phase == "swing":
            self._update_swing(meas, now.t, step_offset)
        s_now, s_nxt = self._samples(meas, now.t, nxt.t)
        theta, rec = self.base.step(meas, s_now, s_nxt, **kw)
        return theta, StepRecord(rec, self.state)

    def _may_step(self, now: PatternSample, nxt: PatternSample) -> bool:
        """Standing patterns only (a static sample on both feet)."""
        return (self.config.max_steps > 0 and now.support == "double" and nxt.support == "double"
                and (_same(now.theta, nxt.theta) or np.array_equal(now.theta, nxt.theta))
                and (_same(now.feet.pos, nxt.feet.pos) or np.array_equal(now.feet.pos, nxt.feet.pos)))

    def _outside(self, pos: np.ndarray, rot: np.ndarray) -> bool:
        """The capture point outside the feet's polygon scaled by ``trigger_scale`` about
        its centre, by more than ``trigger_margin``."""
        key = (pos.__array_interface__["data"][0], rot.__array_interface__["data"][0])
        fresh = key == self._trigger_key and (  # a pattern's arrays are read-only: same memory, same numbers
            not (pos.flags.writeable or rot.flags.writeable)
            or (np.array_equal(pos, self._trigger_pos) and np.array_equal(rot, self._trigger_rot)))
        if not fresh:
            poly = ConvexPolygon(convex_hull(np.vstack([sole_corners(pos[k], rot[k], self._half[k]) for k in (0, 1)])))
            c = 0.5 * (pos[0, :2] + pos[1, :2])
            # per edge (nx, ny, offset) as Python floats: the test below is a few scalar operations
            self._trigger = (tuple(zip(poly._n[:, 0].tolist(), poly._n[:, 1].tolist(), poly._offset.tolist())),
                             float(c[0]), float(c[1]))
            self._trigger_key, self._trigger_pos, self._trigger_rot = key, pos.copy(), rot.copy()
        edges, cx, cy = self._trigger
        cfg = self.config
        xi_x, xi_y = float(self._xi[0]), float(self._xi[1])
        k = 1.0 / cfg.trigger_scale
        x, y = cx + (xi_x - cx) * k, cy + (xi_y - cy) * k
        if min(o - nx * x - ny * y for nx, ny, o in edges) < -cfg.trigger_margin:
            return True
        # beyond the feet themselves while the soles already tip: the statue is going over
        return (cfg.trigger_tilt > 0.0 and min(o - nx * xi_x - ny * xi_y for nx, ny, o in edges) < 0.0
                and self._tilt > cfg.trigger_tilt)

    def _take_over(self, now: PatternSample) -> None:
        """The pattern becomes the layer's own from ``now`` (the feet: set by the decision)."""
        self._base_sample = now
        self._stand_theta = np.array(now.theta, dtype=float)
        self._swing_com = np.array(now.com, dtype=float)
        self._t_settle = now.t
        if self.kinematic:
            self._theta_kin = self._stand_theta.copy()

    # ------------------------------------------------------------------ planning
    def _plan(self, stance: int, offset: np.ndarray | None, remaining: float | None = None,
              margin: bool = True) -> tuple[np.ndarray, float]:
        """The landing spot (2,) for a swing of the foot other than ``stance`` from the
        current capture point, and (``margin``) how far inside the two soles after
        touch-down the LIPM puts the capture point then (m; negative: outside)."""
        cfg = self.config
        pos, rot = self._feet_pos, self._feet_rot
        # the stance sole's centre of pressure: the point of the sole, shrunk by cop_inset, nearest ξ
        Rs = rot[stance][:2, :2]
        h = self._half[stance] - cfg.cop_inset
        q = Rs.T @ (self._xi - pos[stance, :2])
        p = pos[stance, :2] + Rs @ np.array([min(max(q[0], -h[0]), h[0]), min(max(q[1], -h[1]), h[1])])
        xi_t = p + (self._xi - p) * math.exp(self._omega * (cfg.swing_time if remaining is None else remaining))
        centre = pos[stance, :2]
        d = xi_t - centre
        n = math.hypot(d[0], d[1])
        want = xi_t - (cfg.landing_offset * d / n if n > 1e-9 else 0.0)
        yaw = _yaw(rot[stance])
        R = _rz(yaw)[:2, :2]
        local = R.T @ (want - centre)
        if offset is not None:
            local = local + np.asarray(offset, dtype=float)[:2]
        poly, inward, sign = self._reach[stance]
        clipped = clamp_to_polygon(poly, local)
        if sign * clipped[1] < sign * inward:
            clipped = np.array([clipped[0], inward])
        spot = centre + R @ clipped
        if not margin:
            return spot, math.nan
        sole = sole_corners(pos[stance], rot[stance], self._half[stance])
        landed = sole_corners(np.array([spot[0], spot[1], pos[stance, 2]]), rot[stance], self._half[1 - stance])
        return spot, edge_margin(convex_hull(np.vstack([sole, landed])), xi_t)

    def _choose(self, offset) -> tuple[int, np.ndarray] | None:
        """The stance foot and landing spot of the step whose predicted capture point
        lies deepest inside the feet after touch-down; ``None`` if neither is predicted
        to hold it (within ``capture_tolerance``): then standing is the better bet."""
        best = None
        f = self._force
        total = f[0] + f[1]
        for stance in (0, 1):
            if total > 0.0 and f[1 - stance] > self.config.loaded_fraction * total:
                continue  # that foot carries the robot: it cannot swing
            spot, margin = self._plan(stance, offset)
            if best is None or margin > best[1] + 1e-9:
                best = (stance, margin, spot)
        if best is None or best[1] < -self.config.capture_tolerance:
            return None
        return best[0], best[2]

    def _start_swing(self, meas: Measurement, t: float, choice) -> None:
        stance, spot = choice
        if self.phase in ("settle", "stand"):  # a further step: the COG reference held where it is
            self._swing_com = self._com_ref(t)
        swing = 1 - stance
        self._swing = _Swing(swing, t, self._feet_pos[swing].copy(), _yaw(self._feet_rot[swing]))
        self._landing = spot
        self._landing_yaw = _yaw(self._feet_rot[stance])
        self.phase = "swing"
        self._ticks = 0
        self.steps += 1

    def _update_swing(self, meas: Measurement, t: float, offset) -> None:
        cfg, sw = self.config, self._swing
        s = (t - sw.t0) / cfg.swing_time
        self._ticks += 1
        if s < cfg.freeze and self._ticks % cfg.replan_period == 0:
            spot = self._plan(1 - sw.swing, offset, (1.0 - s) * cfg.swing_time, margin=False)[0]
            stance = self._feet_pos[1 - sw.swing, :2]
            # the landing spot only moves further out: the capture point's estimate dips while the stance
            # sole tips, and a step cut short is worse than one a little long
            if np.sum((spot - stance) ** 2) >= np.sum((self._landing - stance) ** 2):
                self._landing = spot
        landed = s >= 1.0 or (s >= 0.5 and meas.sole_force[sw.swing] >= cfg.touchdown_force * self._weight)
        if landed:
            self._touch_down(meas, t)

    def _touch_down(self, meas: Measurement, t: float) -> None:
        sw = self._swing
        k, j = 1 - sw.swing, sw.swing
        if self.config.touchdown_frame == "measured":
            # both soles' pattern poses become their measured ones, in the floor plane (the stance sole may
            # have pivoted on an edge while the other foot swung); the pose phase 2 was holding the swing
            # sole to (relative to the stance sole) blends into the measured one over the settle
            floor = self._feet_pos[k, 2]
            frm_p, frm_R = self._swing_pose(meas, t)
            S_p, S_R = self._feet_pos[k].copy(), self._feet_rot[k].copy()
            for i in (k, j):
                self._feet_pos[i] = (meas.sole_pos[i, 0], meas.sole_pos[i, 1], floor)
                self._feet_rot[i] = _rz(_yaw(meas.sole_rot[i]))
            A = self._feet_rot[k] @ S_R.T
            self._land_from = (self._feet_pos[k] + A @ (frm_p - S_p), A @ frm_R)
        else:  # "stance": the landed sole's measured pose relative to the measured stance sole, in the floor
            # plane, placed relative to the stance sole's pattern pose; the stance sole's pattern pose is kept
            ys, yl = _yaw(meas.sole_rot[k]), _yaw(meas.sole_rot[j])
            rel = _rz(-ys)[:2, :2] @ (meas.sole_pos[j, :2] - meas.sole_pos[k, :2])
            yp = _yaw(self._feet_rot[k])
            self._land_from = self._swing_pose(meas, t)
            self._feet_pos[j, :2] = self._feet_pos[k, :2] + _rz(yp)[:2, :2] @ rel
            self._feet_pos[j, 2] = self._feet_pos[k, 2]
            self._feet_rot[j] = _rz(yp + (yl - ys))
        self._land_to = (self._feet_pos[j].copy(), self._feet_rot[j].copy())
        self._land_rotvec = _log_rotation(self._land_from[1].T @ self._land_to[1])
        self._landing = self._feet_pos[j, :2].copy()
        self.phase = "settle"
        self._t_double = t
        self._t_settle = t
        # the COG reference from here: the pendulum's own motion towards the capture point (held inside
        # the feet), whose rest point then moves to the middle of the feet
        z = self._base_sample.com[2]
        poly = convex_hull(np.vstack([sole_corners(self._feet_pos[i], self._feet_rot[i], self._half[i])
                                      for i in (0, 1)]))
        xi = clamp_to_polygon(poly, self._xi, self.config.cop_inset)
        if self.config.settle_reference == "pendulum":
            self._com0 = np.array([meas.com[0] - xi[0], meas.com[1] - xi[1], 0.0])  # the decaying part
            self._rest0 = np.array([xi[0], xi[1], z])
        elif self.config.settle_reference == "touchdown":  # from the measured COG, held inside the feet
            c = clamp_to_polygon(poly, meas.com, self.config.cop_inset)
            self._com0 = np.zeros(3)
            self._rest0 = np.array([c[0], c[1], z])
        else:  # "hold": from the COG reference of the swing
            self._com0 = np.zeros(3)
            self._rest0 = self._swing_com.copy()
        mid = 0.5 * (self._feet_pos[0] + self._feet_pos[1])
        self._com1 = np.array([mid[0], mid[1], z])

    # ------------------------------------------------------------------ the pattern
    def _blend(self, t: float) -> float:
        """The settle's smooth-step, 0 at touch-down to 1 after ``settle_time``."""
        s = min(max((t - self._t_settle) / self.config.settle_time, 0.0), 1.0)
        return s * s * (3.0 - 2.0 * s)

    def _rest(self, t: float) -> np.ndarray:
        """The pattern's rest point (ZMP) after a touch-down: the capture point, moving to
        the middle of the feet on the settle's smooth-step."""
        return self._rest0 + self._blend(t) * (self._com1 - self._rest0)

    def _com_ref(self, t: float) -> np.ndarray:
        if self.phase == "swing":
            return self._swing_com.copy()
        return self._rest(t) + self._com0 * math.exp(-self._omega * max(t - self._t_settle, 0.0))

    def _swing_pose(self, meas: Measurement, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The swing sole's pattern pose at ``t`` (tilt-adapted)."""
        cfg, sw = self.config, self._swing
        k = 1 - sw.swing
        s = min(max((t - sw.t0) / cfg.swing_time, 0.0), 1.0)
        m = _min_jerk(s)
        pos = np.empty(3)
        pos[:2] = sw.start[:2] + m * (self._landing - sw.start[:2])
        floor = self._feet_pos[k, 2]
        pos[2] = floor + (sw.start[2] - floor) * (1.0 - m) + 16.0 * cfg.swing_height * s * s * (1.0 - s) * (1.0 - s)
        yaw = sw.start_yaw + m * (self._landing_yaw - sw.start_yaw)
        rot = _rz(yaw)
        if cfg.tilt_adapt:
            # desired world pose -> seen from the measured stance sole -> placed at its pattern pose
            Ms_p, Ms_R = meas.sole_pos[k], meas.sole_rot[k]
            Ps_p, Ps_R = self._feet_pos[k], self._feet_rot[k]
            A = Ps_R @ Ms_R.T
            pos = Ps_p + A @ (pos - Ms_p)
            rot = A @ rot
        return pos, rot

    def _sample(self, meas: Measurement, t: float) -> PatternSample:
        base = self._base_sample
        com = self._com_ref(t)
        rest = com if self.phase == "swing" else self._rest(t)
        zmp = np.array([rest[0], rest[1], base.zmp[2]])
        if self.phase == "swing" and t <= self._swing.t0 + self.config.swing_time + 1e-12:
            pos, rot = self._feet_pos.copy(), self._feet_rot.copy()
            pos[self._swing.swing], rot[self._swing.swing] = self._swing_pose(meas, t)
            support = _SIDES[1 - self._swing.swing]
            return PatternSample(t, self._stand_theta, com, zmp, base.fz, support, FootTargets(pos, rot), support)
        pos, rot = self._feet_pos.copy(), self._feet_rot.copy()
        if self.phase == "settle" and self._swing is not None:
            b = self._blend(t)
            j = self._swing.swing
            pos[j] = self._land_from[0] + b * (self._land_to[0] - self._land_from[0])
            rot[j] = self._land_from[1] @ _exp_rotation(b * self._land_rotvec)
        if self.phase == "settle" and self._swing is not None:
            foot = _SIDES[self._swing.swing]  # the flat, loaded sole that just landed: phase 2's fixed one
        else:
            d = np.sum((pos[:, :2] - zmp[None, :2]) ** 2, axis=1)
            foot = "left" if d[1] < d[0] else "right"
        return PatternSample(t, self._stand_theta, com, zmp, base.fz, "double", FootTargets(pos, rot), foot)

    def _samples(self, meas: Measurement, t_now: float, t_nxt: float) -> tuple[PatternSample, PatternSample]:
        memo = self._memo
        hit = memo is not None and memo[0] == t_now and memo[2] == self.phase
        s_now = memo[1] if hit else self._sample(meas, t_now)  # this tick's sample: the last tick's next one
        s_nxt = self._sample(meas, t_nxt)
        if self.phase == "settle" and t_now - self._t_settle >= self.config.settle_time:
            self.phase = "stand"
        if self.kinematic:
            dx = np.asarray(s_nxt.com) - np.asarray(s_now.com)
            r = self._solver.solve(self._theta_kin, self._stand_theta, dx, s_nxt.support_foot, s_nxt.feet)
            self._theta_kin = r.theta_ref
            s_nxt = s_nxt._replace(theta=r.theta_ref)
        self._memo = (t_nxt, s_nxt, self.phase)
        return s_now, s_nxt

    def __getattr__(self, name: str) -> Any:
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)
