"""Gymnasium environment: HOAP-1 with the COG-Jacobian balancer inside.

The balancer runs at 1 kHz; the agent acts every ``control_period`` (default 10 ms).
The agent does not replace the balancer: depending on ``action_mode`` it sets its
gains, its joint weights, or adds a residual to its constraint target, and a zero
action is the pure method exactly (same trajectory, bit for bit).

The environment is assembled from rooms of its own:

* action modes (``gains``, ``weights``, ``gains_weights``, ``residual``,
  ``joint_residual``, ``joint_offset``, ``residual_joint_offset``, ``posture_offset``,
  ``residual_posture_offset``):
  :mod:`balance_env.actions` (space, scales, how an action acts);
* the observation layout (``com_error``, ``com_vel``, ``zmp``, ``zmp_ref``,
  ``trunk_quat``, ``trunk_angvel``, ``joint_error``, ``joint_vel``, ``sole_forces``,
  ``support``, ``progress``, and the extras ``com_sole``, ``sole_tilt``, ``cog_dx``,
  ``last_action``): :mod:`balance_env.observations`
  (:attr:`BalanceEnv.observation_structure` maps each name to its slice);
* reward terms (``alive``, ``com``, ``pattern``, ``zmp_margin``, ``fall``; weights in
  ``reward_weights``, each weighted term in ``info["reward_<name>"]``):
  :mod:`balance_env.rewards`;
* the world (:class:`WorldConfig`, drawn per episode as a
  :class:`balance_env.world.WorldSample`, built by :func:`balance_env.world.build_model`;
  model error, servos, floor, contact, sensing): :mod:`balance_env.world`;
* the closed loop itself (pushes → measure → controller → physics):
  :class:`balance_env.rollout.Rollout`, assembled at every reset by
  :func:`balance_env.episode.assemble`, as the benchmark runner and the paper's runs
  assemble theirs.

**Fall rule** (termination, ``info["fallen"]``): after the last tick of each control
step, the trunk below 60 % of its standing height, tilted more than 45°, or any body but
the feet touching the floor (:func:`balance_env.sim.fallen`); a physics blow-up, a NaN,
inf or huge servo target (:class:`balance_env.sim.SimulationUnstable`) or a step whose
reward would not be finite (a non-finite measurement) also ends the episode as a fall,
with ``info["sim_unstable"] = True``, a zero observation and the ``fall`` reward alone:
a reward is never NaN.  Calling :meth:`BalanceEnv.step` after an episode ended
(terminated or truncated) warns once (``gym.logger.warn``, as Gymnasium's own envs do)
and keeps stepping the same world; call :meth:`BalanceEnv.reset` instead.

Gymnasium conventions: ``env.unwrapped.model`` / ``env.unwrapped.data`` are the live
simulation's ``MjModel`` / ``MjData`` (``None`` before the first reset; a new model
every reset, since the world is drawn per episode), ``env.dt`` is the control period
(s), and ``metadata["render_fps"]`` is the agent rate ``1 / control_period``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import math
from collections.abc import Iterable, Iterator
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.wrappers import TimeLimit as _TimeLimit

from .actions import (
    ACTION_MODES,
    ACTION_SCALE_DEFAULTS,
    ActionMode,
    action_mode_class,
    action_mode_names,
    make_action_mode,
)
from .balancer import Balancer
from .constants import TICK
from .controllers import CONTROLLERS, Controller, OffsetFilter, controller_names, make_controller
from .episode import Episode, assemble
from .errors import BalanceEnvError, BalanceEnvRuntimeError, BalanceEnvTypeError, BalanceEnvValueError, did_you_mean
from .observations import OBS_CLIP, OBSERVATION_EXTRAS, OBSERVATION_SCALES, ObservationLayout
from .options import finite_vector, positive_int, real
from .pattern import Pattern
from .patterns import PATTERNS, named_pattern
from .pushes import PushConfig, PushGenerator, PushRecord, scripted_push
from .randomization import TRAINING_WORLDS, WorldMixture, training_world
from .render import EnvRenderer
from .rewards import REWARD_TERMS, Reward
from .robot import RobotSpec, get_robot, robot_name
from .rollout import Rollout
from .sensing import SENSING_MODES, SensingConfig, Sensor
from .sim import Simulation
from .world import CONTACT_MODES, WorldConfig, WorldSample

__all__ = ["ENV_VERSION", "BalanceEnv", "WorldConfig", "ACTION_MODES", "REWARD_TERMS", "OBSERVATION_SCALES",
           "fit_time_limit"]

ENV_VERSION = 2
"""The registered ids' version (``HOAP1Stand-v2``), bumped whenever what they simulate or
return changes (CHANGELOG.md): 2 = the realistic default world
(:data:`balance_env.world.REALISTIC_WORLD`: creep-free contact, estimated COG) and the
observation extras; the ``-v1`` / ``-v0`` ids default to the nominal world (the model's
contact, oracle sensing) and the base observation."""

_RESET_OPTIONS = ("world", "mass_factors", "trunk_com_offset", "pushes")


def _offset_modes() -> list[str]:
    """The action modes whose offsets ``action_filter`` low-passes (their ``offset_filter``)."""
    return [m for m in action_mode_names() if action_mode_class(m).offset_filter]


def _names(value) -> list:
    """The names an enumerated argument gives: a string is one name, a dict its keys, any
    other iterable its items (nothing for anything else)."""
    if isinstance(value, str):
        return [value]
    if isinstance(value, dict):
        return list(value)
    try:
        return list(value)
    except TypeError:
        return []


def _hint(given, choices: Iterable[str]) -> str:
    """``"; did you mean 'X'?"`` for the first name of ``given`` that is not one of
    ``choices`` and is close to one (:func:`balance_env.errors.did_you_mean`), else ``""``."""
    choices = list(choices)
    for name in _names(given):
        if isinstance(name, str) and name not in choices:
            hint = did_you_mean(name, choices)
            if hint:
                return hint
    return ""


@contextlib.contextmanager
def _suggesting(given, choices: Iterable[str], *more: tuple) -> Iterator[None]:
    """Re-raise a :class:`BalanceEnvError` about an unknown name with "did you mean ..."
    appended (same class, the original as its cause), when one of ``given`` is close to
    one of ``choices``; ``more``: further ``(given, choices)`` pairs, tried in turn."""
    try:
        yield
    except BalanceEnvError as exc:
        hint = next((h for g, c in ((given, choices), *more) if (h := _hint(g, c))), "")
        if not hint or len(exc.args) != 1 or not isinstance(exc.args[0], str):
            raise
        raise type(exc)(f"{exc.args[0]}{hint}") from exc


def _world_names(world) -> tuple:
    """The ``(given, choices)`` pairs of a world given as a dict: its keys, its contact, its
    sensing mode (a mixture's components are left to their own messages)."""
    if not isinstance(world, dict) or "components" in world:
        return ()
    sensing = world.get("sensing")
    return ((list(world), [f.name for f in dataclasses.fields(WorldConfig)]),
            (world.get("contact", ()), CONTACT_MODES),
            (sensing.get("mode", ()) if isinstance(sensing, dict) else (), SENSING_MODES),
            (list(sensing) if isinstance(sensing, dict) else (), [f.name for f in dataclasses.fields(SensingConfig)]))


def _push_names(pushes) -> tuple:
    """The ``(given, choices)`` pairs of pushes given as a dict: its keys and its unit."""
    if not isinstance(pushes, dict):
        return ()
    return ((list(pushes), [f.name for f in dataclasses.fields(PushConfig)]), (pushes.get("unit", ()), ("Ns", "jcap")))


class BalanceEnv(gym.Env):
    """A humanoid on a floor, a pattern, random pushes, and the balancer as baseline.

    Args:
        robot: a :class:`RobotSpec` or a robot's name (:func:`balance_env.robot.robot_names`;
            default: ``"hoap1"``, HOAP-1).
        pattern: ``"stand"``, ``"walk"`` or a :class:`Pattern`.
        action_mode: one of :data:`ACTION_MODES` or a registered mode
            (:func:`balance_env.actions.action_mode_names`; see :mod:`balance_env.actions`).
        controller: for the modes that act on the balancer, a balancer controller name
            (:data:`balance_env.controllers.CONTROLLERS`, or a registered controller that
            builds a :class:`~balance_env.balancer.Balancer`); ``joint_residual`` (and
            any mode without ``uses_balancer``) uses ``open_loop``, or a registered
            controller that is not a Balancer.
        control_period: seconds between agent actions (a multiple of the 1 ms tick).
        episode_duration: seconds until truncation, at least one control period; default:
            the pattern's length plus 1 s for walking, 10 s for standing.  The env
            truncates the episode itself; ``gym.make`` of a registered id extends the
            id's ``TimeLimit`` (``max_episode_steps``) to an episode longer than it
            (:func:`fit_time_limit`), so that ``episode_duration=15.0`` is 15 s.
        pushes: ``None`` (no random pushes), a :class:`PushConfig` or a dict of one.
        world: a :class:`WorldConfig` or a dict of its fields (default: the nominal world,
            oracle sensing, no noise; the ``-v2`` ids register
            :data:`balance_env.world.REALISTIC_WORLD`), a mixture of them
            (:class:`balance_env.randomization.WorldMixture`, a list of configs, or its
            dict), or the name of a training distribution
            (:data:`balance_env.randomization.TRAINING_WORLDS`); a world is drawn from
            it at every reset.
        gain_range, weight_range: the log-scale spans of the gains / weights actions.
        residual_scale: metres per tick of COG displacement at ``|a| = 1``.
        joint_residual_scale: radians at ``|a| = 1`` in ``joint_residual`` mode.
        joint_offset_scale: radians at ``|a| = 1`` in the ``joint_offset`` modes.
        action_filter: τ (s) of a 1 kHz low-pass on the joint offsets of the
            ``joint_offset``, ``residual_joint_offset`` and ``joint_residual`` modes
            (:class:`balance_env.controllers.OffsetFilter`); 0 (default): none.  Refused
            for the other modes (``posture_offset``'s offsets, also those of
            ``residual_posture_offset``, are a phase-2 target, which
            phase 2 already smooths).
        observation_extras: extra observation entries (``"all"`` or names from
            :data:`balance_env.observations.OBSERVATION_EXTRAS`; default none).
        reward_weights: weights of the reward terms, overriding any of :data:`REWARD_TERMS`.
        render_mode: ``"rgb_array"`` or ``"human"``.
        width, height: rendered image size (positive integers, pixels).
        **scales: the scale options of a registered action mode's own
            (its ``scale_defaults`` outside :data:`balance_env.actions.ACTION_SCALE_DEFAULTS`).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 100}

    def __init__(
        self,
        robot: RobotSpec | None = None,
        pattern: str | Pattern = "stand",
        action_mode: str = "residual",
        controller: str | None = None,
        control_period: float = 0.01,
        episode_duration: float | None = None,
        pushes: PushConfig | dict | None = None,
        world: WorldConfig | dict | None = None,
        gain_range: float = 4.0,
        weight_range: float = 10.0,
        residual_scale: float = 5e-5,
        joint_residual_scale: float = 0.1,
        joint_offset_scale: float = 0.1,
        action_filter: float = 0.0,
        observation_extras: tuple[str, ...] | str = (),
        reward_weights: dict[str, float] | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        **unknown: Any,
    ):
        own_scales = self._own_scales(action_mode)
        if set(unknown) - set(own_scales):
            unknown = {k: v for k, v in unknown.items() if k not in own_scales}
            allowed = [p for p in inspect.signature(BalanceEnv.__init__).parameters if p not in ("self", "unknown")]
            allowed += own_scales
            raise BalanceEnvTypeError(f"unknown BalanceEnv argument(s) {sorted(unknown)}; allowed: {allowed}"
                                      f"{_hint(sorted(unknown), allowed)}")
        if not isinstance(robot, (RobotSpec, str, type(None))):
            raise BalanceEnvTypeError(f"robot must be a RobotSpec or a robot's name, got {type(robot).__name__}")
        robot = get_robot(robot)
        if len(robot.feet) != 2 or min(robot.foot_body_ids) < 0 or min(robot.sole_site_ids) < 0:
            raise BalanceEnvValueError(f"robot {robot.name!r} must have two feet with sole sites, "
                                       f"got feet={robot.feet!r}")
        self.spec_robot = robot
        self.robot_name = robot_name(robot)
        self.action = make_action_mode(action_mode, robot.n_joints, gain_range=gain_range,
                                       weight_range=weight_range, residual_scale=residual_scale,
                                       joint_residual_scale=joint_residual_scale,
                                       joint_offset_scale=joint_offset_scale, **unknown)
        self.action_mode = action_mode
        self.pattern_name, self.pattern = self._pattern_of(robot, pattern)
        if self.pattern.theta.shape[1] != robot.n_joints:
            raise BalanceEnvValueError(f"pattern has {self.pattern.theta.shape[1]} joints, "
                                       f"robot has {robot.n_joints}")
        self.controller_name = self._controller_of(self.action, controller)
        self.action_filter = real(action_filter, "action_filter", lo=0.0, unit="s")
        if self.action_filter > 0 and not self.action.offset_filter:
            # refused rather than ignored: posture_offset's offsets go into phase 2, not to the
            # servos, and the other modes have no offsets, so the filter would do nothing
            raise BalanceEnvValueError(f"action_filter={self.action_filter:g} s applies to the action modes "
                                       f"{', '.join(_offset_modes())} only, not {action_mode!r}; "
                                       f"use action_filter=0")
        self.n_sub, self.control_period = self._period_of(control_period)
        if episode_duration is None:
            episode_duration = self.pattern.duration + 1.0 if len(self.pattern) > 1 else 10.0
            if episode_duration < self.control_period:  # the user gave control_period only: blame it
                raise BalanceEnvValueError(
                    f"control_period={self.control_period:g} s is longer than the episode (episode_duration="
                    f"{episode_duration:g} s, the default for this pattern): an episode needs at least one "
                    f"control period; give a shorter control_period or a longer episode_duration")
        episode_duration = real(episode_duration, "episode_duration", lo=self.control_period, unit="s "
                                f"(at least one control period, control_period={self.control_period:g} s)")
        self.episode_steps = int(round(episode_duration / self.control_period))
        with _suggesting((), (), *_push_names(pushes)):
            self.push_config = PushConfig.coerce(pushes)
        with _suggesting(world if isinstance(world, str) else (), TRAINING_WORLDS, *_world_names(world)):
            self.world: WorldConfig | WorldMixture = self._world_of(world)
        self._world_cfg: WorldConfig = self.world if isinstance(self.world, WorldConfig) else self.world.components[0]
        with _suggesting(reward_weights if isinstance(reward_weights, dict) else (), REWARD_TERMS):
            self.reward = Reward(robot, reward_weights)
        with _suggesting(() if isinstance(observation_extras, str) and observation_extras == "all"
                         else observation_extras, OBSERVATION_EXTRAS):
            self.layout = ObservationLayout(robot, observation_extras, self.action.space.shape[0])
        self.observation_extras = self.layout.extras
        self._last_action = np.zeros(self.action.space.shape[0])
        self.observation_structure: dict[str, slice] = self.layout.structure
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise BalanceEnvValueError(f"unknown render_mode {render_mode!r}; "
                                       f"allowed: {self.metadata['render_modes']}"
                                       f"{_hint(render_mode, self.metadata['render_modes'])}")
        self.render_mode = render_mode
        self.width, self.height = positive_int(width, "width"), positive_int(height, "height")
        # checks the size against the model's offscreen buffer, and for "human" the display, now
        self._renderer = EnvRenderer(robot, render_mode, self.width, self.height) if render_mode else None
        fps = 1.0 / self.control_period
        self.metadata = {**type(self).metadata, "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 else fps}

        self.action_space = self.action.space
        self.observation_space = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(self.layout.size,), dtype=np.float32)

        self.controller: Controller = make_controller(self.controller_name, robot)
        if isinstance(self.controller, Balancer) != self.action.uses_balancer:
            need = "acts on the balancer: its controller must be a Balancer" if self.action.uses_balancer else \
                "runs without a balancer: its controller must not be a Balancer"
            raise BalanceEnvValueError(f"action_mode {action_mode!r} {need}, but controller "
                                       f"{self.controller_name!r} builds a {type(self.controller).__name__}")
        self.sim: Simulation | None = None
        self.rollout: Rollout | None = None
        self.episode: Episode | None = None
        self._rng_noise = np.random.default_rng(0)
        self.sensor: Sensor | None = None
        self.world_sample: WorldSample | None = None
        self._steps = 0
        self._fallen = False
        self._ended = False
        self._warned_ended = False

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _pattern_of(robot: RobotSpec, pattern) -> tuple[str, Pattern]:
        if isinstance(pattern, str):
            if pattern not in PATTERNS:
                raise BalanceEnvValueError(f"unknown pattern {pattern!r}; allowed: {', '.join(PATTERNS)} "
                                           f"or a Pattern{_hint(pattern, PATTERNS)}")
            return pattern, named_pattern(robot, pattern)
        if isinstance(pattern, Pattern):
            return "custom", pattern
        raise BalanceEnvTypeError(f"pattern must be 'stand', 'walk' or a Pattern, got {type(pattern).__name__}")

    @staticmethod
    def _world_of(world) -> WorldConfig | WorldMixture:
        if isinstance(world, str):
            return training_world(world)
        if isinstance(world, (WorldMixture, list, tuple)) or (isinstance(world, dict) and "components" in world):
            return WorldMixture.coerce(world)
        return WorldConfig.coerce(world)

    @staticmethod
    def _own_scales(action_mode) -> list[str]:
        """The scale options of ``action_mode``'s own (none for an unknown mode: its name is
        reported by :func:`~balance_env.actions.make_action_mode`)."""
        if not isinstance(action_mode, str) or action_mode not in action_mode_names():
            return []
        return [k for k in action_mode_class(action_mode).scale_defaults if k not in ACTION_SCALE_DEFAULTS]

    @staticmethod
    def _controller_of(action: ActionMode, controller) -> str:
        """The controller's name; a registered one is checked once built (Balancer or not,
        as the mode needs)."""
        registered = [c for c in controller_names() if c not in CONTROLLERS]
        if not action.uses_balancer:
            if controller is None or (isinstance(controller, str) and controller in ("open_loop", *registered)):
                return "open_loop" if controller is None else controller
            raise BalanceEnvValueError(f"action_mode {action.name!r} runs without a balancer; controller "
                                       f"must be None or 'open_loop'"
                                       f"{' or a registered controller that is not a Balancer' if registered else ''}"
                                       f", got {controller!r}")
        controller = "cog_jacobian" if controller is None else controller
        balancers = [c for c in CONTROLLERS if c != "open_loop"] + registered
        if not isinstance(controller, str) or controller not in balancers:
            raise BalanceEnvValueError(f"unknown controller {controller!r} for action_mode {action.name!r}; "
                                       f"allowed: {', '.join(balancers)}{_hint(controller, balancers)}")
        return controller

    @staticmethod
    def _period_of(control_period) -> tuple[int, float]:
        period = real(control_period, "control_period", lo=0.0, lo_open=True, unit="s")
        n_sub = int(round(period / TICK))
        if n_sub < 1 or abs(n_sub * TICK - period) > 1e-9:
            raise BalanceEnvValueError(f"control_period must be a positive multiple of {TICK} s, "
                                       f"got {control_period!r}")
        return n_sub, n_sub * TICK

    # ------------------------------------------------------------------ Gymnasium conventions
    @property
    def dt(self) -> float:
        """Seconds between agent actions (the control period)."""
        return self.control_period

    @property
    def model(self) -> mujoco.MjModel | None:
        """The live simulation's ``MjModel`` (this episode's world; ``None`` before reset)."""
        return None if self.sim is None else self.sim.model

    @property
    def data(self) -> mujoco.MjData | None:
        """The live simulation's ``MjData`` (``None`` before reset)."""
        return None if self.sim is None else self.sim.data

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode.

        ``options`` may fix the episode exactly (the benchmark uses this, so that the
        scenario and not the environment's random draws decides it): ``world`` (a
        :class:`~balance_env.world.WorldSample` or its ``as_dict()``: the whole world,
        replacing the draw), or ``mass_factors`` (per body, ``model.nbody`` positive
        numbers multiplying the masses) and ``trunk_com_offset`` (3 finite numbers, m),
        which replace those two draws of the env's world; and ``pushes`` (a list of
        dicts with ``start`` (s, >= 0), ``impulse`` (3 numbers, N·s) and optionally
        ``duration``); given ``pushes`` replace the random ones for this episode.  The
        env's ``world`` noise (``com_noise``, ``zmp_noise``, ``joint_noise``) is the
        sample's ``reading_noise``; a given ``world`` without one gets the env's.
        ``info["world"]`` (at reset) is the episode's world sample as a dict;
        ``env.world_sample`` holds it, ``env.episode`` the assembled episode
        (:func:`balance_env.episode.assemble`)."""
        super().reset(seed=seed)
        options = self._check_options(options)
        rng = self.np_random
        spec = self.spec_robot
        if "world" in options:
            sample = options["world"]
            cfg = self._world_cfg
            if sample.reading_noise is None and cfg.noisy:  # the env's world noise reads every world it runs
                sample = dataclasses.replace(sample, reading_noise=(cfg.com_noise, cfg.zmp_noise, cfg.joint_noise))
        else:
            if isinstance(self.world, WorldMixture):
                self._world_cfg = self.world.choose(rng)
            sample = self._world_cfg.draw(spec, rng, mass_factors=options.get("mass_factors"),
                                          trunk_com_offset=options.get("trunk_com_offset"))
        self.world_sample = sample
        self._rng_noise = np.random.default_rng(rng.integers(2**63))
        sensor_rng = None if sample.sensing is None else np.random.default_rng(self._rng_noise.integers(2**63))
        gen = PushGenerator(spec, self.pattern, self.push_config, rng) if self.push_config else None
        if "pushes" in options:
            gen = None
        controller = make_controller(self.controller_name, spec)
        if self.action_filter > 0 and self.action.offset_filter:
            controller = OffsetFilter(controller, self.action_filter)
        self.episode = assemble(spec, self.pattern, controller, sample, sensor_rng=sensor_rng,
                                reading_rng=self._rng_noise, pushes=gen, scripted=options.get("pushes", ()),
                                check_period=self.n_sub)
        self.sim, self.sensor, self.controller, self.rollout = (self.episode.sim, self.episode.sensor,
                                                                self.episode.controller, self.episode.rollout)
        meas = self.rollout.reset()
        self._steps = 0
        self._fallen = False
        self._ended = False
        self._warned_ended = False
        self._last_action[:] = 0.0
        if self.render_mode == "human":
            self.render()
        info = self._info(meas, unstable=False)
        info["world"] = sample.as_dict()
        return self._observation(meas), info

    def _check_options(self, options) -> dict:
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise BalanceEnvTypeError(f"reset options must be a dict, got {type(options).__name__}")
        bad = set(options) - set(_RESET_OPTIONS)
        if bad:
            raise BalanceEnvValueError(f"unknown reset option(s) {sorted(bad)}; allowed: {sorted(_RESET_OPTIONS)}"
                                       f"{_hint(sorted(bad), _RESET_OPTIONS)}")
        out = dict(options)
        if "world" in out:
            if "mass_factors" in out or "trunk_com_offset" in out:
                raise BalanceEnvValueError("reset options: give 'world' (a whole world sample) or "
                                           "'mass_factors' / 'trunk_com_offset' (which replace two of the env's "
                                           "draws), not both")
            out["world"] = WorldSample.from_dict(out["world"]).check(self.spec_robot)
        if "trunk_com_offset" in out:
            out["trunk_com_offset"] = finite_vector(out["trunk_com_offset"], "trunk_com_offset", 3, "m")
        if "pushes" in out:
            pushes = out["pushes"]
            if isinstance(pushes, (dict, str, bytes)) or not hasattr(pushes, "__iter__"):
                raise BalanceEnvTypeError(f"reset option 'pushes' must be a list of push dicts, got {pushes!r}")
            out["pushes"] = [scripted_push(self.spec_robot, self.pattern, p) for p in pushes]
        return out

    def step(self, action):
        if self.rollout is None:
            raise BalanceEnvRuntimeError("call reset() before step()")
        if self._ended and not self._warned_ended:
            gym.logger.warn("step() called after the episode ended (terminated or truncated); the world keeps "
                            "being stepped, but call reset() to start a new episode")
            self._warned_ended = True
        a = self._check_action(action)
        self._last_action[:] = a
        kwargs = self.action.apply(self.controller, a)
        status = self.rollout.advance(self.n_sub, **kwargs)
        meas, fell, unstable = status.meas, status.fell, status.unstable
        self._steps += 1
        self._fallen = fell
        if not unstable:
            try:
                terms = self.reward.terms(meas, self.pattern.sample(self.sim.tick), self.rollout.last_theta, fell)
                reward = self.reward.total(terms)
            except OverflowError:  # a diverged measurement (a COG error of 1e200 m: Python's float ** raises)
                reward = math.nan
            if not math.isfinite(reward):  # a non-finite measurement or target: no NaN reward, an end
                unstable = fell = self._fallen = True
                meas = None
        if unstable:
            obs = np.zeros(self.observation_space.shape, np.float32)
            terms = self.reward.unstable_terms()
            reward = self.reward.total(terms)
        else:
            obs = self._observation(meas)
        terminated = bool(fell)
        truncated = (not terminated) and self._steps >= self.episode_steps
        self._ended = self._ended or terminated or truncated
        info = self._info(meas, unstable)
        for k, v in terms.items():
            info[f"reward_{k}"] = float(v)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ actions
    def _check_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            n = self.action_space.shape[0]
            raise BalanceEnvValueError(f"action must be an array of {n} numbers, got {action!r}") from exc
        if a.shape != self.action_space.shape:
            raise BalanceEnvValueError(f"action has shape {a.shape}; action_mode {self.action_mode!r} needs shape "
                                       f"{self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise BalanceEnvValueError(f"action must be finite, got NaN/inf at indices {bad}")
        return np.clip(a, -1.0, 1.0)

    def push(self, impulse_xyz, duration: float = 0.05) -> PushRecord:
        """Apply an exact impulse (N·s, world frame, at the trunk) from the next step."""
        if self.rollout is None:
            raise BalanceEnvRuntimeError("call reset() before push()")
        imp = finite_vector(impulse_xyz, "impulse_xyz", 3, "N·s")
        duration = real(duration, "duration", lo=0.0, lo_open=True, unit="s")
        push, rec = scripted_push(self.spec_robot, self.pattern,
                                  {"start": self.sim.time, "impulse": imp, "duration": duration})
        self.rollout.schedule(push, rec)
        return rec

    @property
    def _push_log(self) -> list[PushRecord]:
        return self.rollout.push_log if self.rollout is not None else []

    # ------------------------------------------------------------------ measurement
    def _observation(self, meas) -> np.ndarray:
        return self.layout.observe(self.sim, self.pattern, meas, self.rollout.last_record, self._last_action)

    def _info(self, meas, unstable: bool) -> dict:
        info: dict[str, Any] = {
            "time": self.sim.time,
            "fallen": bool(self._fallen),
            "is_success": not self._fallen,  # so far; at the episode's end: "did not fall"
            "sim_unstable": bool(unstable),
            "pushes": [p.as_dict() for p in self._push_log],
        }
        if meas is not None:
            sample = self.pattern.sample(self.sim.tick)
            info["com_error"] = float(np.linalg.norm(sample.com - meas.com))
            info["com"] = meas.com.copy()
        rec = self.rollout.last_record
        if rec is not None:
            info["constraint_residual"] = float(rec.residual)
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """The current frame (``"rgb_array"``: a ``(height, width, 3)`` uint8 array) or a
        window update (``"human"``), with an overlay: the time, the controller and an arrow
        for the push acting now."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.sim is None:
            raise BalanceEnvRuntimeError("call reset() before render()")
        if self._renderer is None:  # closed earlier: rendering again opens a new one
            self._renderer = EnvRenderer(self.spec_robot, self.render_mode, self.width, self.height)
        sim = self.sim
        force = sim.data.xfrc_applied[self.spec_robot.trunk_body_id, :3]
        overlay = {"time": sim.time, "controller": self.controller_name,
                   "push": force.copy() if np.any(force) else None}
        return self._renderer.render(sim.model, sim.data, overlay)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


