"""What the controller senses: the oracle, or a real robot's estimate, with noise and delay.

:class:`SensingConfig` says how the controller's :class:`~balance_env.sensors.Measurement`
is made from the simulated world; :func:`make_sensor` builds the per-episode
:class:`Sensor`, called as ``sensor(sim)`` (the ``sense=`` hook of
:class:`balance_env.rollout.Rollout`).

**Modes.**

* ``oracle`` (the paper's simulation; the ``-v0`` / ``-v1`` ids' default): the
  simulator's exact state, true COG and its velocity included.
* ``estimated`` (what a real robot has): the joint encoders, the trunk IMU and the sole
  force sensors are read, and the COG, its velocity, the sole poses and the ZMP's
  position are computed through the robot's **nominal** model (``spec.nominal_model``,
  i.e. what the controller believes), not through the world's.  On a robot whose masses
  or COM offsets differ from the model the estimated COG is therefore the nominal
  model's COG at the measured angles, not the true one; only the sole forces (the ZMP)
  see the truth.  The base *position* (and linear velocity) is taken from the
  simulator: a robot has no sensor for it, but the controllers only use the COG relative
  to the support sole, where it cancels (both come from the same forward kinematics).

**Noise** (Gaussian, per tick; a zero std draws nothing), drawn in this order:
``com_noise`` (m, 3), ``zmp_noise`` (m, 3), ``joint_noise`` (rad, n), ``imu_noise``
(rad, 3: a small rotation of the trunk orientation, trunk frame), ``gyro_noise``
(rad/s, 3).  In ``estimated`` mode the joint and IMU noise enter *before* the forward
kinematics (so they move the estimated COG the way a real encoder error does) and the
COG noise is added after it.

**Reading noise** (``reading_noise=(com, zmp, joint)`` std of :func:`make_sensor`: a world
sample's :attr:`~balance_env.world.WorldSample.reading_noise`, from ``WorldConfig``'s
``com_noise`` / ``zmp_noise`` / ``joint_noise``): Gaussian noise added to the COG, then
the ZMP, then the joint angles of every reading the sensor returns, after everything
above (delay and observer included), from its own generator and drawn afresh at every
call (a second reading of the same tick gets new noise).  This module is the one place
sensor noise is made.

**Delay.**  ``delay_ticks = k``: the controller at tick ``t`` sees the measurement taken
at tick ``t − k`` (the measurement of tick 0 until ``k`` ticks have passed); its ``t``
field is the time it was taken.  One measurement is taken per simulation tick: calling
the sensor again at the same tick returns the same measurement (so a fall check between
ticks draws no extra noise).

**Observer** (``observer="zmp"``).  At low frequency the ZMP lies under the COG: the
cart-table model gives ``x_Z = x_G − (z_G − z_Z) ẍ_G / g``, whose ``ẍ_G`` term averages
out over any bounded motion.  The observer (:class:`ZMPOffsetObserver`) low-passes the
horizontal difference ``x_Z,measured − x_G,sensed`` with time constant ``observer_tau``
(first order, ``ô += Δt/τ (d − ô)``, updated on ticks where the soles carry at least
half the robot's nominal weight) and adds the estimate ``ô`` to the sensed COG: on a
robot at rest whose model is wrong by a COM offset it converges to the true COG
exponentially, ``e^{−t/τ}`` (within 1 % after ``4.6 τ``).  While walking the ZMP
swings between the feet about the COG and the filter's ripple is about that swing
divided by ``ω τ`` (ω the gait's angular frequency); the controller-side version in
:class:`balance_env.balancer.Balancer` (``zmp_correction``) removes the swing with the
cart-table term ``(z_G − z_Z) ẍ_G / g``.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections import deque
from typing import Any

import mujoco
import numpy as np

from ._jit import BoundViews
from .constants import G
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import from_dict, real
from .robot_spec import RobotSpec
from .sensors import Measurement, _copy_into, _estimate_into, _set_state, measure_index

__all__ = ["SENSING_MODES", "OBSERVERS", "SensingConfig", "Sensor", "ZMPOffsetObserver", "make_sensor",
           "estimate_measurement", "add_reading_noise"]

SENSING_MODES = ("oracle", "estimated")
OBSERVERS = ("none", "zmp")
_NOISES = ("com_noise", "zmp_noise", "joint_noise", "imu_noise", "gyro_noise")


@dataclasses.dataclass(frozen=True)
class SensingConfig:
    """How the controller's measurement is made (see the module docstring).

    Attributes:
        mode: ``oracle`` (the simulator's exact state) or ``estimated`` (through the
            nominal model from encoders, IMU and sole sensors).
        com_noise: std (m) of the noise on the COG, per tick.
        zmp_noise: std (m) of the noise on the ZMP, per tick.
        joint_noise: std (rad) of the noise on the joint angles, per tick.
        imu_noise: std (rad) of the noise on the trunk orientation (a small rotation
            about each trunk axis), per tick.
        gyro_noise: std (rad/s) of the noise on the trunk angular velocity, per tick.
        delay_ticks: measurement delay, whole simulation ticks (>= 0).
        observer: ``none`` or ``zmp`` (the ZMP-based COG-offset observer).
        observer_tau: the observer's time constant (s, > 0).
    """

    mode: str = "oracle"
    com_noise: float = 0.0
    zmp_noise: float = 0.0
    joint_noise: float = 0.0
    imu_noise: float = 0.0
    gyro_noise: float = 0.0
    delay_ticks: int = 0
    observer: str = "none"
    observer_tau: float = 1.0

    def __post_init__(self):
        if not isinstance(self.mode, str) or self.mode not in SENSING_MODES:
            raise BalanceEnvValueError(f"sensing.mode must be one of {SENSING_MODES}, got {self.mode!r}")
        if not isinstance(self.observer, str) or self.observer not in OBSERVERS:
            raise BalanceEnvValueError(f"sensing.observer must be one of {OBSERVERS}, got {self.observer!r}")
        for name in _NOISES:
            object.__setattr__(self, name, real(getattr(self, name), f"sensing.{name}", lo=0.0))
        object.__setattr__(self, "observer_tau",
                           real(self.observer_tau, "sensing.observer_tau", lo=0.0, lo_open=True, unit="s"))
        k = self.delay_ticks
        if not isinstance(k, numbers.Integral) or isinstance(k, (bool, np.bool_)):
            raise BalanceEnvTypeError(f"sensing.delay_ticks must be an integer >= 0 (ticks), got {k!r} "
                                      f"({type(k).__name__})")
        if k < 0:
            raise BalanceEnvValueError(f"sensing.delay_ticks must be an integer >= 0 (ticks), got {k!r}")
        object.__setattr__(self, "delay_ticks", int(k))

    @classmethod
    def coerce(cls, value) -> SensingConfig:
        """``None`` (the oracle), a :class:`SensingConfig`, a dict of its fields, or a mode name."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            return cls(mode=value)
        if isinstance(value, dict):
            return from_dict(cls, value, "sensing")
        raise BalanceEnvTypeError(f"sensing must be None, a mode name, a SensingConfig or a dict, "
                                  f"got {type(value).__name__}")

    def as_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (``SensingConfig.from_dict`` reads it back)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, value: dict[str, Any]) -> SensingConfig:
        return from_dict(cls, value, "sensing")

    @property
    def noisy(self) -> bool:
        return any(getattr(self, name) for name in _NOISES)

    @property
    def exact(self) -> bool:
        """Whether the sensor returns ``sim.measure()`` unchanged (oracle, no noise, delay or observer)."""
        return self.mode == "oracle" and not self.noisy and self.delay_ticks == 0 and self.observer == "none"


