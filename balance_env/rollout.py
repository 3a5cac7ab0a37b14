"""The closed loop: one implementation that the environment, the benchmark runner, the
paper reproduction and the tests all run.

One 1 ms tick of :class:`Rollout` is, in this order:

1. the pushes that are due are scheduled (from a push source such as
   :class:`balance_env.pushes.PushGenerator`; scripted pushes are scheduled up front with
   :meth:`Rollout.schedule`);
2. measure: ``sense(sim)`` (default :meth:`Simulation.measure`; the environment adds its
   world's sensor noise here);
3. ``controller.step(meas, now=pattern.sample(tick), nxt=pattern.sample(tick + 1), **kw)``
   with the caller's per-step keyword arguments (the action mode's residuals);
4. ``sim.step(theta)``.

**Fall rule.**  :func:`balance_env.sim.fallen` against ``spec.stand_trunk_height`` is
checked after the last ``sim.step`` of every check period: at the end of each
:meth:`Rollout.advance` (the environment's control step), and every ``check_period``
ticks (default 10 = 10 ms) of :meth:`Rollout.run`.  A physics blow-up or a NaN/inf
servo target from the controller (:class:`balance_env.sim.SimulationUnstable`, raised by
``sim.step`` on the tick it happens) never escapes: it is reported as ``unstable=True``
(and counts as a fall), so a controller whose output goes non-finite is never scored as
surviving.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np

from .controllers import Controller
from .errors import BalanceEnvValueError
from .pattern import Pattern
from .pushes import PushRecord
from .sensors import Measurement
from .sim import Push, Simulation, SimulationUnstable, fallen

__all__ = ["Rollout", "StepStatus", "RolloutResult", "PushSource"]


class PushSource(Protocol):
    """Anything that hands out the pushes due by a time (e.g. :class:`PushGenerator`)."""

    def due(self, t: float) -> list[tuple[Push, PushRecord]]: ...


class StepStatus(NamedTuple):
    """The state after :meth:`Rollout.advance`."""

    meas: Measurement | None
    """``sense(sim)`` after the last tick (``None`` if the physics blew up)."""
    fell: bool
    """The fall rule held after the last tick (always True when ``unstable``)."""
    unstable: bool
    """The physics produced a non-finite or bad state during these ticks."""
    time: float
    """Simulated time (s) after the last tick taken."""


class RolloutResult(NamedTuple):
    """The outcome of :meth:`Rollout.run`."""

    fell: bool
    time_of_fall: float | None
    """Simulated time (s) of the first fall check that found a fall (or of the blow-up)."""
    unstable: bool
    time: float
    """Simulated time (s) when the run stopped."""


class Rollout:
    """A controller driving a :class:`Simulation` along a :class:`Pattern`.

    Args:
        sim: the world (a fresh :class:`Simulation`; the rollout never resets it).
        controller: any :class:`balance_env.controllers.Controller`.
        pattern: the commanded motion, sampled at the simulation's tick.
        sense: ``sense(sim) -> Measurement`` (default: the exact state, ``sim.measure()``).
        pushes: a :class:`PushSource` asked every tick for the pushes due, or ``None``.
        check_period: ticks between fall checks in :meth:`run` (10 = 10 ms).

    Attributes:
        last_theta: the joint targets of the last tick (the pattern's first sample after
            :meth:`reset`).
        last_record: the controller's record of the last tick (``None`` for open loop
            or before the first tick).
        push_log: the :class:`PushRecord` of every push scheduled, in order.
    """

    def __init__(self, sim: Simulation, controller: Controller, pattern: Pattern, *,
                 sense: Callable[[Simulation], Measurement] | None = None,
                 pushes: PushSource | None = None, check_period: int = 10):
        if not (isinstance(check_period, (int, np.integer)) and not isinstance(check_period, bool)
                and check_period >= 1):
            raise BalanceEnvValueError(f"check_period must be a positive number of ticks, got {check_period!r}")
        self.sim, self.controller, self.pattern = sim, controller, pattern
        self.spec = sim.spec
        self.sense = sense if sense is not None else Simulation.measure
        self.pushes = pushes
        self.check_period = int(check_period)
        self.push_log: list[PushRecord] = []
        self.last_theta: np.ndarray = np.asarray(pattern.sample(0).theta, dtype=float)
        self.last_record: Any = None
        self._z0 = self.spec.stand_trunk_height

    # ------------------------------------------------------------------ set-up
    def schedule(self, push: Push, record: PushRecord | None = None) -> None:
        """Schedule a scripted push (and log its record, if given)."""
        self.sim.schedule_push(push)
        if record is not None:
            self.push_log.append(record)

    def reset(self) -> Measurement:
        """Start the controller from the simulation's current state; returns that
        measurement (``sense(sim)``)."""
        meas = self.sense(self.sim)
        sample = self.pattern.sample(0)
        self.controller.reset(meas, sample)
        self.last_record = None
        self.last_theta = np.asarray(sample.theta, dtype=float)
        return meas

    # ------------------------------------------------------------------ ticks
    def _tick(self, controller_kwargs: dict, on_tick) -> None:
        sim = self.sim
        if self.pushes is not None:
            for push, rec in self.pushes.due(sim.time):
                sim.schedule_push(push)
                self.push_log.append(rec)
        tick = sim.tick
        meas = self.sense(sim)
        pattern = self.pattern
        theta, rec = self.controller.step(meas, pattern.sample(tick), pattern.sample(tick + 1), **controller_kwargs)
        self.last_record, self.last_theta = rec, theta
        if on_tick is not None:
            on_tick(self, meas, theta)
        sim.step(theta)

    def fallen(self) -> bool:
        """The fall rule on the simulation's current state."""
        sim = self.sim
        return fallen(self.spec, sim.model, sim.data, self._z0)

    def advance(self, n_ticks: int, **controller_kwargs: Any) -> StepStatus:
        """``n_ticks`` ticks with the same controller keyword arguments, then measure and
        check the fall rule once (the environment's control step)."""
        try:
            for _ in range(n_ticks):
                self._tick(controller_kwargs, None)
            meas = self.sense(self.sim)
            fell = self.fallen()
        except SimulationUnstable:
            return StepStatus(None, True, True, self.sim.time)
        return StepStatus(meas, bool(fell), False, self.sim.time)

    def run(self, duration: float, *, on_tick: Callable[[Rollout, Measurement, np.ndarray], None] | None = None,
            on_check: Callable[[Rollout, StepStatus], None] | None = None, after_fall: float = 0.0,
            **controller_kwargs: Any) -> RolloutResult:
        """Run for ``duration`` seconds (``round(duration / dt)`` ticks).

        ``on_tick(rollout, meas, theta)`` is called every tick between the controller's
        step and ``sim.step`` (the tick's measurement and targets; ``rollout.sim`` is
        still the state they were computed from).  Every ``check_period`` ticks the
        state is measured and the fall rule checked; ``on_check(rollout, status)``
        sees it (including the check that finds the fall).  After the first fall the
        run goes on for ``after_fall`` seconds (for videos), without further checks;
        ``after_fall=0`` stops at once."""
        sim = self.sim
        n = int(round(duration / sim.dt))
        period = self.check_period
        fell_at = None
        try:
            for i in range(n):
                self._tick(controller_kwargs, on_tick)
                if fell_at is None and (i + 1) % period == 0:
                    status = StepStatus(self.sense(sim), bool(self.fallen()), False, sim.time)
                    if on_check is not None:
                        on_check(self, status)
                    if status.fell:
                        fell_at = sim.time
                        if after_fall <= 0:
                            break
                if fell_at is not None and sim.time > fell_at + after_fall:
                    break
        except SimulationUnstable:
            return RolloutResult(True, fell_at if fell_at is not None else sim.time, True, sim.time)
        return RolloutResult(fell_at is not None, fell_at, False, sim.time)