# ---------------------------------------------------------------------- gym.make hook
def fit_time_limit(env: gym.Env, registered: int) -> gym.Env:
    """``gym.make``'s hook for the registered ids (their ``additional_wrappers``): a
    ``TimeLimit`` of the id's registered ``max_episode_steps`` (``registered``) that is
    shorter than the episode the env was asked for (``episode_duration`` /
    ``control_period``: :attr:`BalanceEnv.episode_steps`) is replaced by one of exactly
    that episode, so that ``gym.make(id, episode_duration=15.0)`` is not cut at the id's
    10 s.  Anything else is returned as it is (and so every episode that fits the
    registered limit, the default ones included, is unchanged): no ``TimeLimit``
    (``max_episode_steps=-1``), a limit given to ``gym.make`` other than the registered
    one, an episode that fits.  No wrapper is added: ``env.spec.max_episode_steps`` is
    the limit in force, and ``gym.make(env.spec)`` makes the same env again."""
    if not isinstance(env, _TimeLimit):  # the hook runs right above gym.make's TimeLimit, if there is one
        return env
    steps = getattr(env.unwrapped, "episode_steps", None)
    if env._max_episode_steps != registered or not isinstance(steps, int) or steps <= registered:
        return env
    return type(env)(env.env, steps)  # its class: rl_zoo3 patches gymnasium's TimeLimit