class ZMPOffsetObserver:
    """First-order low-pass estimate of the horizontal offset between the true COG and a
    sensed COG, from the measured ZMP (module docstring).  ``update(d, dt)`` with
    ``d`` the measured horizontal ``x_Z − x_G`` (2,) of this tick; ``offset`` (2,) the
    estimate, m."""

    def __init__(self, tau: float):
        self.tau = real(tau, "observer tau", lo=0.0, lo_open=True, unit="s")
        self.offset = np.zeros(2)

    def reset(self) -> None:
        self.offset = np.zeros(2)

    def update(self, d: np.ndarray, dt: float) -> np.ndarray:
        """``ô += Δt/τ (d − ô)``: ``d`` is a direct reading of the offset."""
        a = dt / self.tau
        self.offset = self.offset + a * (np.asarray(d[:2], dtype=float) - self.offset)
        return self.offset

    def correct(self, innovation: np.ndarray, dt: float) -> np.ndarray:
        """``ô += Δt/τ ν``: ``ν`` is the residual ``d − ô`` measured directly (the
        measured ZMP minus the ZMP expected from the corrected COG)."""
        self.offset = self.offset + (dt / self.tau) * np.asarray(innovation[:2], dtype=float)
        return self.offset


def _small_rotation_quat(q: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """``q ⊗ exp(rotvec / 2)`` (a rotation ``rotvec`` in the body frame), unit norm."""
    dq = np.empty(4)
    mujoco.mju_axisAngle2Quat(dq, rotvec / max(np.linalg.norm(rotvec), 1e-300), float(np.linalg.norm(rotvec)))
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(q, dtype=float), dq)
    mujoco.mju_normalize4(out)
    return out


