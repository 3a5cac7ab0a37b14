"""Named controllers: the paper's method, its variants, and open loop.

Every controller satisfies :class:`Controller`: ``reset(measurement, sample)`` and
``step(measurement, now, nxt, **kw) -> (ʳᵉᶠθ, record)``; the closed loop
(:class:`balance_env.rollout.Rollout`) runs any of them the same way.

:data:`CONTROLLERS` is the table of the built-in ones (name -> its
:class:`~balance_env.balancer.BalancerConfig`, ``None`` for open loop).
:func:`register_controller` adds one at run time: a ``BalancerConfig`` (a balancer
variant) or a factory ``factory(spec, **options) -> Controller`` (any controller, a
Balancer or not); :func:`controller_names` lists them all and :func:`make_controller`
builds any of them, so that the env, the benchmark and ``balance-evaluate`` take a
registered controller by name like a built-in one.

================================  ======================================================
name                              what it is
================================  ======================================================
``open_loop``                     the pattern replayed (ʳᵉᶠθ = ᶜᵐᵈθ), no balancer
``cog_jacobian``                  the paper's method, whole body (the "pure method")
``legs_only``                     the same law, only the 12 leg joints modified
``ankles_only``                   the same law, only the 4 ankle joints modified
``cog_jacobian_world``            whole body, COG measured in the world frame (sees tipping)
``cog_jacobian_clamped``          whole body, referential ZMP clamped to the support polygon
``cog_jacobian_guarded``          the engineered variant: clamped, plus the contact guard
                                  (see :class:`balance_env.balancer.Balancer`)
``cog_jacobian_zrel``             the pure method, COG height fed back relative to the
                                  offset found at reset (``vertical="relative"``): a robot
                                  lighter or heavier than its model is not driven to the
                                  model's COG height (docs/diagnosis.md, lighter trunk)
``cog_jacobian_soft``             the pure method with half the horizontal derivative gain
                                  (``damping_scale=0.5``): no 3 Hz rocking on soft servos
                                  (docs/diagnosis.md, servos kp 500)
``cog_jacobian_zmp``              ``cog_jacobian_zrel`` plus the pattern-aware ZMP observer
                                  (``zmp_correction=1`` s): corrects a COG estimate that
                                  the model error biases (estimated sensing)
``cog_jacobian_filtered``         the pure method, phase 1 fed the kinematic COG of its
                                  own ʳᵉᶠθ plus the sensed COG's deviation from it
                                  low-passed (``tracking_filter=0.5`` s): its PD does not
                                  pump the compliant servos' own mode, the stance sole
                                  stays flat walking on soft servos (docs/diagnosis.md §5)
``cog_jacobian_robust``           every fix of docs/diagnosis.md together: relative
                                  height, half the derivative gain, the ZMP observer and
                                  the tracking filter (``tracking_filter=0.25`` s); the
                                  best analytic controller on stiff servos
``cog_jacobian_compliant``        ``cog_jacobian_robust`` plus the servo-tracking
                                  tolerance (``tracking_tolerance=0.002`` m): phase 1
                                  ignores the sensed COG's deviation from its own ʳᵉᶠθ
                                  within 2 mm (the sag of compliant servos), feeds it in
                                  full beyond 4 mm; and the ZMP observer's offset kept
                                  within 20 mm (``zmp_correction_limit=0.02``), the model
                                  error it is for, so that a tilting floor is not read
                                  as a 40–50 mm COG error (docs/diagnosis.md §6)
``cog_jacobian_damped``           ``cog_jacobian_compliant`` plus servo damping
                                  (``servo_damping=0.012`` s): the targets also resist
                                  the joints' velocity away from the reference, so
                                  servos softened with their damping (kv/kp kept) are
                                  not underdamped; without it the soft robots rock onto
                                  a sole edge and spin (docs/diagnosis.md §7)
``open_loop_step``                the stepping layer (:mod:`balance_env.stepping`) over
                                  open loop: capture steps alone, the joint pattern from a
                                  kinematic solve, no COG-Jacobian feedback
``cog_jacobian_step``             the stepping layer over the pure method
``cog_jacobian_robust_step``      the stepping layer over ``cog_jacobian_robust``
``cog_jacobian_damped_step``      the stepping layer over ``cog_jacobian_damped`` ("the
                                  stepper" of issue 21)
================================  ======================================================

The stepping controllers are factories (:data:`STEPPING_CONTROLLERS`), not
``BalancerConfig`` entries of :data:`CONTROLLERS`; their options are
:class:`balance_env.stepping.StepConfig`'s fields.
"""

from __future__ import annotations

import collections
import dataclasses
import inspect
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .balancer import Balancer, BalancerConfig
from .constants import tick_or
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import real
from .pattern import PatternSample
from .registries import Registry
from .robot import RobotSpec
from .sensors import Measurement
from .stepping import StepConfig, Stepper

__all__ = ["CONTROLLERS", "STEPPING_CONTROLLERS",
           "Controller", "ControllerFactory", "OpenLoop", "OffsetFilter", "make_controller",
           "controller_config", "register_controller", "unregister_controller", "controller_names",
           "RESERVED_CONTROLLER_NAMES"]


