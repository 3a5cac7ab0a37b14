"""Named controllers: the paper's method, its variants, and open loop.

Every controller satisfies :class:`Controller`: ``reset(measurement, sample)`` and
``step(measurement, now, nxt, **kw) -> (ʳᵉᶠθ, record)``; the closed loop
(:class:`balance_env.rollout.Rollout`) runs any of them the same way.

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
                                  low-passed (``tracking_filter=0.5`` s): its PD no longer
                                  pumps the compliant servos' own mode, the stance sole
                                  stays flat walking on soft servos (docs/diagnosis.md §5)
``cog_jacobian_robust``           every fix of docs/diagnosis.md together: relative
                                  height, half the derivative gain, the ZMP observer and
                                  the tracking filter (``tracking_filter=0.25`` s); the
                                  best analytic controller
================================  ======================================================
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .balancer import Balancer, BalancerConfig
from .errors import BalanceEnvValueError
from .pattern import PatternSample
from .robot import RobotSpec
from .sensors import Measurement

__all__ = ["CONTROLLERS", "Controller", "OpenLoop", "make_controller", "controller_config"]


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
}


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


def controller_config(name: str) -> BalancerConfig | None:
    """The :class:`BalancerConfig` of a named controller (``None`` for open loop)."""
    if name not in CONTROLLERS:
        raise BalanceEnvValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name]


def make_controller(name: str, spec: RobotSpec, **overrides: Any) -> Balancer | OpenLoop:
    """Build a named controller for ``spec``; ``overrides`` replace config fields."""
    cfg = controller_config(name)
    if cfg is None:
        if overrides:
            raise BalanceEnvValueError(f"open_loop takes no options, got {sorted(overrides)}")
        return OpenLoop(spec)
    try:
        cfg = dataclasses.replace(cfg, **overrides)
    except TypeError as exc:
        fields = [f.name for f in dataclasses.fields(BalancerConfig)]
        raise BalanceEnvValueError(f"bad controller option in {sorted(overrides)}; options are {fields}") from exc
    return Balancer(spec, cfg)