def estimate_measurement(spec: RobotSpec, data: mujoco.MjData, meas: Measurement, base_pos: np.ndarray,
                         base_linvel: np.ndarray, qpos_rest: np.ndarray | None = None) -> Measurement:
    """``meas`` with its COG, COG velocity, sole poses and ZMP position recomputed
    through the nominal model at ``meas``'s joint angles, joint velocities, trunk
    orientation and angular velocity, and the base position ``base_pos`` / linear
    velocity ``base_linvel`` (world).  ``data``: an ``MjData`` of ``spec.nominal_model``
    (overwritten); ``qpos_rest``: the values of any other ``qpos`` entries (default the
    standing posture's).  The ZMP keeps its sensor forces (``meas.sole_force`` and the
    per-sensor readings in ``data.sensordata`` are the world's: copy them in first)."""
    return _estimate(spec, spec.nominal_model, _nominal_views(data), measure_index(spec), meas,
                     np.asarray(base_pos, dtype=float), np.asarray(base_linvel, dtype=float),
                     np.asarray(spec.stand_qpos if qpos_rest is None else qpos_rest, dtype=float))


def _nominal_views(data: mujoco.MjData) -> tuple:
    """The arrays of the nominal ``data`` that the estimate writes and reads (views)."""
    return (data, data.qpos, data.qvel, data.subtree_com, data.subtree_linvel, data.sensordata, data.site_xpos,
            data.site_xmat)


def _estimate(spec: RobotSpec, model: mujoco.MjModel, views: tuple, ix, meas: Measurement, base_pos: np.ndarray,
              base_linvel: np.ndarray, qpos_rest: np.ndarray) -> Measurement:
    data, qpos, qvel, subtree_com, subtree_linvel, sensordata, site_xpos, site_xmat = views
    qpos_adr, dof_adr, root, fsr_adr, fsr_sites, n_right, soles, quat_adr, angvel_adr = ix.args
    _set_state(qpos, qvel, qpos_rest, base_pos, meas.trunk_quat, meas.theta, base_linvel, meas.trunk_angvel,
               meas.dtheta, qpos_adr, dof_adr, quat_adr - 3, angvel_adr - 3)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_comVel(model, data)
    mujoco.mj_subtreeVel(model, data)
    buf = np.empty(35)
    _estimate_into(buf, subtree_com, subtree_linvel, sensordata, site_xpos, site_xmat, root, fsr_adr, fsr_sites,
                   n_right, soles)
    return meas._replace(com=buf[0:3], com_vel=buf[3:6], zmp=buf[6:9], sole_pos=buf[11:17].reshape(2, 3),
                         sole_rot=buf[17:35].reshape(2, 3, 3))


def add_reading_noise(meas: Measurement, std: tuple[float, float, float], rng: np.random.Generator) -> Measurement:
    """``meas`` with Gaussian noise of std ``(com, zmp, joint)`` added to its COG, then its
    ZMP, then its joint angles (a zero std draws nothing)."""
    c, z, j = std
    return meas._replace(
        com=meas.com + rng.normal(0.0, c, 3) if c else meas.com,
        zmp=meas.zmp + rng.normal(0.0, z, 3) if z else meas.zmp,
        theta=meas.theta + rng.normal(0.0, j, meas.theta.shape) if j else meas.theta,
    )