@runtime_checkable
class Controller(Protocol):
    """What the closed loop needs of a controller (1 kHz).

    ``reset(meas, sample)`` starts it from a measured state and the pattern's first
    sample; ``step(meas, now, nxt, **kw)`` returns ``ʳᵉᶠθ_{i+1}`` (joint targets,
    ``spec.joint_names`` order, rad) and a record (``None`` if it keeps none) from this
    tick's measurement and pattern sample and the next tick's sample.  Keyword
    arguments are the controller's own per-step inputs (e.g. ``dx_residual`` of
    :class:`Balancer`, ``theta_offset`` of :class:`OpenLoop`)."""

    def reset(self, meas: Measurement, sample: PatternSample) -> None: ...

    def step(self, meas: Measurement, now: PatternSample, nxt: PatternSample, **kw: Any) -> tuple[np.ndarray, Any]:
        ...


#: ``factory(spec, **options) -> Controller``: what :func:`register_controller` takes
#: besides a ``BalancerConfig`` (``options``: those given to :func:`make_controller`).
ControllerFactory = Callable[..., Controller]

#: The built-in controllers: name -> BalancerConfig (``None``: open loop).
CONTROLLERS: dict[str, BalancerConfig | None] = {
    "open_loop": None,
    "cog_jacobian": BalancerConfig(joints="whole_body"),
    "legs_only": BalancerConfig(joints="legs"),
    "ankles_only": BalancerConfig(joints="ankles"),
    "cog_jacobian_world": BalancerConfig(joints="whole_body", com_frame="world"),
    "cog_jacobian_clamped": BalancerConfig(joints="whole_body", clamp_zmp=True),
    "cog_jacobian_guarded": BalancerConfig(joints="whole_body", clamp_zmp=True, contact_guard=True),
    "cog_jacobian_zrel": BalancerConfig(joints="whole_body", vertical="relative"),
    "cog_jacobian_soft": BalancerConfig(joints="whole_body", damping_scale=0.5),
    "cog_jacobian_zmp": BalancerConfig(joints="whole_body", vertical="relative", zmp_correction=1.0),
    "cog_jacobian_filtered": BalancerConfig(joints="whole_body", tracking_filter=0.5),
    "cog_jacobian_robust": BalancerConfig(joints="whole_body", vertical="relative", damping_scale=0.5,
                                          zmp_correction=1.0, tracking_filter=0.25),
    "cog_jacobian_compliant": BalancerConfig(joints="whole_body", vertical="relative", damping_scale=0.5,
                                             zmp_correction=1.0, zmp_correction_limit=0.02, tracking_filter=0.25,
                                             tracking_tolerance=0.002),
    "cog_jacobian_damped": BalancerConfig(joints="whole_body", vertical="relative", damping_scale=0.5,
                                          zmp_correction=1.0, zmp_correction_limit=0.02, tracking_filter=0.25,
                                          tracking_tolerance=0.002, servo_damping=0.012),
}


def _stepper(base: str) -> ControllerFactory:
    """The factory of the stepping layer (:class:`balance_env.stepping.Stepper`) over the
    named controller ``base``; its options are :class:`~balance_env.stepping.StepConfig`'s
    fields."""

    def factory(spec: RobotSpec, **options: Any) -> Controller:
        fields = [f.name for f in dataclasses.fields(StepConfig)]
        unknown = sorted(set(options) - set(fields))
        if unknown:
            raise BalanceEnvValueError(f"bad stepping option(s) {unknown}; options are {fields}")
        return Stepper(make_controller(base, spec), spec, StepConfig(**options), kinematic=base == "open_loop")

    factory.__name__ = factory.__qualname__ = f"{base}_step"
    return factory


#: The stepping layer over four controllers (:mod:`balance_env.stepping`): name -> factory.
#: ``open_loop_step`` is the step alone, without the COG-Jacobian modification;
#: ``cog_jacobian_damped_step`` is "the stepper" of issue 21 (over the best analytic controller).
STEPPING_CONTROLLERS: dict[str, ControllerFactory] = {
    f"{base}_step": _stepper(base) for base in ("open_loop", "cog_jacobian", "cog_jacobian_robust",
                                                "cog_jacobian_damped")}


