"""One episode, assembled one way: world → model → simulation → sensor → controller → closed loop.

The environment (:class:`balance_env.env.BalanceEnv` at every reset), the benchmark runner
(:func:`balance_env.benchmark.runner.run_episode`) and the paper's runs
(:func:`balance_env.paper.run`) all build their episode with :func:`assemble`, so that the
same world, controller, pattern and pushes give the same trajectory, whichever runs it.

The world is always a :class:`~balance_env.world.WorldSample`: the model is
:func:`~balance_env.world.build_model` of it, the simulation applies its runtime parts
(``Simulation(..., world=)``), and its ``sensing`` and ``reading_noise`` make the
controller's sensor (:func:`balance_env.sensing.make_sensor`; none where both are off, and
the controller then reads the exact state).  What callers have in another form is turned
into a sample before it gets here: a benchmark scenario's ``world`` dict or its
``mass_factors`` / ``trunk_com_offset`` (:func:`balance_env.world.legacy_world`), the env's
drawn world and its reset options (:meth:`balance_env.world.WorldConfig.draw`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from .controllers import Controller, make_controller
from .pattern import Pattern
from .pushes import PushRecord
from .robot_spec import RobotSpec
from .rollout import PushSource, Rollout
from .sensing import Sensor, make_sensor
from .sim import Push, Simulation
from .world import WorldSample, build_model

__all__ = ["Episode", "assemble", "world_sim"]


class Episode(NamedTuple):
    """The parts of one assembled episode."""

    world: WorldSample
    """The world it simulates."""
    sim: Simulation
    sensor: Sensor | None
    """What the controller reads (``None``: the exact state, ``sim.measure()``)."""
    controller: Controller
    rollout: Rollout
    """The closed loop (not yet reset)."""


def world_sim(spec: RobotSpec, world: WorldSample | dict | None = None, *,
              sensor_rng: np.random.Generator | None = None,
              reading_rng: np.random.Generator | None = None) -> tuple[Simulation, Sensor | None]:
    """The simulation of ``world`` (a sample or its dict; ``None``: the nominal world) and the
    controller's sensor (``None`` where the world senses by oracle without noise).
    ``sensor_rng`` draws the sensing's own noise, ``reading_rng`` the world's reading noise
    (each needed only where there is some)."""
    sample = WorldSample() if world is None else WorldSample.from_dict(world).check(spec)
    sim = Simulation(spec, build_model(spec, sample), world=sample)
    if sample.sensing is None and sample.reading_noise is None:
        return sim, None
    return sim, make_sensor(spec, sample.sensing, sensor_rng, reading_noise=sample.reading_noise,
                            reading_rng=reading_rng)


def assemble(spec: RobotSpec, pattern: Pattern, controller: str | Controller,
             world: WorldSample | dict | None = None, *, sensor_rng: np.random.Generator | None = None,
             reading_rng: np.random.Generator | None = None, pushes: PushSource | None = None,
             scripted: Iterable[Push | tuple[Push, PushRecord | None]] = (), check_period: int = 10) -> Episode:
    """One episode of ``controller`` (a name, :func:`balance_env.controllers.make_controller`,
    or a built :class:`~balance_env.controllers.Controller`) on ``spec`` along ``pattern`` in
    ``world`` (:func:`world_sim`; ``sensor_rng`` and ``reading_rng`` as there).  ``pushes``:
    a push source asked every tick; ``scripted``: pushes scheduled now, each a
    :class:`~balance_env.sim.Push` or ``(push, record)``; ``check_period``: ticks between
    fall checks in :meth:`Rollout.run`.  The closed loop is returned before its reset."""
    sample = WorldSample() if world is None else WorldSample.from_dict(world).check(spec)
    sim, sensor = world_sim(spec, sample, sensor_rng=sensor_rng, reading_rng=reading_rng)
    ctrl = make_controller(controller, spec) if isinstance(controller, str) else controller
    rollout = Rollout(sim, ctrl, pattern, sense=sensor, pushes=pushes, check_period=check_period)
    for push in scripted:
        if isinstance(push, Push):
            rollout.schedule(push)
        else:
            rollout.schedule(*push)
    return Episode(sample, sim, sensor, ctrl, rollout)
