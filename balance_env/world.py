"""The world: how the simulated robot and its floor differ from the controller's model.

:class:`WorldConfig` is a distribution of worlds (validated), :meth:`WorldConfig.draw`
draws one :class:`WorldSample` from a random generator (every random number of the
episode's world, as plain numbers that round-trip through JSON), and :func:`build_model`
turns a sample into the episode's ``MjModel``: link masses with inertias scaled by the
same factor (same density), COM offsets on every link, servo stiffness / damping /
torque limit and the contact option, then ``mujoco.mj_setConst`` so that every derived
constant (subtree masses, hence the simulator's COG; armature-weighted inverse
inertias) belongs to the perturbed robot.  The runtime parts of a sample (the servo
speed limit as a slew-rate limit on the target, the floor slope and its slow tilt as
tilted gravity) are applied by :class:`balance_env.sim.Simulation` (``world=``).

The nominal sample changes nothing: :func:`build_model` then returns an untouched copy
of the nominal model, and the simulation is bit-identical to one without a world.

Where the defaults and the options' physical values come from:

* masses and COM: the HOAP-1 table in ``assets/hoap1.xml``; ``mass_scale`` and the
  COM offsets are the benchmark's model-error distributions
  (:func:`balance_env.benchmark.suites.model_error_world`);
* servos: ``kp = 2000 N m/rad``, ``kv = 8 N m s/rad``, ``forcerange ±9 N m`` from
  ``hoap1.xml`` (its comment block says why); HOAP's servo speed limit is 5 rad/s
  (:data:`HOAP_JOINT_SPEED_LIMIT`), off by default because the nominal model has none;
* floor: level by default; a slope is gravity tilted in the floor's frame, which for
  the flat infinite plane is physically the same as rotating the floor (the world frame
  *is* the floor frame: pushes, the fall rule's "upright" and the measured orientation
  are relative to the floor, and the ZMP of a statue moves downhill by ``h·tan α``);
* contact: ``"model"`` is the MJCF's setting (pyramidal cone, condim 3, no noslip);
  the other presets of :data:`CONTACT_MODES` are the anti-creep measures MuJoCo's
  documentation recommends (elliptic cone with ``impratio`` > 1, torsional friction by
  ``condim``, ``noslip_iterations``), measured by ``scripts/measure_contact.py``
  (CHANGELOG.md has the table); :data:`RECOMMENDED_CONTACT` is the one chosen.

:func:`world_model` draws and builds in one call (``mass_factors`` / ``trunk_com_offset``
replace those draws, as the env's reset options of the same names do), and
:func:`legacy_world` is the sample of those two options alone (a benchmark scenario
without a ``world``).  The world's own sensor noise (``com_noise``, ``zmp_noise``,
``joint_noise``) is drawn into the sample as :attr:`WorldSample.reading_noise`, which the
episode's sensor adds to every reading (:mod:`balance_env.sensing`, the one place sensor
noise is made).

The module is longer than 400 lines on purpose: the distribution, the sample and the
builder share one list of fields, their units and their checks, and reading them in one
place is what keeps a field from being drawn but never built (or built but not drawn).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from .constants import G
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import finite_vector, from_dict, real, real_range
from .robot_spec import RobotSpec
from .sensing import SensingConfig

__all__ = ["CONTACT_MODES", "RECOMMENDED_CONTACT", "REALISTIC_WORLD",
           "HOAP_JOINT_SPEED_LIMIT", "WorldConfig", "WorldSample",
           "build_model", "world_model", "legacy_world", "floor_gravity"]

HOAP_JOINT_SPEED_LIMIT = 5.0
"""HOAP's servo speed limit (rad/s): ``joint_speed_limit=5.0`` models it."""

CONTACT_MODES = {
    "model": "the MJCF's contact: pyramidal friction cone, condim 3, impratio 1, no noslip pass",
    "elliptic": "elliptic friction cone with impratio 10 (MuJoCo's advice against slip of soft contacts)",
    "noslip": "the model's contact plus 10 noslip iterations (a post-pass that removes tangential creep)",
    "torsional": "condim 4 on every robot geom: torsional friction 0.005 m resists spinning on a contact",
    "elliptic_noslip": "elliptic cone, impratio 10, and 10 noslip iterations",
}
"""Contact presets (``WorldConfig.contact``); see ``scripts/measure_contact.py`` for their slip and cost."""

