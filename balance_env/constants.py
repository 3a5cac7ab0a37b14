"""The package's two physical constants, defined here and nowhere else.

* :data:`TICK`: the nominal control tick, 1 ms (s).  The MJCF builder sets it as the
  simulation's timestep, so one simulation step is one tick of the balancer at 1 kHz;
  the controllers and every planner (standing pattern, footsteps, preview control,
  walking IK) default to it.  A function's ``dt=None`` means this tick.
* :data:`G`: the magnitude of gravity (m/s²) in the controller's nominal model and every
  planner (cart-table model, pendulum gains, the pattern's vertical force ``m g``, the
  load thresholds).  The simulated world's own gravity is its ``MjModel``'s
  ``opt.gravity`` (``0 0 -9.81`` in the bundled MJCFs, e.g. ``assets/hoap1.xml``); a
  slope or a tilting floor tilts that vector (:func:`balance_env.world.floor_gravity`).

The module imports nothing, so every module of the package may import it.
"""

from __future__ import annotations

__all__ = ["TICK", "G", "tick_or"]

TICK: float = 0.001
"""The nominal control tick (s): the simulation's timestep and the balancer's period."""

G: float = 9.81
"""Gravity (m/s²) of the controller's nominal model and of the planners."""


def tick_or(dt: float | None) -> float:
    """``dt`` itself, or :data:`TICK` when ``dt`` is ``None`` (a ``dt=None`` default)."""
    return TICK if dt is None else dt