class OpenLoop:
    """Replays the pattern: ``ʳᵉᶠθ = ᶜᵐᵈθ``, or with ``theta_offset`` (n, rad) the
    pattern plus that offset, clipped to the joint limits (the pure-RL action)."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec

    def reset(self, meas: Measurement, sample: PatternSample) -> None:
        pass

    def step(self, meas: Measurement, now: PatternSample, nxt: PatternSample,
             theta_offset: np.ndarray | None = None) -> tuple[np.ndarray, None]:
        if theta_offset is None:
            return np.asarray(nxt.theta), None
        return np.clip(nxt.theta + theta_offset, self.spec.lower, self.spec.upper), None


class OffsetFilter:
    """A controller whose ``theta_offset`` (the joint-offset actions) is low-passed at
    1 kHz before it reaches ``inner``: ``s += (dt/τ)(theta_offset − s)`` every tick, from
    ``s = 0`` at reset.  An agent's offsets change every control period; unfiltered, that
    is a step on every servo target each 10 ms, and white steps of 0.1° (std) already make
    the open-loop walk fall in half the walks on HOAP-1 (README, the learned layer).  An
    all-zero offset leaves ``s`` exactly zero, so a zero action stays the pure method bit
    for bit.  Other attributes are the inner controller's."""

    def __init__(self, inner: Controller, tau: float, dt: float | None = None):
        self.inner = inner
        self.tau = real(tau, "action_filter", lo=0.0, lo_open=True, unit="s")
        self._alpha = min(1.0, tick_or(dt) / self.tau)
        self._state: np.ndarray | None = None

    def reset(self, meas: Measurement, sample: PatternSample) -> None:
        self._state = None
        self.inner.reset(meas, sample)

    def step(self, meas: Measurement, now: PatternSample, nxt: PatternSample,
             theta_offset: np.ndarray | None = None, **kw: Any) -> tuple[np.ndarray, Any]:
        if theta_offset is not None:
            if self._state is None:
                self._state = np.zeros(np.shape(theta_offset))
            self._state += self._alpha * (theta_offset - self._state)
            theta_offset = self._state
        return self.inner.step(meas, now, nxt, theta_offset=theta_offset, **kw)

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not yet set (e.g. while unpickling)
            raise AttributeError(name)
        return getattr(self.inner, name)


#: Names that mean something else to the benchmark: ``joint_residual`` is the env's
#: pure-RL mode run with a zero action (:func:`balance_env.benchmark.runner.controller_names`).
RESERVED_CONTROLLER_NAMES = ("joint_residual",)

_REGISTRY: Registry[BalancerConfig | ControllerFactory | None] = Registry(
    "controller", collections.ChainMap(STEPPING_CONTROLLERS, CONTROLLERS), reserved=RESERVED_CONTROLLER_NAMES)


def register_controller(name: str, factory: BalancerConfig | ControllerFactory) -> None:
    """Make a controller available by ``name`` in this process (the env's ``controller=``,
    :func:`make_controller`, the benchmark, ``balance-evaluate --controllers``).

    ``factory`` is a :class:`BalancerConfig` (a variant of the balancer, built as
    :class:`Balancer`; the action modes that act on a balancer take it) or a callable
    ``factory(spec, **options)`` returning any :class:`Controller` (``options``: those
    given to :func:`make_controller`; the benchmark gives none).  A name already taken,
    built in or registered, is a :class:`~balance_env.registries.DuplicateNameError`."""
    if not isinstance(factory, BalancerConfig) and not callable(factory):
        raise BalanceEnvTypeError(f"controller {name!r}: register a BalancerConfig or a function "
                                  f"factory(spec, **options) -> Controller, got {type(factory).__name__}")
    _REGISTRY.register(name, factory)


def unregister_controller(name: str) -> None:
    """Undo :func:`register_controller` (a built-in controller cannot be removed)."""
    _REGISTRY.unregister(name)


def controller_names() -> tuple[str, ...]:
    """Every controller's name: :data:`CONTROLLERS`, then those registered."""
    return _REGISTRY.names()


def controller_config(name: str) -> BalancerConfig | None:
    """The :class:`BalancerConfig` of a named controller (``None`` for open loop and for
    a registered factory)."""
    entry = _REGISTRY.get(name)
    return entry if entry is None or isinstance(entry, BalancerConfig) else None


def make_controller(name: str, spec: RobotSpec, **overrides: Any) -> Controller:
    """Build a named controller for ``spec``; ``overrides`` replace config fields (of a
    registered factory: its keyword arguments)."""
    entry = _REGISTRY.get(name)
    if entry is None:
        if overrides:
            raise BalanceEnvValueError(f"open_loop takes no options, got {sorted(overrides)}")
        return OpenLoop(spec)
    if not isinstance(entry, BalancerConfig):
        return _from_factory(name, entry, spec, overrides)
    try:
        cfg = dataclasses.replace(entry, **overrides)
    except TypeError as exc:
        fields = [f.name for f in dataclasses.fields(BalancerConfig)]
        raise BalanceEnvValueError(f"bad controller option in {sorted(overrides)}; options are {fields}") from exc
    return Balancer(spec, cfg)


def _from_factory(name: str, factory: ControllerFactory, spec: RobotSpec, options: dict) -> Controller:
    if options:
        try:
            inspect.signature(factory).bind(spec, **options)
        except TypeError as exc:
            raise BalanceEnvValueError(f"controller {name!r} does not take the options {sorted(options)}: "
                                       f"{exc}") from exc
        except ValueError:  # no signature to read (a builtin): let the call tell
            pass
    controller = factory(spec, **options)
    if not isinstance(controller, Controller):
        raise BalanceEnvTypeError(f"controller {name!r}: its factory returned a {type(controller).__name__}, "
                                  "which lacks reset(meas, sample) / step(meas, now, nxt, **kw) (a Controller)")
    return controller