RECOMMENDED_CONTACT = "elliptic_noslip"
"""The measured choice against creep (CHANGELOG.md, ``scripts/measure_contact.py``): after
1–2.4 N·s no-tip pushes the soles move 0.035 mm at most (the model's contact: 0.50 mm), a
statue on a 5°/10° slope does not creep (model: 0.41 / 1.28 mm/s), yaw after a tip 0.004°
(model 0.15°), at the same cost per tick (61 against 60 µs).  Walking it changes outcomes:
of four 0.9 N·s pushes it falls once (spinning 42° about the vertical) where the model's
creeping feet survive all (one push is no evidence either way).  Not the default: the
nominal model's contact stays as it is (``"model"``), so that the nominal world is
unchanged; suites that want realism name it."""

REALISTIC_WORLD = {"contact": RECOMMENDED_CONTACT, "sensing": {"mode": "estimated"}}
"""The default world of the ``-v2`` ids (a :class:`WorldConfig` dict): the nominal robot,
the contact chosen against creep (:data:`RECOMMENDED_CONTACT`), and the COG **estimated**
through the controller's nominal model from the measured joint angles and IMU, as a real
robot has it (:mod:`balance_env.sensing`), not the simulator's true COG.  Why estimated:
an oracle COG is what no robot has, and it hides exactly the model errors the paper's
method is meant for (a COM offset moves the true COG but not the estimate); on the
nominal robot the two agree, so nothing is lost where the model is right.  No sensor
noise or delay by default: their sizes are robot-specific; add them with ``sensing=``.
A user's ``world=`` replaces this dict as a whole (Gymnasium keyword semantics); keep it
with ``world={**REALISTIC_WORLD, "mass_scale": 0.1}``."""

_DIST = ("kp_scale", "kv_scale", "kp", "kv", "torque_limit", "joint_speed_limit", "slope_deg",
         "slope_direction_deg", "tilt_rate_deg_s", "tilt_max_deg", "tilt_direction_deg")


def _dist(value: Any, name: str, *, lo: float | None = None, lo_open: bool = False, hi: float | None = None,
          unit: str = "", nullable: bool = True, default: str = "") -> tuple[float, float] | None:
    """A fixed number or a range ``(low, high)`` as a ``(low, high)`` tuple (``None`` stays ``None``
    where ``nullable``; elsewhere a clear error at construction, not at the first draw)."""
    if value is None:
        if nullable:
            return None
        raise BalanceEnvTypeError(f"world.{name} must be a number or a range (low, high) of 2 finite numbers"
                                  f"{' ' + unit if unit else ''}, got None (None is not allowed for {name}; "
                                  f"the model's value is {default})")
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()  # a 0-d array is its scalar
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)):
        v = real(value, f"world.{name}", lo=lo, lo_open=lo_open, hi=hi, unit=unit)
        return v, v
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise BalanceEnvTypeError(f"world.{name} must be a number or a range (low, high) of 2 finite numbers"
                                  f"{' ' + unit if unit else ''}, got {value!r} ({type(value).__name__})")
    a, b = real_range(value, f"world.{name}", unit=unit)
    for v in (a, b):
        real(v, f"world.{name}", lo=lo, lo_open=lo_open, hi=hi, unit=unit)
    return a, b