class Sensor(BoundViews):
    """One episode's sensor: ``sensor(sim) -> Measurement`` (see :func:`make_sensor`)."""

    _VIEWS = ("_views", "_world_views", "_world_data")

    def __init__(self, spec: RobotSpec, config: SensingConfig, rng: np.random.Generator | None = None, *,
                 reading_noise: tuple[float, float, float] | None = None,
                 reading_rng: np.random.Generator | None = None):
        if config.noisy and rng is None:
            raise BalanceEnvValueError("a noisy sensor needs an rng (np.random.Generator); got None")
        if reading_noise is not None and not any(reading_noise):
            reading_noise = None
        if reading_noise is not None and reading_rng is None:
            raise BalanceEnvValueError(f"reading_noise={tuple(reading_noise)} needs a reading_rng "
                                       f"(np.random.Generator); got None")
        self.spec = spec
        self.config = config
        self.rng = rng
        self.reading_noise = None if reading_noise is None else tuple(float(x) for x in reading_noise)
        self.reading_rng = reading_rng
        self._estimated = config.mode == "estimated"
        self._data = mujoco.MjData(spec.nominal_model) if self._estimated else None
        self.observer = ZMPOffsetObserver(config.observer_tau) if config.observer == "zmp" else None
        self._min_force = 0.5 * spec.total_mass * G
        self._ix = measure_index(spec)
        self._world_data = None
        self._bind()
        self.reset()

    def _bind(self) -> None:
        """Views of the nominal data, made once (MjData's arrays never move)."""
        self._views = _nominal_views(self._data) if self._data is not None else None
        self._world_views = None
        self._world_data = None

    def _world(self, d: mujoco.MjData) -> tuple:
        """Views of the world's data read by the estimate (made once per world data)."""
        if self._world_data is not d:
            qa, da = self.spec.free_qpos_adr, self.spec.free_dof_adr
            self._world_views = (d.sensordata, d.qpos, d.qpos[qa:qa + 3], d.qvel[da:da + 3])
            self._world_data = d
        return self._world_views

    def reset(self) -> None:
        """Forget the past: the delay line and the observer (call at each episode start)."""
        self._buffer: deque[Measurement] = deque(maxlen=self.config.delay_ticks + 1)
        self._tick = None
        self._out = None
        if self.observer is not None:
            self.observer.reset()

    def __call__(self, sim) -> Measurement:
        if self.config.exact:
            meas = sim.measure()
        elif sim.tick == self._tick:
            meas = self._out
        else:
            self._buffer.append(self._sense(sim))
            self._tick = sim.tick
            meas = self._out = self._buffer[0]
        if self.reading_noise is not None:
            meas = add_reading_noise(meas, self.reading_noise, self.reading_rng)
        return meas

    def _sense(self, sim) -> Measurement:
        cfg, r = self.config, self.rng
        meas = sim.measure()
        n = meas.theta.shape
        n_com = r.normal(0.0, cfg.com_noise, 3) if cfg.com_noise else None
        n_zmp = r.normal(0.0, cfg.zmp_noise, 3) if cfg.zmp_noise else None
        n_joint = r.normal(0.0, cfg.joint_noise, n) if cfg.joint_noise else None
        n_imu = r.normal(0.0, cfg.imu_noise, 3) if cfg.imu_noise else None
        n_gyro = r.normal(0.0, cfg.gyro_noise, 3) if cfg.gyro_noise else None
        if n_joint is not None:
            meas = meas._replace(theta=meas.theta + n_joint)
        if n_imu is not None:
            meas = meas._replace(trunk_quat=_small_rotation_quat(meas.trunk_quat, n_imu))
        if n_gyro is not None:
            meas = meas._replace(trunk_angvel=meas.trunk_angvel + n_gyro)
        if self._estimated:
            sensordata, qpos, base_pos, base_linvel = self._world(sim.data)
            _copy_into(self._views[5], sensordata)
            meas = _estimate(self.spec, self.spec.nominal_model, self._views, self._ix, meas, base_pos, base_linvel,
                             qpos)
        if n_com is not None:
            meas = meas._replace(com=meas.com + n_com)
        if n_zmp is not None:
            meas = meas._replace(zmp=meas.zmp + n_zmp)
        if self.observer is not None:
            if np.isfinite(meas.zmp[0]) and float(np.sum(meas.sole_force)) >= self._min_force:
                self.observer.update(meas.zmp[:2] - meas.com[:2], sim.dt)
            com = meas.com.copy()
            com[:2] += self.observer.offset
            meas = meas._replace(com=com)
        return meas


def make_sensor(spec: RobotSpec, config=None, rng: np.random.Generator | None = None, *,
                reading_noise: tuple[float, float, float] | None = None,
                reading_rng: np.random.Generator | None = None) -> Sensor:
    """The sensor of one episode for ``spec`` under ``config`` (anything
    :meth:`SensingConfig.coerce` takes); ``rng`` draws its noise (needed only if noisy);
    ``reading_noise`` (``(com, zmp, joint)`` std, module docstring) is drawn from
    ``reading_rng``."""
    return Sensor(spec, SensingConfig.coerce(config), rng, reading_noise=reading_noise, reading_rng=reading_rng)
