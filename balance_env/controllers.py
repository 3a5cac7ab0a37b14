"""Named controllers: the paper's method, its variants, and open loop.

Every controller has ``reset(measurement, sample)`` and
``step(measurement, now, next) -> (ʳᵉᶠθ, record)``.

========================  ======================================================
name                      what it is
========================  ======================================================
``open_loop``             the pattern replayed (ʳᵉᶠθ = ᶜᵐᵈθ), no balancer
``cog_jacobian``          the paper's method, whole body (the "pure method")
``legs_only``             the same law, only the 12 leg joints modified
``ankles_only``           the same law, only the 4 ankle joints modified
``cog_jacobian_world``    whole body, COG measured in the world frame (sees tipping)
``cog_jacobian_clamped``  whole body, referential ZMP clamped to the support polygon
``cog_jacobian_guarded``  the engineered variant: clamped, plus the contact guard
                          (see :class:`balance_env.balancer.Balancer`)
========================  ======================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .balancer import Balancer, BalancerConfig
from .robot import RobotSpec

__all__ = ["CONTROLLERS", "OpenLoop", "make_controller", "controller_config"]

CONTROLLERS: dict[str, BalancerConfig | None] = {
    "open_loop": None,
    "cog_jacobian": BalancerConfig(joints="whole_body"),
    "legs_only": BalancerConfig(joints="legs"),
    "ankles_only": BalancerConfig(joints="ankles"),
    "cog_jacobian_world": BalancerConfig(joints="whole_body", com_frame="world"),
    "cog_jacobian_clamped": BalancerConfig(joints="whole_body", clamp_zmp=True),
    "cog_jacobian_guarded": BalancerConfig(joints="whole_body", clamp_zmp=True, contact_guard=True),
}


class OpenLoop:
    """Replays the pattern."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec

    def reset(self, meas, sample) -> None:
        pass

    def step(self, meas, now, nxt) -> tuple[np.ndarray, None]:
        return np.asarray(nxt.theta), None


def controller_config(name: str) -> BalancerConfig | None:
    """The :class:`BalancerConfig` of a named controller (``None`` for open loop)."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name]


def make_controller(name: str, spec: RobotSpec, **overrides: Any) -> Balancer | OpenLoop:
    """Build a named controller for ``spec``; ``overrides`` replace config fields."""
    cfg = controller_config(name)
    if cfg is None:
        if overrides:
            raise ValueError(f"open_loop takes no options, got {sorted(overrides)}")
        return OpenLoop(spec)
    import dataclasses

    try:
        cfg = dataclasses.replace(cfg, **overrides)
    except TypeError as exc:
        fields = [f.name for f in dataclasses.fields(BalancerConfig)]
        raise ValueError(f"bad controller option in {sorted(overrides)}; options are {fields}") from exc
    return Balancer(spec, cfg)