def _draw(d: tuple[float, float] | None, rng: np.random.Generator | None) -> float | None:
    """The fixed value, or ``U(low, high)`` from ``rng`` (a fixed value draws nothing)."""
    if d is None:
        return None
    a, b = d
    return a if a == b else float(rng.uniform(a, b))


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """A distribution of worlds: how far the simulated robot and floor may depart from the model.

    Every actuator and floor field is a number (fixed) or a range ``(low, high)`` drawn
    uniformly per episode; ``None`` keeps the model's value.

    Attributes:
        mass_scale: each link's mass (and its inertia) is multiplied by ``1 + U(−s, s)``
            (``0 <= s < 1``).
        com_offset: the trunk's COM is shifted by ``U(−c, c)`` (m) per axis.
        link_com_offset: every link's COM (trunk included) is shifted by ``U(−c, c)`` (m)
            per axis (drawn after ``com_offset``; both add).
        trunk_com_shift: the trunk's COM is shifted by this much (m) horizontally in a
            uniform direction (drawn last; adds to the other offsets): the model-error
            suites' 25 mm trunk shift as a distribution (training worlds).
        kp_scale: servo stiffness multiplier (> 0; model: 2000 N m/rad on HOAP-1).
        kv_scale: servo damping multiplier (> 0); ``None`` follows ``kp_scale`` (kv/kp kept).
        kp, kv: absolute servo stiffness (N m/rad) / damping (N m s/rad), instead of the
            scales (all servos of the model must share one nominal value).
        torque_limit: servo torque limit (N m, > 0); ``None``: the model's (±9 N m).
        joint_speed_limit: servo speed limit (rad/s, > 0) as a slew-rate limit on the
            servo target; ``None``: none (HOAP's is :data:`HOAP_JOINT_SPEED_LIMIT`).
        slope_deg: floor slope (deg, ``[0, 45)``); ``slope_direction_deg``: its downhill
            direction (deg from the world +x axis, counter-clockwise).
        tilt_rate_deg_s, tilt_max_deg, tilt_direction_deg: a slowly tilting floor, whose
            extra tilt is ``min(rate·t, max)`` towards the given downhill direction.
        contact: a preset of :data:`CONTACT_MODES` (``"model"``: the MJCF's).
        sensing: the controller's sensing (a :class:`~balance_env.sensing.SensingConfig`,
            its dict or a mode name); ``None``: the simulator's exact state (oracle).
        com_noise, zmp_noise, joint_noise: the world's sensor noise (std, m / m / rad,
            per reading), added after the sensing: a drawn sample carries them as its
            :attr:`WorldSample.reading_noise`.
    """

    mass_scale: float = 0.0
    com_offset: float = 0.0
    link_com_offset: float = 0.0
    trunk_com_shift: float = 0.0
    kp_scale: Any = 1.0
    kv_scale: Any = None
    kp: Any = None
    kv: Any = None
    torque_limit: Any = None
    joint_speed_limit: Any = None
    slope_deg: Any = 0.0
    slope_direction_deg: Any = 0.0
    tilt_rate_deg_s: Any = 0.0
    tilt_max_deg: Any = 0.0
    tilt_direction_deg: Any = 0.0
    contact: str = "model"
    sensing: Any = None
    com_noise: float = 0.0
    zmp_noise: float = 0.0
    joint_noise: float = 0.0

    def __post_init__(self):
        s = object.__setattr__
        s(self, "mass_scale", real(self.mass_scale, "world.mass_scale", lo=0.0, hi=1.0, hi_open=True))
        for name in ("com_offset", "link_com_offset", "trunk_com_shift", "com_noise", "zmp_noise", "joint_noise"):
            s(self, name, real(getattr(self, name), f"world.{name}", lo=0.0,
                               unit="rad" if name == "joint_noise" else "m"))
        pos = {"lo": 0.0, "lo_open": True}
        checks = {"kp_scale": pos, "kv_scale": pos, "kp": {**pos, "unit": "N m/rad"},
                  "kv": {**pos, "unit": "N m s/rad"}, "torque_limit": {**pos, "unit": "N m"},
                  "joint_speed_limit": {**pos, "unit": "rad/s"},
                  "slope_deg": {"lo": 0.0, "hi": 45.0, "unit": "deg"}, "slope_direction_deg": {"unit": "deg"},
                  "tilt_rate_deg_s": {"lo": 0.0, "unit": "deg/s"}, "tilt_max_deg": {"lo": 0.0, "hi": 45.0,
                                                                                      "unit": "deg"},
                  "tilt_direction_deg": {"unit": "deg"}}
        defaults = {"kp_scale": "1.0", "slope_deg": "0.0", "slope_direction_deg": "0.0", "tilt_rate_deg_s": "0.0",
                    "tilt_max_deg": "0.0", "tilt_direction_deg": "0.0"}
        for name, kw in checks.items():
            s(self, name, _dist(getattr(self, name), name, nullable=name not in defaults,
                                default=defaults.get(name, ""), **kw))
        if self.kp is not None and self.kp_scale != (1.0, 1.0):
            raise BalanceEnvValueError(f"world: give kp (absolute) or kp_scale, not both; got kp={self.kp}, "
                                       f"kp_scale={self.kp_scale}")
        if self.kv is not None and self.kv_scale is not None:
            raise BalanceEnvValueError(f"world: give kv (absolute) or kv_scale, not both; got kv={self.kv}, "
                                       f"kv_scale={self.kv_scale}")
        if not isinstance(self.contact, str) or self.contact not in CONTACT_MODES:
            raise BalanceEnvValueError(f"world.contact must be one of {sorted(CONTACT_MODES)}, got {self.contact!r}")
        s(self, "sensing", _sensing(self.sensing))

    @classmethod
    def coerce(cls, value) -> WorldConfig:
        """``None`` (the nominal world), a :class:`WorldConfig` or a dict of its fields."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            return from_dict(cls, value, "world", lists_to_tuples=False)
        raise BalanceEnvTypeError(f"world must be None, a WorldConfig or a dict, got {type(value).__name__}")

    def as_dict(self) -> dict:
        """The fields as plain JSON types (ranges as ``[low, high]``; ``coerce`` reads it back)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
        d["sensing"] = None if self.sensing is None else self.sensing.as_dict()
        return d

    @property
    def noisy(self) -> bool:
        """Does the world's sensor noise (``com_noise``, ``zmp_noise``, ``joint_noise``) draw anything?"""
        return bool(self.com_noise or self.zmp_noise or self.joint_noise)

    def draw(self, spec: RobotSpec, rng: np.random.Generator | None = None, *,
             mass_factors: Sequence[float] | None = None,
             trunk_com_offset: Sequence[float] | None = None) -> WorldSample:
        """One world of this distribution for ``spec``.

        Draw order (a fixed value draws nothing): link masses (``nbody − 1`` uniforms,
        body 1 first), trunk COM offset (3), link COM offsets (``(nbody − 1) × 3``), then
        ``kp``, ``kv``, torque limit, speed limit, slope, slope direction, tilt rate,
        tilt maximum, tilt direction, the direction of ``trunk_com_shift``.  ``mass_factors``
        (``nbody`` positive numbers) and ``trunk_com_offset`` (3 numbers, m) replace the
        first two draws (the benchmark's fixed scenarios).  ``rng`` is needed only where something is drawn."""
        if rng is None and self._draws(mass_factors is None, trunk_com_offset is None):
            raise BalanceEnvValueError("WorldConfig.draw needs an rng: this world draws random numbers "
                                       f"({self})")
        nbody = spec.template.nbody
        factors = None
        if mass_factors is not None:
            factors = _positive(mass_factors, "mass_factors", nbody)
        elif self.mass_scale > 0:
            factors = np.ones(nbody)
            for b in range(1, nbody):
                factors[b] = 1.0 + rng.uniform(-self.mass_scale, self.mass_scale)
        offsets = None
        if trunk_com_offset is not None:
            offsets = np.zeros((nbody, 3))
            offsets[spec.trunk_body_id] = finite_vector(trunk_com_offset, "trunk_com_offset", 3, "m")
        elif self.com_offset > 0:
            offsets = np.zeros((nbody, 3))
            offsets[spec.trunk_body_id] = rng.uniform(-self.com_offset, self.com_offset, 3)
        if self.link_com_offset > 0:
            offsets = np.zeros((nbody, 3)) if offsets is None else offsets
            offsets[1:] += rng.uniform(-self.link_com_offset, self.link_com_offset, (nbody - 1, 3))
        kp_nominal, kv_nominal = _servo_nominal(spec)
        for given, nominal, label in ((self.kp, kp_nominal, "kp"), (self.kv, kv_nominal, "kv")):
            if given is not None and not (math.isfinite(nominal) and nominal > 0):
                raise BalanceEnvValueError(f"world.{label} (absolute) needs a robot whose servos share one positive "
                                           f"nominal {label}; robot {spec.name!r} has not: give {label}_scale instead")
        if self.kp is not None:
            kp_scale = _draw(self.kp, rng) / kp_nominal
        else:
            kp_scale = _draw(self.kp_scale, rng)
        if self.kv is not None:
            kv_scale = _draw(self.kv, rng) / kv_nominal
        elif self.kv_scale is not None:
            kv_scale = _draw(self.kv_scale, rng)
        else:
            kv_scale = kp_scale
        torque_limit, speed_limit = _draw(self.torque_limit, rng), _draw(self.joint_speed_limit, rng)
        slope, slope_dir = _draw(self.slope_deg, rng), _draw(self.slope_direction_deg, rng)
        tilt_rate, tilt_max = _draw(self.tilt_rate_deg_s, rng), _draw(self.tilt_max_deg, rng)
        tilt_dir = _draw(self.tilt_direction_deg, rng)
        if self.trunk_com_shift > 0:
            phi = float(rng.uniform(0.0, 2 * np.pi))
            offsets = np.zeros((nbody, 3)) if offsets is None else offsets
            offsets[spec.trunk_body_id, :2] += self.trunk_com_shift * np.array([np.cos(phi), np.sin(phi)])
        return WorldSample(
            mass_factors=None if factors is None else tuple(float(f) for f in factors),
            com_offsets=None if offsets is None else tuple(tuple(float(x) for x in row) for row in offsets),
            kp_scale=kp_scale, kv_scale=kv_scale,
            torque_limit=torque_limit, joint_speed_limit=speed_limit,
            slope_deg=slope, slope_direction_deg=slope_dir,
            tilt_rate_deg_s=tilt_rate, tilt_max_deg=tilt_max,
            tilt_direction_deg=tilt_dir,
            contact=self.contact, sensing=self.sensing,
            reading_noise=(self.com_noise, self.zmp_noise, self.joint_noise) if self.noisy else None)

    def _draws(self, masses: bool, trunk: bool) -> bool:
        if ((masses and self.mass_scale > 0) or (trunk and self.com_offset > 0) or self.link_com_offset > 0
                or self.trunk_com_shift > 0):
            return True
        return any(d is not None and d[0] != d[1] for d in (getattr(self, n) for n in _DIST))


