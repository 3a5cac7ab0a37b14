"""The balancer: phase 1 (referential COG) then phase 2 (whole-body solve), per tick.

:class:`Balancer` holds its own **nominal** model of the robot (from the
:class:`RobotSpec`), separate from the simulated world, so the world may differ from
what the controller believes (the paper's "modelization errors").  Each 1 ms tick it
takes the measured state and two pattern samples (this tick's, for phase 1, and the
next tick's, for phase 2) and returns ``ʳᵉᶠθ_{i+1}`` with a :class:`BalancerRecord`:
it satisfies :class:`balance_env.controllers.Controller` (its per-step keywords are
``dx_residual``, the environment's residual action, and ``theta_offset``, its
joint-offset action), so
:class:`balance_env.rollout.Rollout` runs it like any other controller.

The COG phase 1 sees is the measured one through the balancer's **COG stages**, and the
targets go out through its **output stages** (:mod:`balance_env.estimates`): the
variant fields of :class:`BalancerConfig` are the recipe :func:`build_stages` makes
them from, in a fixed order (ZMP observer, sole frame, relative height, tracking filter;
then servo damping on the targets: that module's docstring says why).

Support foot rule (:attr:`balance_env.pattern.PatternSample.support_foot`): in single
support, the supporting sole; in double support, the sole nearer the pattern's ZMP
(ties: the right).  Phase 1's state is kept in world
coordinates, so it is continuous across a switch of the support foot.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .constants import G, tick_or
from .errors import BalanceEnvValueError
from .estimates import (  # noqa: F401  (the kernels are importable from here too: scripts and tests use them)
    CogStage,
    OutputStage,
    RelativeHeight,
    ServoDamping,
    SoleFrame,
    TrackingFilter,
    ZMPObserver,
    _damp_targets,
    _gate,
    _in_pattern_sole_frame,
    needs_copy,
)
from .options import real
from .pattern import PatternSample, standing_pattern
from .phase1 import PendulumGains, ReferentialCOG
from .phase2 import WholeBodySolver
from .robot import RobotSpec
from .sensors import Measurement
from .support import ConvexPolygon, support_polygon

__all__ = ["BalancerConfig", "BalancerRecord", "Balancer", "build_stages"]


@dataclasses.dataclass(frozen=True)
class BalancerConfig:
    """How a balancer is built (hashable: the named controllers are defined by it).

    The variant fields (``com_frame``, ``vertical``, ``zmp_correction``,
    ``zmp_correction_limit``, ``tracking_filter``, ``tracking_tolerance``,
    ``servo_damping``) are the recipe of the balancer's stages (:func:`build_stages`).

    Attributes:
        joints: a joint group (``whole_body``, ``legs``, ``ankles``, ``arms``) or a
            sequence of joint names: the joints that take part in phase 2.
        gains: phase-1 gains; default :meth:`PendulumGains.critically_damped` at the
            standing COG height.
        weights: the diagonal of ``W`` (n,); default all ones.
        clamp_zmp: clamp the referential ZMP to the support polygon (a variant; the
            paper's law is unclamped).
        contact_guard: the engineered variant's response to a rotating sole (see
            :class:`Balancer`); off in the paper's method.
        velocity_source: phase 1's carried displacement, ``reference`` (default) or
            ``measured`` (unstable with position servos; kept for comparison).
        limit_margin: how far inside the joint limits phase 2 keeps the joints (rad).
        com_frame: the frame the measured COG is taken in before phase 1 sees it.
            ``support_sole`` (default): the COG relative to the actual support sole,
            placed at the sole's pattern pose: the fixed-foot frame the COG Jacobian
            assumes (what joint encoders measure on a robot that assumes its support
            foot is flat).  ``world``: the COG in the world (what an IMU-aided
            estimate measures); it also sees the whole robot tipping over a sole
            edge, which the fixed-foot model cannot act on (method.md §7, and the
            ``cog_jacobian_world`` controller).
        guard_margin, guard_release: the contact guard's thresholds (m; fraction of
            the sole's smaller half-extent).
        gain_ratio: with ``gains=None``, ``k_p = gain_ratio·ζ`` of
            :meth:`PendulumGains.critically_damped` (default 2, the pure method's).
        damping_scale: with ``gains=None``, the horizontal ``k_d`` times this (default 1).
            Below 1 it keeps phase 1's derivative term from pumping the compliant-servo
            mode (about 3 Hz on HOAP-1 at servo kp 500, docs/diagnosis.md).
        vertical: ``absolute`` (the paper's law: the measured COG height is driven to the
            pattern's) or ``relative``: the COG height offset found at :meth:`Balancer.reset`
            is the model's error, kept as a bias, and only changes of height are fed back
            (a robot whose true COG sits lower than its model's in the same posture is not
            driven onto stretched knees; docs/diagnosis.md).
        zmp_correction: the time constant (s) of the ZMP observer, or 0 (off, the paper's
            law).  When on, the horizontal COG fed to phase 1 is the sensed COG plus an
            offset ``ô`` corrected each tick by the cart-table innovation
            ``ν = x_Z,measured − (x_G + ô − (z_G − z_Z) ẍ_G / g)``, ``ẍ_G`` the change of
            the sensed COG velocity over the tick: at any frequency the measured ZMP
            lies where the true COG's dynamics put it, so a persistent ``ν`` is the COG
            the sensing cannot see (e.g. an estimated COG on a robot with a COM offset);
            ``ô += Δt/τ ν``, a first-order observer of time constant τ.  Corrected only
            on ticks where the soles carry at least half the nominal weight and the
            measured ZMP lies 5 mm inside the support polygon (at the edge the sole tips
            and the relation fails).  (A first version used phase 1's referential ZMP as
            the expectation; the real ZMP lags it through soft servos, and it fell more
            often on soft-servo walking: docs/diagnosis.md.)
        zmp_correction_limit: with the ZMP observer on, the largest horizontal COG error (m)
            the nominal model is believed to have, or 0 (unlimited): the observer's offset
            ``ô`` is kept within this radius.  The cart-table innovation cannot tell a
            COM error from anything else that moves the measured ZMP for long: a floor
            tilting under a robot whose IMU reads its orientation against the floor reads
            as a COG offset of ``h tan α`` (39 mm at 9°, 54 mm at 12° for HOAP-1), and the
            balancer then shifts the body by that much (docs/diagnosis.md §6).  The model
            errors of the benchmark's model-error family make the observer learn 9–15 mm.
        tracking_filter: the time constant τ (s) of the servo-tracking filter, or 0 (off,
            the paper's law).  When on, phase 1 sees the kinematic COG of the balancer's own
            ʳᵉᶠθ_i (its referential COG, through the nominal model, support sole at its
            pattern pose) plus the sensed COG's deviation from it low-passed with time
            constant τ: ``x = x_kin + d̂``, ``d̂ += Δt/τ (x_sensed − x_kin − d̂)``.  The
            persistent part of the deviation (model error, servo sag, a robot pushed off its
            pattern) is fed back as in the paper's law; its fast part, the servos' own
            transient about their targets, is not: with compliant servos phase 1's
            derivative term on the sensed COG closes a loop around the lightly damped servo
            mode and pumps it until the stance sole rocks from edge to edge
            (docs/diagnosis.md §5).  ``x_kin`` is carried as the last tick's kinematic COG
            plus the displacement phase 2 realised (``J_G Δθ = Δx``).
        tracking_tolerance: with the tracking filter on, the servos' tracking tolerance δ (m),
            or 0 (off, every deviation fed back).  Per axis, the filtered deviation ``d̂`` is
            fed back with the weight ``w = clip(|d̂|/δ − 1, 0, 1)``: ``x = x_kin + w d̂``, so
            nothing within δ, all of it beyond 2δ, and a continuous blend between.  Why: in
            the support-sole frame the sensed COG is a function of the measured joint
            angles, so ``d̂`` is the COG effect of the servos' tracking error (plus, with
            the oracle or a disturbed robot, what moved the robot).  Compliant servos sag
            under the gait's load by about a millimetre, and the robot walks with that sag
            (open loop does); fed back through the pendulum law, a gait-periodic error
            corrected with the filter's lag, it tilts the stance sole onto an edge
            (docs/diagnosis.md §6).  A push or a model error moves the COG by several
            millimetres, beyond 2δ, and is fed back in full, as in the paper's law.  The
            ZMP observer's offset, which carries the model error the sensing cannot see,
            is not gated.
        servo_damping: a target-side damping time ``c`` (s), or 0 (off, the paper's law).
            When on, the joint targets sent to the servos are phase 2's ʳᵉᶠθ_{i+1} minus
            ``c (θ̇_measured − θ̇_ref)``, ``θ̇_ref = (ʳᵉᶠθ_{i+1} − ʳᵉᶠθ_i)/Δt``, clipped
            to the joint limits; the balancer's own ʳᵉᶠθ (what phase 2 integrates and
            the tracking filter's kinematics) is unchanged.  A position servo
            ``τ = k_p (u − θ) − k_v θ̇`` then also resists the joints' velocity away from
            the reference with ``k_p c``.  Why: a servo whose stiffness and damping are
            both scaled down (kv/kp kept, the ``walk-soft-servo`` family) has its damping
            ratio scaled by √(scale) (0.45 at kp × 0.2), and the underdamped whole-body
            mode makes the stance sole rock onto an edge and the robot spin in yaw until
            it falls, with or without the balancer (docs/diagnosis.md §7).  Only the
            deviation from the reference velocity is damped, so the pattern's own motion
            is not slowed.
    """

    joints: str | Sequence[str] = "whole_body"
    gains: PendulumGains | None = None
    weights: tuple[float, ...] | None = None
    clamp_zmp: bool = False
    contact_guard: bool = False
    velocity_source: str = "reference"
    limit_margin: float = float(np.deg2rad(1.0))
    com_frame: str = "support_sole"
    guard_margin: float = 0.006
    guard_release: float = 0.05
    gain_ratio: float = 2.0
    damping_scale: float = 1.0
    vertical: str = "absolute"
    zmp_correction: float = 0.0
    zmp_correction_limit: float = 0.0
    tracking_filter: float = 0.0
    tracking_tolerance: float = 0.0
    servo_damping: float = 0.0


class BalancerRecord(NamedTuple):
    dx: np.ndarray
    """Referential COG displacement for the next tick (3,)."""
    com_ref: np.ndarray
    """Kinematic COG of ʳᵉᶠθ_i (world, support sole at its pattern pose)."""
    zmp_ref: np.ndarray
    fz_ref: float
    residual: float
    limited: np.ndarray
    support: str
    guarded: bool


def build_stages(config: BalancerConfig, spec: RobotSpec, *, kinematics: Callable[[PatternSample], np.ndarray],
                 dt: float | None = None) -> tuple[tuple[CogStage, ...], tuple[OutputStage, ...]]:
    """The COG stages and the output stages of a balancer with ``config`` for ``spec``, in
    their fixed order (:mod:`balance_env.estimates`): :class:`ZMPObserver`
    (``zmp_correction > 0``), :class:`SoleFrame` (``com_frame="support_sole"``),
    :class:`RelativeHeight` (``vertical="relative"``), :class:`TrackingFilter`
    (``tracking_filter > 0``); then :class:`ServoDamping` (``servo_damping > 0``).
    ``kinematics(now)``: the kinematic COG of the balancer's ʳᵉᶠθ_i (the tracking
    filter's).  The config is taken as valid (:class:`Balancer` checks it)."""
    dt = float(tick_or(dt))
    stages: list[CogStage] = []
    if config.zmp_correction > 0:
        stages.append(ZMPObserver(config.zmp_correction, float(config.zmp_correction_limit),
                                  min_force=0.5 * spec.total_mass * G, dt=dt))
    if config.com_frame == "support_sole":
        stages.append(SoleFrame())
    if config.vertical == "relative":
        stages.append(RelativeHeight())
    if config.tracking_filter > 0:
        stages.append(TrackingFilter(config.tracking_filter, float(config.tracking_tolerance), kinematics=kinematics,
                                     dt=dt))
    outputs: list[OutputStage] = []
    if config.servo_damping > 0.0:
        outputs.append(ServoDamping(config.servo_damping, spec.lower, spec.upper, dt=dt))
    return tuple(stages), tuple(outputs)


class Balancer:
    """The COG-Jacobian balancer for one robot.

    **Stages.**  :attr:`stages` are the COG stages phase 1's COG comes through,
    :attr:`output_stages` those the joint targets go out through (both built by
    :func:`build_stages` from the config; :meth:`stage` finds one by its class).

    **Contact guard** (``BalancerConfig.contact_guard``, the engineered variant).  The
    COG Jacobian assumes the support sole is fixed to the ground.  When a push tips the
    robot onto a sole edge, the measured ZMP reaches that edge and the sole rotates;
    the COG can then only be decelerated by the ground reaction, not by internal
    motion, and the paper's law (which sees the COG run away and moves it further to
    keep the ZMP where the pattern wants it) turns the ankles and speeds up the fall.
    While the measured ZMP is within ``guard_margin`` of the support polygon's edge,
    the guard therefore stops modifying the motion: the modification ``ʳᵉᶠθ − ᶜᵐᵈθ``
    is frozen and only the pattern's own increment is replayed on top of it (standing,
    the robot holds still as a stiff statue, the strongest posture on a tipping sole;
    walking, it keeps walking open loop), and phase 1 carries the pattern's COG motion.
    When the ZMP is back inside by ``guard_release`` of the sole's smaller half-extent
    the guard releases and the ordinary law resumes.  The residual action is ignored
    while guarded.  The guard looks at the COG of the stages before it (those not
    ``after_guard``); on a guarded tick every stage is told (``hold``) and the later
    stages are not stepped.
    """

    def __init__(self, spec: RobotSpec, config: BalancerConfig | None = None, *, model=None, dt: float | None = None):
        self.spec = spec
        self.config = config = config or BalancerConfig()
        if config.com_frame not in ("support_sole", "world"):
            raise BalanceEnvValueError(f"com_frame must be 'support_sole' or 'world', got {config.com_frame!r}")
        if config.velocity_source not in ("reference", "measured"):
            raise BalanceEnvValueError(f"velocity_source must be 'reference' or 'measured', "
                                       f"got {config.velocity_source!r}")
        if isinstance(config.joints, str):
            joints = spec.joint_group(config.joints)
        else:
            joints = spec.joint_index(list(config.joints))
        self.joints = joints
        if config.vertical not in ("absolute", "relative"):
            raise BalanceEnvValueError(f"vertical must be 'absolute' or 'relative', got {config.vertical!r}")
        real(config.gain_ratio, "gain_ratio", lo=1.0, lo_open=True)
        real(config.damping_scale, "damping_scale", lo=0.0, lo_open=True)
        real(config.zmp_correction, "zmp_correction", lo=0.0, unit="s")
        real(config.tracking_filter, "tracking_filter", lo=0.0, unit="s")
        real(config.tracking_tolerance, "tracking_tolerance", lo=0.0, unit="m")
        if config.tracking_tolerance > 0 and not config.tracking_filter > 0:
            raise BalanceEnvValueError(f"tracking_tolerance={config.tracking_tolerance} needs the tracking filter "
                                       f"(tracking_filter > 0), got tracking_filter={config.tracking_filter}")
        self.nominal_gains = config.gains or self._default_gains()
        real(config.zmp_correction_limit, "zmp_correction_limit", lo=0.0, unit="m")
        if config.zmp_correction_limit > 0 and not config.zmp_correction > 0:
            raise BalanceEnvValueError(f"zmp_correction_limit={config.zmp_correction_limit} needs the ZMP observer "
                                       f"(zmp_correction > 0), got zmp_correction={config.zmp_correction}")
        real(config.servo_damping, "servo_damping", lo=0.0, unit="s")
        self._dt = float(tick_or(dt))
        self.phase1 = ReferentialCOG(spec.total_mass, self.nominal_gains, self._dt,
                                     clamp=config.clamp_zmp, velocity_source=config.velocity_source)
        weights = np.ones(spec.n_joints) if config.weights is None else np.asarray(config.weights, dtype=float)
        self.nominal_weights = weights
        self.phase2 = WholeBodySolver(spec, joints, weights, limit_margin=config.limit_margin, model=model)
        self.theta_ref = spec.stand_joint_angles.copy()
        self.guarded = False
        self._polygon_key = None
        self._polygon = None
        self.stages, self.output_stages = build_stages(config, spec, kinematics=self._kinematic_com, dt=self._dt)
        # the per-tick plan (bound methods, made once): the steps of the stages before the guard and
        # of those after it, the hooks that do something, the output stages' steps
        self._sensing = tuple(st.step for st in self.stages if not st.after_guard)
        self._filters = tuple(st.step for st in self.stages if st.after_guard)
        self._copy_com = needs_copy(self.stages)
        self._hold = tuple(st.hold for st in self.stages if type(st).hold is not CogStage.hold)
        self._solved = tuple(st.solved for st in self.stages if type(st).solved is not CogStage.solved)
        self._outputs = tuple(st.targets for st in self.output_stages)
        self._guard = bool(config.contact_guard)
        self._height = self.stage(RelativeHeight)
        self._need_polygon = config.clamp_zmp or config.contact_guard or self.stage(ZMPObserver) is not None

    def _default_gains(self) -> PendulumGains:
        cfg = self.config
        if cfg.gain_ratio == 2.0:  # the pure method's call, unchanged
            gains = PendulumGains.critically_damped(self._stand_com_height())
        else:
            gains = PendulumGains.critically_damped(self._stand_com_height(), ratio=cfg.gain_ratio)
        if cfg.damping_scale != 1.0:
            gains = gains.scaled((1.0, 1.0, 1.0), (cfg.damping_scale, cfg.damping_scale, 1.0))
        return gains

    def _stand_com_height(self) -> float:
        p = standing_pattern(self.spec)
        return float(p.com[0, 2] - p.zmp[0, 2])

    def stage(self, kind: type) -> CogStage | OutputStage | None:
        """The balancer's stage of class ``kind`` (None: it has none)."""
        return next((st for st in (*self.stages, *self.output_stages) if isinstance(st, kind)), None)

    @property
    def _kin(self) -> np.ndarray | None:
        """The tracking filter's carried kinematic COG of ʳᵉᶠθ (None: none, or to compute)."""
        tracking = self.stage(TrackingFilter)
        return None if tracking is None else tracking.kin

    def _kinematic_com(self, now: PatternSample) -> np.ndarray:
        """The kinematic COG of ʳᵉᶠθ_i (support sole at its pattern pose at ``now``; a copy)."""
        return self.phase2.constraint_system(self.theta_ref, np.zeros(3), now.support_foot, now.feet)[2].copy()

    # ------------------------------------------------------------------ knobs
    def set_gains(self, gains: PendulumGains) -> None:
        self.phase1.set_gains(gains)

    def scale_gains(self, kp_scale: np.ndarray, kd_scale: np.ndarray) -> None:
        """The gains last set (nominal by default) times ``kp_scale``, ``kd_scale`` (3,)."""
        self.phase1.scale_gains(kp_scale, kd_scale)

    def set_weights(self, weights: np.ndarray) -> None:
        self.phase2.set_weights(weights)

    # ------------------------------------------------------------------ loop
    def reset(self, meas: Measurement, sample: PatternSample) -> None:
        """Start at rest from the measured state: ʳᵉᶠθ = measured angles; every stage
        reset in order (the relative height finds its bias from the COG the earlier
        stages pass on); phase 1 starts from the measured COG (world), less that bias."""
        self.theta_ref = np.clip(np.asarray(meas.theta, dtype=float), self.phase2.lo, self.phase2.hi)
        self.guarded = False
        com = np.array(meas.com, dtype=float) if self._copy_com else meas.com
        for stage in self.stages:
            com = stage.reset(com, meas, sample)
        start = meas.com if self._height is None else self._height.unbiased(meas.com)
        self.phase1.reset(start, sample.com)

    def polygon(self, sample: PatternSample) -> ConvexPolygon:
        """The pattern's support polygon at ``sample`` (cached while it is unchanged)."""
        key = (sample.support, sample.feet.pos.tobytes())
        if key != self._polygon_key:
            self._polygon = ConvexPolygon(
                support_polygon(sample.feet.pos, sample.feet.rot, self.spec.sole_half_extents, sample.contact))
            self._polygon_key = key
        return self._polygon

    def step(
        self,
        meas: Measurement,
        now: PatternSample,
        nxt: PatternSample,
        dx_residual: np.ndarray | None = None,
        theta_offset: np.ndarray | None = None,
        posture_offset: np.ndarray | None = None,
    ) -> tuple[np.ndarray, BalancerRecord]:
        """One tick.  ``dx_residual`` (3,), if given, is added to phase 1's COG
        displacement before phase 2 (the residual action of the environment).
        ``theta_offset`` (n, rad), if given, is added to the returned joint targets,
        clipped to the joint limits, *after* phase 2: the balancer's own ʳᵉᶠθ (the
        state phase 2 integrates) is not changed by it, so the offset acts on the
        servos only and the balancer keeps running as without it; an all-zero offset
        returns phase 2's ʳᵉᶠθ bit for bit (the joint-offset action).
        ``posture_offset`` (n, rad), if given, is added to the pattern's next angles
        ``ᶜᵐᵈθ_{i+1}`` that phase 2 stays nearest to: the solve still meets the feet and
        the COG-displacement constraints, so the offset moves the body only within their
        null space (the posture-offset action); zero gives the same solve bit for bit."""
        polygon = self.polygon(now) if self._need_polygon else None
        com = np.array(meas.com, dtype=float) if self._copy_com else meas.com
        if self._sensing:
            for step in self._sensing:
                com = step(com, meas, now, polygon)
        prev = self.theta_ref
        if self._guard:
            self._update_guard(meas, polygon)
            if self.guarded:
                for hold in self._hold:
                    hold()
                theta, rec = self._guarded_step(com, now, nxt)
                if self._outputs:
                    theta = self._targets(theta, prev, meas)
                if theta_offset is None:
                    return theta, rec
                return self._offset(theta, theta_offset), rec
        if self._filters:
            for step in self._filters:
                com = step(com, meas, now, polygon)
        p1 = self.phase1.step(com, now.com, now.zmp, now.fz, polygon)
        dx = p1.dx
        if dx_residual is not None:
            dx = dx + dx_residual
        support = nxt.support_foot
        theta_cmd = nxt.theta if posture_offset is None else nxt.theta + posture_offset
        p2 = self.phase2.solve(self.theta_ref, theta_cmd, dx, support, nxt.feet)
        self.theta_ref = theta = p2.theta_ref
        if self._solved:
            for solved in self._solved:
                solved(p2.com_kin, dx)
        rec = BalancerRecord(dx, p2.com_kin, p1.zmp_ref, p1.fz_ref, p2.residual, p2.limited, support, self.guarded)
        if self._outputs:
            for targets in self._outputs:
                theta = targets(theta, prev, meas)
        if theta_offset is None:
            return theta, rec
        return self._offset(theta, theta_offset), rec

    def _targets(self, theta: np.ndarray, prev: np.ndarray, meas: Measurement) -> np.ndarray:
        """``theta`` through the output stages (``prev``: ʳᵉᶠθ_i)."""
        for targets in self._outputs:
            theta = targets(theta, prev, meas)
        return theta

    def _offset(self, theta: np.ndarray, theta_offset: np.ndarray | None) -> np.ndarray:
        if theta_offset is None:
            return theta
        return np.minimum(np.maximum(theta + theta_offset, self.spec.lower), self.spec.upper)

    def _guarded_step(self, com, now: PatternSample, nxt: PatternSample) -> tuple[np.ndarray, BalancerRecord]:
        """While a sole tips: keep the current modification of the motion frozen and
        replay the pattern's own increment on top of it; phase 1 carries the pattern's
        COG motion so that it resumes smoothly when the guard releases."""
        dx = np.asarray(nxt.com) - np.asarray(now.com)
        self.phase1.reset(com, now.com, dx=dx)
        lo, hi = self.phase2.lo, self.phase2.hi
        self.theta_ref = np.minimum(np.maximum(self.theta_ref + (nxt.theta - now.theta), lo), hi)
        rec = BalancerRecord(dx, np.asarray(com), np.asarray(now.zmp), float(now.fz), 0.0,
                             np.zeros(0, dtype=int), nxt.support_foot, True)
        return self.theta_ref, rec

    def _update_guard(self, meas: Measurement, polygon: ConvexPolygon) -> None:
        if not np.isfinite(meas.zmp[0]):
            self.guarded = True
            return
        margin = polygon.margin(meas.zmp)
        if self.guarded:
            if margin > self.config.guard_release * float(np.min(self.spec.sole_half_extents)):
                self.guarded = False
        elif margin < self.config.guard_margin:
            self.guarded = True
