"""The world perturbation: how the simulated robot differs from the controller's model.

:class:`WorldConfig` says how far the world may differ (random link masses, a trunk COM
offset, sensor noise); :func:`world_model` builds the one perturbed ``MjModel`` of an
episode, either drawn from a config with a random generator or fixed by explicit
``mass_factors`` / ``trunk_com_offset`` (the benchmark's scenarios).  The environment
and the benchmark runner both build their worlds with it.  :func:`noisy_measurement`
adds the config's sensor noise to a measurement.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import finite_vector, from_dict, real
from .robot import RobotSpec
from .sensors import Measurement

__all__ = ["WorldConfig", "world_model", "noisy_measurement"]


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """How the simulated robot differs from the controller's nominal model.

    Attributes:
        mass_scale: each link's mass is multiplied by ``1 + U(−mass_scale, mass_scale)``
            (``0 <= mass_scale < 1``).
        com_offset: the trunk's COM is shifted by ``U(−com_offset, com_offset)`` (m) per axis.
        com_noise: std (m) of Gaussian noise on the measured COG, per tick.
        zmp_noise: std (m) of Gaussian noise on the measured ZMP, per tick.
        joint_noise: std (rad) of Gaussian noise on the measured joint angles, per tick.
    """

    mass_scale: float = 0.0
    com_offset: float = 0.0
    com_noise: float = 0.0
    zmp_noise: float = 0.0
    joint_noise: float = 0.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            hi = 1.0 if f.name == "mass_scale" else None
            v = real(getattr(self, f.name), f"world.{f.name}", lo=0.0, hi=hi, hi_open=True)
            object.__setattr__(self, f.name, v)

    @classmethod
    def coerce(cls, value) -> WorldConfig:
        """``None`` (the nominal world), a :class:`WorldConfig` or a dict of its fields."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            return from_dict(cls, value, "world")
        raise BalanceEnvTypeError(f"world must be None, a WorldConfig or a dict, got {type(value).__name__}")

    @property
    def noisy(self) -> bool:
        return bool(self.com_noise or self.zmp_noise or self.joint_noise)


def world_model(spec: RobotSpec, world: WorldConfig | None = None, rng: np.random.Generator | None = None, *,
                mass_factors: Sequence[float] | None = None,
                trunk_com_offset: Sequence[float] | None = None) -> mujoco.MjModel:
    """A fresh perturbed ``MjModel`` of ``spec``.

    Masses: ``mass_factors`` (``model.nbody`` positive numbers multiplying every body's
    mass) if given, else each link's mass times ``1 + U(−s, s)`` drawn from ``rng`` for
    ``s = world.mass_scale > 0`` (body 1 first).  Trunk COM: ``trunk_com_offset`` (3
    numbers, m) if given, else ``U(−c, c, 3)`` from ``rng`` for ``c = world.com_offset > 0``.
    The draws happen in that order (masses, then the offset), so one generator gives one
    world.  ``rng`` is needed only where something is drawn."""
    # TODO(issue 12): the perturbed masses and COM are not propagated to the model's derived
    # constants (mj_setConst); adding it is a physics fix that moves every number, so it
    # belongs to issue 12, not to this restructure.
    world = world or WorldConfig()
    model = spec.make_model()
    needs_rng = (mass_factors is None and world.mass_scale > 0) or (trunk_com_offset is None and world.com_offset > 0)
    if needs_rng and rng is None:
        raise BalanceEnvValueError("world_model needs an rng to draw a perturbed world (mass_scale or com_offset > 0)")
    if mass_factors is not None:
        f = finite_vector(mass_factors, "mass_factors", model.nbody)
        if np.any(f <= 0):
            raise BalanceEnvValueError(f"mass_factors must be {model.nbody} positive numbers, got {mass_factors!r}")
        model.body_mass[:] *= f
    elif world.mass_scale > 0:
        for b in range(1, model.nbody):
            model.body_mass[b] *= 1.0 + rng.uniform(-world.mass_scale, world.mass_scale)
    if trunk_com_offset is not None:
        model.body_ipos[spec.trunk_body_id] += finite_vector(trunk_com_offset, "trunk_com_offset", 3, "m")
    elif world.com_offset > 0:
        model.body_ipos[spec.trunk_body_id] += rng.uniform(-world.com_offset, world.com_offset, 3)
    return model


def noisy_measurement(meas: Measurement, world: WorldConfig, rng: np.random.Generator) -> Measurement:
    """``meas`` with the world's sensor noise added (COG, then ZMP, then joint angles;
    a zero std draws nothing)."""
    if not world.noisy:
        return meas
    w, r = world, rng
    return meas._replace(
        com=meas.com + r.normal(0.0, w.com_noise, 3) if w.com_noise else meas.com,
        zmp=meas.zmp + r.normal(0.0, w.zmp_noise, 3) if w.zmp_noise else meas.zmp,
        theta=meas.theta + r.normal(0.0, w.joint_noise, meas.theta.shape) if w.joint_noise else meas.theta,
    )