@dataclasses.dataclass(frozen=True)
class WorldSample:
    """One drawn world, every number fixed (``as_dict`` / ``from_dict`` round-trip through JSON).

    Attributes:
        mass_factors: ``nbody`` factors on the bodies' masses and inertias (``None``: nominal).
        com_offsets: ``nbody × 3`` COM shifts (m, body frame; ``None``: none).
        kp_scale, kv_scale: servo stiffness and damping multipliers.
        torque_limit: servo torque limit (N m) or ``None`` (the model's).
        joint_speed_limit: servo target slew limit (rad/s) or ``None``.
        slope_deg, slope_direction_deg, tilt_rate_deg_s, tilt_max_deg, tilt_direction_deg:
            the floor (see :class:`WorldConfig`).
        contact: a :data:`CONTACT_MODES` preset.
        sensing: a :class:`~balance_env.sensing.SensingConfig`, or ``None`` (the exact oracle).
        reading_noise: ``(com, zmp, joint)`` std (m, m, rad) of Gaussian noise added to
            the COG, the ZMP and the joint angles of every reading the controller gets,
            after the sensing, a fresh draw per reading (:class:`balance_env.sensing.Sensor`;
            :class:`WorldConfig`'s ``com_noise``, ``zmp_noise``, ``joint_noise``), or
            ``None`` (none; all-zero stds are ``None``).  Left out of :meth:`as_dict` when
            ``None``, so a world without it has the dict (and the scenario hash) it always had.
    """

    mass_factors: tuple[float, ...] | None = None
    com_offsets: tuple[tuple[float, float, float], ...] | None = None
    kp_scale: float = 1.0
    kv_scale: float = 1.0
    torque_limit: float | None = None
    joint_speed_limit: float | None = None
    slope_deg: float = 0.0
    slope_direction_deg: float = 0.0
    tilt_rate_deg_s: float = 0.0
    tilt_max_deg: float = 0.0
    tilt_direction_deg: float = 0.0
    contact: str = "model"
    sensing: SensingConfig | None = None
    reading_noise: tuple[float, float, float] | None = None

    def __post_init__(self):
        s = object.__setattr__
        if self.reading_noise is not None:
            noise = finite_vector(self.reading_noise, "world.reading_noise", 3, "COG m, ZMP m, joints rad")
            if np.any(noise < 0):
                raise BalanceEnvValueError(f"world.reading_noise must be 3 standard deviations >= 0 (COG m, ZMP m, "
                                           f"joints rad), got {self.reading_noise!r}")
            s(self, "reading_noise", tuple(float(x) for x in noise) if np.any(noise > 0) else None)
        if self.mass_factors is not None:
            f = _positive(self.mass_factors, "world.mass_factors", len(self.mass_factors))
            s(self, "mass_factors", tuple(float(x) for x in f))
        if self.com_offsets is not None:
            try:
                a = np.asarray(self.com_offsets, dtype=float)
            except (TypeError, ValueError) as exc:
                raise BalanceEnvTypeError(f"world.com_offsets must be nbody rows of 3 numbers (m), "
                                          f"got {self.com_offsets!r}") from exc
            if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
                raise BalanceEnvValueError(f"world.com_offsets must be nbody rows of 3 finite numbers (m), "
                                           f"got {self.com_offsets!r}")
            s(self, "com_offsets", tuple(tuple(float(x) for x in row) for row in a))
        for name in ("kp_scale", "kv_scale"):
            s(self, name, real(getattr(self, name), f"world.{name}", lo=0.0, lo_open=True))
        for name, unit in (("torque_limit", "N m"), ("joint_speed_limit", "rad/s")):
            if getattr(self, name) is not None:
                s(self, name, real(getattr(self, name), f"world.{name}", lo=0.0, lo_open=True, unit=unit))
        for name, kw in (("slope_deg", {"lo": 0.0, "hi": 45.0}), ("slope_direction_deg", {}),
                         ("tilt_rate_deg_s", {"lo": 0.0}), ("tilt_max_deg", {"lo": 0.0, "hi": 45.0}),
                         ("tilt_direction_deg", {})):
            s(self, name, real(getattr(self, name), f"world.{name}", unit="deg", **kw))
        if not isinstance(self.contact, str) or self.contact not in CONTACT_MODES:
            raise BalanceEnvValueError(f"world.contact must be one of {sorted(CONTACT_MODES)}, got {self.contact!r}")
        s(self, "sensing", _sensing(self.sensing))

    @property
    def nominal(self) -> bool:
        """Does this world change nothing of the model (and sense by oracle, without noise)?"""
        return self == WorldSample()

    @property
    def nominal_model(self) -> bool:
        """Does this world leave the model as it is (:func:`build_model` returns an
        untouched copy)?  The reading noise is no part of the model."""
        return self.nominal or dataclasses.replace(self, reading_noise=None).nominal

    @property
    def tilting(self) -> bool:
        """Does the floor tilt during the episode?"""
        return self.tilt_rate_deg_s > 0 and self.tilt_max_deg > 0

    def as_dict(self) -> dict:
        """Plain JSON types (lists, floats, str, None)."""
        d = dataclasses.asdict(self)
        d["sensing"] = None if self.sensing is None else self.sensing.as_dict()
        if d["mass_factors"] is not None:
            d["mass_factors"] = list(d["mass_factors"])
        if d["com_offsets"] is not None:
            d["com_offsets"] = [list(r) for r in d["com_offsets"]]
        if d["reading_noise"] is None:
            del d["reading_noise"]
        else:
            d["reading_noise"] = list(d["reading_noise"])
        return d

    @classmethod
    def from_dict(cls, value: dict) -> WorldSample:
        """The inverse of :meth:`as_dict` (unknown keys refused, with the allowed ones)."""
        if isinstance(value, cls):
            return value
        if not isinstance(value, dict):
            raise BalanceEnvTypeError(f"a world sample must be a dict of WorldSample fields, "
                                      f"got {type(value).__name__}")
        allowed = {f.name for f in dataclasses.fields(cls)}
        bad = set(value) - allowed
        if bad:
            raise BalanceEnvValueError(f"unknown world sample key(s) {sorted(bad)}; allowed: {sorted(allowed)}")
        return cls(**value)

    def check(self, spec: RobotSpec) -> WorldSample:
        """``self``, after checking its per-body arrays against ``spec``'s model."""
        nbody = spec.template.nbody
        if self.mass_factors is not None and len(self.mass_factors) != nbody:
            raise BalanceEnvValueError(f"world.mass_factors must be {nbody} positive numbers for robot "
                                       f"{spec.name!r}, got {len(self.mass_factors)}")
        if self.com_offsets is not None and len(self.com_offsets) != nbody:
            raise BalanceEnvValueError(f"world.com_offsets must be {nbody} rows of 3 numbers for robot "
                                       f"{spec.name!r}, got {len(self.com_offsets)}")
        return self


