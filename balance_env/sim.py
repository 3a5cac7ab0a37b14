"""The simulated world: a robot on a floor, its position servos, and pushes.

One tick (1 ms) of :meth:`Simulation.step` is ``mj_step1`` (positions and velocities
of the current state), the controller's measurement and command, then ``mj_step2``
(actuation, contacts, integration).  Splitting the step this way gives the controller
the current state without a second ``mj_forward``.  A push is an external force at a
point of the trunk, held for a whole number of ticks so that its impulse is exact.

A world sample (:class:`balance_env.world.WorldSample`, ``world=``) adds its runtime
parts: the servo speed limit, a slew-rate limit on the target (each joint's target moves
at most ``joint_speed_limit · dt`` per tick; MuJoCo has no joint-velocity clamp), and a
tilting floor (gravity updated every tick before ``mj_step1``).  Without them the step
is exactly the nominal one.

**A bad state or target ends the episode.**  After every tick MuJoCo's warning counters
are read with the joint velocities and the controls (live views, one compiled call, no
allocation): a bad position, velocity or acceleration (``mjWARN_BADQPOS``, ``BADQVEL``,
``BADQACC``), a bad control (``mjWARN_BADCTRL``: MuJoCo zeroes a NaN servo target and
steps on with a printed warning), a non-finite velocity, or a non-finite target (a
position actuator clamps an infinite one to its range without a warning) raises
:class:`SimulationUnstable`.  With a speed limit the target is checked before the
slew-rate limit, which would clip ``inf - target`` to a finite step.  The checks only
read: a finite episode is stepped exactly as without them.

The closed loop around it (pushes, measurement, controller, fall checks) is
:class:`balance_env.rollout.Rollout`; :func:`fallen` is the fall rule it applies.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from ._jit import BoundViews, njit
from .errors import BalanceEnvRuntimeError, BalanceEnvValueError
from .robot import RobotSpec
from .sensors import Measurement, measure, state_views
from .world import WorldSample, build_model, floor_gravity

__all__ = ["Push", "Simulation", "SimulationUnstable", "fallen"]

#: MuJoCo's warnings that end an episode as unstable: a bad state, or a bad servo target
#: (MuJoCo zeroes the controls and steps on).
_BAD = (
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADCTRL),
)
_BADCTRL = int(mujoco.mjtWarning.mjWARN_BADCTRL)


class SimulationUnstable(BalanceEnvRuntimeError):
    """The physics produced NaN/inf, MuJoCo flagged a bad state or control, or a servo
    target was NaN or inf: the episode ends as a fall (``sim_unstable``)."""


class Push(NamedTuple):
    """An impulsive push: ``impulse`` (N·s, world frame) spread over ``duration``
    seconds from time ``start``, applied at the trunk point ``offset`` (trunk frame,
    m; the default is the trunk origin, near COG height)."""

    start: float
    impulse: tuple[float, float, float]
    duration: float = 0.05
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


class Simulation(BoundViews):
    """A robot in its world.  ``model`` may differ from ``spec``'s nominal model
    (perturbed masses); it must have the same joints, bodies and sites.  ``world`` (a
    :class:`~balance_env.world.WorldSample` or its dict) adds the runtime parts of the
    world; without ``model`` the model is ``build_model(spec, world)``."""

    def __init__(self, spec: RobotSpec, model: mujoco.MjModel | None = None, *,
                 world: WorldSample | dict | None = None):
        self.spec = spec
        self.world = WorldSample() if world is None else WorldSample.from_dict(world).check(spec)
        if model is None:
            model = build_model(spec, self.world) if world is not None else spec.make_model()
        self.model = model
        self.data = mujoco.MjData(self.model)
        w = self.world
        self._slew = None if w.joint_speed_limit is None else w.joint_speed_limit * float(model.opt.timestep)
        self._tilting = w.tilting
        self._target = np.zeros(spec.n_joints)
        self._g = float(np.linalg.norm(spec.template.opt.gravity))
        self._ctrl_ids = self.spec.actuator_ids
        self._bind()
        self.dt = float(self.model.opt.timestep)
        self._pushes: list[Push] = []
        self._push_ticks: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        self.tick = 0
        self.reset()

    _VIEWS = ("_warnings", "_qvel", "_ctrl", "_views")

    def _bind(self) -> None:
        """Views of ``data`` read every tick, made once (MjData's arrays never move)."""
        self._warnings = self.data.warning.number  # a live view of the counters
        self._qvel = self.data.qvel
        self._ctrl = self.data.ctrl
        self._views = state_views(self.data)

    # ------------------------------------------------------------------ state
    def reset(self, qpos: np.ndarray | None = None, qvel: np.ndarray | None = None) -> None:
        """Back to ``qpos`` (default: the standing posture) at rest, no pushes."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.spec.stand_qpos if qpos is None else qpos
        if qvel is not None:
            self.data.qvel[:] = qvel
        self.data.ctrl[self.spec.actuator_ids] = self.data.qpos[self.spec.qpos_adr]
        self._target[:] = self.data.ctrl[self.spec.actuator_ids]
        self.tick = 0
        self._pushes.clear()
        self._push_ticks.clear()
        if self._tilting:
            self.model.opt.gravity[:] = floor_gravity(self.world, 0.0, self._g)
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_step1(self.model, self.data)

    @property
    def time(self) -> float:
        return self.tick * self.dt

    def measure(self) -> Measurement:
        """The current state (valid between steps)."""
        return measure(self.spec, self.model, self.data, views=self._views)

    # ------------------------------------------------------------------ pushes
    def schedule_push(self, push: Push) -> None:
        """Apply ``push`` at its start time (rounded to the tick)."""
        if push.duration <= 0:
            raise BalanceEnvValueError(f"push duration must be > 0 s, got {push.duration}")
        impulse = np.asarray(push.impulse, dtype=float)
        if impulse.shape != (3,) or not np.all(np.isfinite(impulse)):
            raise BalanceEnvValueError(f"push impulse must be 3 finite numbers (N·s), got {push.impulse!r}")
        n = max(1, int(round(push.duration / self.dt)))
        t0 = int(round(push.start / self.dt))
        self._pushes.append(push)
        self._push_ticks.append((t0, t0 + n, impulse / (n * self.dt), np.asarray(push.offset, dtype=float)))

    @property
    def pushes(self) -> tuple[Push, ...]:
        return tuple(self._pushes)

    def _apply_pushes(self) -> None:
        xfrc = self.data.xfrc_applied
        b = self.spec.trunk_body_id
        xfrc[b] = 0.0
        for t0, t1, force, offset in self._push_ticks:
            if t0 <= self.tick < t1:
                point = self.data.xpos[b] + self.data.xmat[b].reshape(3, 3) @ offset
                xfrc[b, :3] += force
                xfrc[b, 3:] += np.cross(point - self.data.xipos[b], force)

    # ------------------------------------------------------------------ stepping
    @property
    def servo_target(self) -> np.ndarray:
        """The servo targets (rad) sent at the last step, after the slew-rate limit (a copy)."""
        return self.data.ctrl[self._ctrl_ids].copy()

    def step(self, ctrl: np.ndarray) -> None:
        """Send joint targets ``ctrl`` (``spec.joint_names`` order) and advance 1 tick.

        With a speed limit the servo target moves towards ``ctrl`` by at most
        ``joint_speed_limit · dt`` per joint.  Raises :class:`SimulationUnstable` if the
        state goes non-finite, MuJoCo flags a bad acceleration/position/velocity/control,
        or a target is NaN or inf (with a speed limit it is checked before the limit,
        which would make an infinite one finite)."""
        model, data = self.model, self.data
        if self._slew is not None:
            t = self._target
            c = np.asarray(ctrl, dtype=float)
            if not np.isfinite(c).all():
                raise SimulationUnstable(f"non-finite servo target at t = {self.time:.3f} s "
                                         f"(joints {np.flatnonzero(~np.isfinite(c)).tolist()})")
            t += np.clip(c - t, -self._slew, self._slew)
            ctrl = t
        data.ctrl[self._ctrl_ids] = ctrl
        if self._push_ticks:
            self._apply_pushes()
        mujoco.mj_step2(model, data)
        self.tick += 1
        if self._tilting:
            model.opt.gravity[:] = floor_gravity(self.world, self.tick * self.dt, self._g)
        mujoco.mj_step1(model, data)
        if _unstable(self._warnings, self._qvel, self._ctrl):
            what = ("a NaN or inf servo target" if self._warnings[_BADCTRL] > 0 or not np.isfinite(self._ctrl).all()
                    else "simulation unstable")
            raise SimulationUnstable(f"{what} at t = {self.time:.3f} s")


@njit
def _unstable(warnings, qvel, ctrl) -> bool:
    """MuJoCo flagged a bad position/velocity/acceleration or control, or a velocity or
    a control is not finite (MuJoCo zeroes a NaN control with ``mjWARN_BADCTRL``, but a
    position actuator clamps an infinite one to its range without a warning)."""
    for w in _BAD:
        if warnings[w] > 0:
            return True
    for v in qvel:
        if not np.isfinite(v):
            return True
    for c in ctrl:
        if not np.isfinite(c):
            return True
    return False


_COS_45 = float(np.cos(np.deg2rad(45.0)))


def fallen(spec: RobotSpec, model: mujoco.MjModel, data: mujoco.MjData, nominal_trunk_z: float) -> bool:
    """The documented fall rule: trunk below 60 % of its nominal height, trunk tilted
    more than 45°, or any geom other than the soles' touching the floor."""
    b = spec.trunk_body_id
    if data.xpos[b, 2] < 0.6 * nominal_trunk_z:
        return True
    if data.xmat[b, 8] < _COS_45:  # z-axis of the trunk vs world z
        return True
    if data.ncon == 0:
        return False
    feet = spec.foot_body_ids
    return _other_body_on_world(model.geom_bodyid, data.contact.geom, feet[0], feet[1])


@njit
def _other_body_on_world(geom_bodyid, contact_geom, foot_a, foot_b) -> bool:
    """Does any contact join the world (body 0) to a robot body other than the feet?"""
    for c in range(contact_geom.shape[0]):
        b1, b2 = geom_bodyid[contact_geom[c, 0]], geom_bodyid[contact_geom[c, 1]]
        other = b2 if b1 == 0 else (b1 if b2 == 0 else -1)
        if other > 0 and other != foot_a and other != foot_b:
            return True
    return False