def _sensing(value) -> SensingConfig | None:
    """The sensing field as a :class:`~balance_env.sensing.SensingConfig`, or ``None`` for the
    exact oracle (which is what a config with no noise, delay or observer is)."""
    if value is None:
        return None
    if not isinstance(value, (SensingConfig, dict, str)):
        raise BalanceEnvTypeError(f"world.sensing must be None, a sensing mode name, a SensingConfig or a dict, "
                                  f"got {type(value).__name__}")
    cfg = SensingConfig.coerce(value)
    return None if cfg.exact else cfg


def _positive(values, name: str, size: int) -> np.ndarray:
    f = finite_vector(values, name, size)
    if np.any(f <= 0):
        raise BalanceEnvValueError(f"{name} must be {size} positive numbers, got {values!r}")
    return f


def _servo_nominal(spec: RobotSpec) -> tuple[float, float]:
    """The model's one servo stiffness and damping (for absolute ``kp`` / ``kv``)."""
    m, ids = spec.template, spec.actuator_ids
    kp, kv = m.actuator_gainprm[ids, 0], -m.actuator_biasprm[ids, 2]
    return float(kp[0]) if np.all(kp == kp[0]) else math.nan, float(kv[0]) if np.all(kv == kv[0]) else math.nan


def floor_gravity(sample: WorldSample, t: float, g: float = G) -> np.ndarray:
    """Gravity (m/s², floor frame) at time ``t`` (s): the slope plus ``min(rate·t, max)`` of
    tilt, each a downhill gradient ``tan(angle)`` in its direction.  ``g`` is the world
    model's magnitude of gravity (:func:`build_model` and the simulation pass their
    ``MjModel``'s; the default :data:`balance_env.constants.G` is the bundled MJCFs')."""
    ax = ay = 0.0
    if sample.slope_deg:
        k, d = math.tan(math.radians(sample.slope_deg)), math.radians(sample.slope_direction_deg)
        ax, ay = k * math.cos(d), k * math.sin(d)
    if sample.tilting:
        k = math.tan(math.radians(min(sample.tilt_rate_deg_s * t, sample.tilt_max_deg)))
        d = math.radians(sample.tilt_direction_deg)
        ax, ay = ax + k * math.cos(d), ay + k * math.sin(d)
    n = math.sqrt(ax * ax + ay * ay + 1.0)
    return np.array([g * ax / n, g * ay / n, -g / n])


def _apply_contact(model: mujoco.MjModel, mode: str) -> None:
    if mode in ("elliptic", "elliptic_noslip"):
        model.opt.cone = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
        model.opt.impratio = 10.0
    if mode in ("noslip", "elliptic_noslip"):
        model.opt.noslip_iterations = 10
    if mode == "torsional":
        robot = model.geom_bodyid != 0
        model.geom_condim[robot] = 4


def build_model(spec: RobotSpec, sample: WorldSample | dict | None = None) -> mujoco.MjModel:
    """The episode's ``MjModel`` of ``spec`` in world ``sample`` (a fresh copy).

    Masses and inertias are multiplied by ``mass_factors`` (the same density: a link's
    inertia scales with its mass), COMs shifted by ``com_offsets`` (body frame), servo
    ``kp`` / ``kv`` scaled, the torque limit and contact preset set; then
    ``mj_setConst`` recomputes the derived constants.  The floor (gravity) is set for
    ``t = 0``; :class:`balance_env.sim.Simulation` tilts it over time.  A nominal sample
    returns an untouched copy."""
    sample = WorldSample() if sample is None else WorldSample.from_dict(sample).check(spec)
    model = spec.make_model()
    if sample.nominal_model:
        return model
    if sample.mass_factors is not None:
        f = np.asarray(sample.mass_factors)
        model.body_mass[:] *= f
        model.body_inertia[:] *= f[:, None]
    if sample.com_offsets is not None:
        model.body_ipos[:] += np.asarray(sample.com_offsets)
    ids = spec.actuator_ids
    if sample.kp_scale != 1.0 or sample.kv_scale != 1.0:
        m = spec.template
        servo = (m.actuator_gaintype[ids] == mujoco.mjtGain.mjGAIN_FIXED) & \
            (m.actuator_biastype[ids] == mujoco.mjtBias.mjBIAS_AFFINE) & \
            (m.actuator_biasprm[ids, 1] == -m.actuator_gainprm[ids, 0])
        if not servo.all():
            raise BalanceEnvValueError(f"world.kp_scale / kv_scale need position servos (MJCF <position>); robot "
                                       f"{spec.name!r} has other actuators on joints "
                                       f"{[spec.joint_names[k] for k in np.flatnonzero(~servo)]}")
    if sample.kp_scale != 1.0:
        model.actuator_gainprm[ids, 0] *= sample.kp_scale
        model.actuator_biasprm[ids, 1] *= sample.kp_scale
    if sample.kv_scale != 1.0:
        model.actuator_biasprm[ids, 2] *= sample.kv_scale
    if sample.torque_limit is not None:
        model.actuator_forcelimited[ids] = 1
        model.actuator_forcerange[ids] = (-sample.torque_limit, sample.torque_limit)
    _apply_contact(model, sample.contact)
    if sample.slope_deg or sample.tilting:
        model.opt.gravity[:] = floor_gravity(sample, 0.0, float(np.linalg.norm(spec.template.opt.gravity)))
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def legacy_world(spec: RobotSpec, *, mass_factors: Sequence[float] | None = None,
                 trunk_com_offset: Sequence[float] | None = None) -> WorldSample:
    """The world sample of the two legacy options alone: the nominal world with the
    bodies' masses times ``mass_factors`` (``nbody`` positive numbers) and the trunk's COM
    shifted by ``trunk_com_offset`` (3 numbers, m; ``None``: unchanged), oracle sensing.
    What a benchmark scenario without a ``world`` simulates; the env's reset options of
    the same names replace those two draws of its world the same way
    (:meth:`WorldConfig.draw`)."""
    return WorldConfig().draw(spec, None, mass_factors=mass_factors, trunk_com_offset=trunk_com_offset)


def world_model(spec: RobotSpec, world: WorldConfig | None = None, rng: np.random.Generator | None = None, *,
                mass_factors: Sequence[float] | None = None,
                trunk_com_offset: Sequence[float] | None = None) -> mujoco.MjModel:
    """``build_model(spec, world.draw(spec, rng, mass_factors=..., trunk_com_offset=...))``:
    the draw and the build in one call."""
    world = world or WorldConfig()
    return build_model(spec, world.draw(spec, rng, mass_factors=mass_factors, trunk_com_offset=trunk_com_offset))
