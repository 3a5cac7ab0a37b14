"""The episode runner: one scenario, one controller, the same measurements for all.

Controllers (:func:`controller_names`): the analytic ones by name (``open_loop``,
``cog_jacobian``, ``legs_only``, ``ankles_only``, ``cog_jacobian_clamped``,
``cog_jacobian_world``, ``cog_jacobian_guarded``, ..., and those registered with
:func:`balance_env.controllers.register_controller`), ``joint_residual`` (the environment
in its pure-RL mode with a zero action: open loop again, through the other code path,
as a check), and learned policies: a :class:`balance_env.policies.Policy` object, or its
name ``PREFIX:REST`` resolved through the registry of :mod:`balance_env.policies` (saved
agents ``ppo:PATH`` / ``sac:PATH`` or bundled ones ``ppo:NAME``, :func:`bundled_controllers`,
from the loaders ``balance_env.agents`` registers as entry points).

A scenario runs on its robot (:attr:`Scenario.robot`, by name; the default robot when
it names none) unless a robot is given.  Its world is a
:class:`balance_env.world.WorldSample` (:func:`scenario_world`: the scenario's ``world``
dict, or the sample of its ``mass_factors`` / ``trunk_com_offset``), and every episode is
assembled by :func:`balance_env.episode.assemble` (the analytic controllers) or by the env,
which assembles its own the same way (``joint_residual`` and learned policies, given the
sample as its reset option ``world``).  The sensing, when not the oracle, is what the
controller sees (noise from a generator fixed by the scenario's index); the metrics are
always the true state.

Every episode is checked for a fall every 10 ms, after the control period's last
1 ms tick (the rule of :func:`balance_env.sim.fallen`, reference height
``RobotSpec.stand_trunk_height``), and its metrics are sampled at the same instants,
whichever path runs it.  The runner never imports ``balance_env.agents``: what it needs
of a policy name (its checks, fingerprint, the bundled names, the policy itself) comes
from the name's :class:`~balance_env.policies.PolicyLoader`.  The ``ppo:`` / ``sac:``
policies need the ``rl`` extra (torch, SB3); their loader says so up front when it is
missing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from ..constants import TICK
from ..controllers import controller_names as _controller_names
from ..env import BalanceEnv
from ..episode import assemble, world_sim
from ..errors import BalanceEnvTypeError, BalanceEnvValueError
from ..pattern import Pattern
from ..patterns import named_pattern
from ..policies import Policy, is_policy_name, load_policy, policy_loader, policy_loaders
from ..robot import RobotSpec, get_robot, robot_name
from ..rollout import Rollout, StepStatus
from ..sensors import Measurement
from ..sim import Push, Simulation, fallen
from ..support import support_margin
from ..world import WorldSample, legacy_world
from .suites import Scenario

__all__ = [
    "CHECK_PERIOD", "run_episode", "envelope_search", "controller_names", "check_controller", "is_agent",
    "bundled_controllers", "agent_fingerprint", "scenario_world",
]

CHECK_PERIOD = 10  # ticks between fall checks / metric samples (the env's default control period)

#: ``on_check(sim)``: called at every fall check, after the period's last tick.
CheckHook = Callable[[Simulation], None]


def controller_names() -> list[str]:
    """The named (non-agent) controllers the runner knows: every controller of
    :func:`balance_env.controllers.controller_names` (built in and registered), and
    ``joint_residual``."""
    return [*_controller_names(), "joint_residual"]


def is_agent(name) -> bool:
    """Whether ``name`` is a learned policy's name (``PREFIX:REST`` of a registered
    policy loader, e.g. ``ppo:PATH`` or ``ppo:NAME``)."""
    return is_policy_name(name)


def agent_fingerprint(name: str) -> str:
    """A short hash of what decides a learned policy's actions (for ``ppo:`` / ``sac:``:
    SHA-256, 16 hex digits, of the model, its VecNormalize statistics and its run's
    ``config.yml``), from the name's loader.  A retrained agent under the same name gets
    another fingerprint."""
    return policy_loader(name).fingerprint(name)


def bundled_controllers(suite: str | None = None) -> list[str]:
    """The names of the policies that come with the registered loaders (``ALGO:NAME`` of
    every bundled agent), sorted by name; with ``suite``, only those meant for that suite
    (trained on its pattern: Stand ids for the stand-* suites, Walk ids for the walk-*
    suites; all for the envelope)."""
    out: list[str] = []
    seen: set[int] = set()
    for loader in policy_loaders().values():
        if id(loader) not in seen:  # one loader may serve several prefixes
            seen.add(id(loader))
            out += [n for n in loader.bundled(suite) if n not in out]
    return sorted(out, key=lambda n: n.partition(":")[2])


def _unknown(name: str) -> BalanceEnvValueError:
    known = [*controller_names(), *(f"{p}:PATH" for p in policy_loaders())]
    return BalanceEnvValueError(f"unknown controller {name!r}; known: {', '.join(known)}")


def check_controller(name: str, action_mode: str | None = None) -> None:
    """Raise a clear error for an unknown controller name or, for a learned policy's
    name, whatever its loader's up-front check finds (for ``ppo:`` / ``sac:``: a
    missing agent file, an unreadable model archive, a model that says nothing of its
    action mode when ``action_mode`` is not given either, VecNormalize statistics that
    the safe loader refuses, the rl extra missing).  Cheap: no model is loaded."""
    if not isinstance(name, str):
        raise BalanceEnvTypeError(f"a controller must be a string, got {type(name).__name__}")
    if name in controller_names():
        return
    if is_policy_name(name):
        policy_loader(name).check(name, action_mode)
        return
    raise _unknown(name)


# ---------------------------------------------------------------------- episodes
class _Monitor:
    """Metrics sampled every :data:`CHECK_PERIOD` ticks."""

    def __init__(self, spec: RobotSpec, pattern: Pattern):
        self.spec, self.pattern = spec, pattern
        self.max_com_error = 0.0
        self.min_zmp_margin = math.inf
        self.peak_torque = 0.0
        self.z0 = spec.stand_trunk_height

    def sample(self, sim: Simulation, meas: Measurement | None = None) -> bool:
        """Record the metrics of the current state (``meas``: its measurement, if the
        caller has it); True if the robot has fallen."""
        meas = sim.measure() if meas is None else meas
        sample = self.pattern.sample(sim.tick)
        self.max_com_error = max(self.max_com_error, float(np.linalg.norm(meas.com - sample.com)))
        contact = meas.sole_force > 1e-3
        if contact.any() and np.isfinite(meas.zmp[0]):
            margin = support_margin(meas.sole_pos, meas.sole_rot, self.spec.sole_half_extents, contact, meas.zmp)
            self.min_zmp_margin = min(self.min_zmp_margin, margin)
        self.peak_torque = max(self.peak_torque, float(np.max(np.abs(sim.data.actuator_force))))
        return fallen(self.spec, sim.model, sim.data, self.z0)

    def result(self, fell: bool, t_fall: float | None, unstable: bool) -> dict:
        return {"fallen": bool(fell), "time_of_fall": t_fall, "sim_unstable": bool(unstable),
                "max_com_error": self.max_com_error,
                "min_zmp_margin": None if math.isinf(self.min_zmp_margin) else self.min_zmp_margin,
                "peak_joint_torque": self.peak_torque}


def _sensor_rng(sc: Scenario) -> np.random.Generator:
    """The sensor noise generator of a scenario (fixed by its suite-independent index)."""
    return np.random.default_rng([int(sc.index), 0x5E45])


def scenario_world(sc: Scenario, spec: RobotSpec) -> WorldSample:
    """The world a scenario simulates: its ``world`` dict as a sample, or (a scenario
    without one) the sample of its ``mass_factors`` / ``trunk_com_offset``
    (:func:`balance_env.world.legacy_world`)."""
    if sc.world is None:
        return legacy_world(spec, mass_factors=sc.mass_factors, trunk_com_offset=sc.trunk_com_offset)
    return WorldSample.from_dict(sc.world).check(spec)


def _world_sim(sc: Scenario, spec: RobotSpec) -> tuple[Simulation, Callable[[Simulation], Measurement] | None]:
    """The scenario's simulation and the controller's sensor (``None``: exact state), as
    :func:`run_episode` assembles them."""
    return world_sim(spec, scenario_world(sc, spec), sensor_rng=_sensor_rng(sc))


def _run_analytic(name: str, sc: Scenario, spec: RobotSpec, pushes: list[dict], on_check: CheckHook | None) -> dict:
    pattern = named_pattern(spec, sc.pattern)
    scripted = [Push(p["start"], tuple(p["impulse"]), p.get("duration", 0.05)) for p in pushes]
    episode = assemble(spec, pattern, name, scenario_world(sc, spec), sensor_rng=_sensor_rng(sc), scripted=scripted,
                       check_period=CHECK_PERIOD)
    ro, sense = episode.rollout, episode.sensor
    ro.reset()
    mon = _Monitor(spec, pattern)

    def check(r: Rollout, status: StepStatus) -> None:
        if on_check is not None:
            on_check(r.sim)
        mon.sample(r.sim, status.meas if sense is None else None)  # the metrics: the true state

    res = ro.run(sc.duration, on_check=check)
    return mon.result(res.fell, round(res.time_of_fall, 3) if res.fell else None, res.unstable)


def _run_env(name: str, policy: Policy | None, sc: Scenario, spec: RobotSpec, pushes: list[dict],
             on_check: CheckHook | None) -> dict:
    """The episode in the env: ``policy`` acting (None: ``joint_residual``'s zero action)."""
    agent = policy
    if agent is None:
        env_kwargs = {"action_mode": "joint_residual"}
    else:
        # the id's registered arguments first (e.g. the -v2 ids' observation extras), then the run's
        registered = dict(gym.spec(agent.env_id).kwargs) if agent.env_id in gym.registry else {}
        env_kwargs = {**registered, **agent.env_kwargs}
        trained_on = env_kwargs.pop("robot", None)
        if trained_on is not None and robot_name(trained_on) != robot_name(spec):
            raise BalanceEnvValueError(f"agent {name!r} acts on robot {robot_name(trained_on)!r}; the scenario is "
                                       f"for robot {robot_name(spec)!r}")
        env_kwargs["action_mode"] = agent.action_mode
        period = env_kwargs.get("control_period", CHECK_PERIOD * TICK)
        if abs(period - CHECK_PERIOD * TICK) > 1e-12:
            raise BalanceEnvValueError(f"agent {name!r} was trained with control_period {period} s; the benchmark "
                                       f"runs agents at {CHECK_PERIOD * TICK} s")
    env_kwargs.update(pattern=sc.pattern, pushes=None, control_period=CHECK_PERIOD * TICK,
                      episode_duration=sc.duration, world=None)
    env = BalanceEnv(robot=spec, **env_kwargs)
    options: dict[str, Any] = {"pushes": pushes, "world": scenario_world(sc, spec)}
    obs, _ = env.reset(seed=0, options=options)
    mon = _Monitor(spec, env.pattern)
    zero = np.zeros(env.action_space.shape, np.float32)
    while True:
        action = zero if agent is None else agent.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        if info["sim_unstable"]:
            return mon.result(True, round(env.sim.time, 3), True)
        if on_check is not None:
            on_check(env.sim)
        if mon.sample(env.sim):
            return mon.result(True, round(env.sim.time, 3), False)
        if term or trunc:
            return mon.result(bool(term), round(env.sim.time, 3) if term else None, False)


def _robot_of(sc: Scenario, spec: RobotSpec | str | None) -> RobotSpec:
    """The robot an episode runs on: ``spec`` if given (a scenario that names another
    robot is refused), else the scenario's own (:attr:`Scenario.robot`), else the default."""
    if spec is None:
        return get_robot(sc.robot)
    robot = get_robot(spec)
    if sc.robot is not None and robot_name(robot) != sc.robot:
        raise BalanceEnvValueError(f"scenario {sc.suite}[{sc.index}] is for robot {sc.robot!r}, not "
                                   f"{robot_name(robot)!r}: its pushes and durations were drawn for that robot")
    return robot


def run_episode(controller: str | Policy, sc: Scenario, spec: RobotSpec | str | None = None,
                impulse_scale: float | None = None, *, action_mode: str | None = None,
                env_kwargs: dict | None = None, on_check: CheckHook | None = None) -> dict:
    """Run one scenario with one controller; returns the episode's metrics.

    ``controller``: a name (:func:`controller_names`, or a learned policy's
    ``PREFIX:REST``, loaded through :func:`balance_env.policies.load_policy`), or a
    :class:`~balance_env.policies.Policy` object (``predict``, ``env_id``,
    ``action_mode``, ``env_kwargs``).  ``impulse_scale`` (envelope search) replaces the
    pushes' magnitude, in N·s.  ``action_mode`` and ``env_kwargs`` (policy names only)
    describe a model saved without them (e.g. one rl-baselines3-zoo trained); they are
    handed to the name's loader.  ``on_check(sim)`` is called at every fall check (every
    10 ms, after the period's last tick), e.g. to record the trajectory.  ``spec``: the
    robot (a :class:`RobotSpec` or a name; default: the scenario's, :attr:`Scenario.robot`)."""
    spec = _robot_of(sc, spec)
    by_name = isinstance(controller, str)
    if (action_mode is not None or env_kwargs is not None) and not (by_name and is_agent(controller)):
        raise BalanceEnvValueError(f"action_mode/env_kwargs apply to agents (ALGO:PATH) only, not to {controller!r}")
    pushes = [dict(p) for p in sc.pushes]
    if impulse_scale is not None:
        for p in pushes:
            p["impulse"] = [impulse_scale * np.cos(p["direction"]), impulse_scale * np.sin(p["direction"]), 0.0]
    if not by_name:
        if not isinstance(controller, Policy):
            raise BalanceEnvTypeError(f"a controller is a name or a policy (predict, env_id, action_mode, "
                                      f"env_kwargs), got {type(controller).__name__}")
        return _run_env(repr(controller), controller, sc, spec, pushes, on_check)
    if controller == "joint_residual":
        return _run_env(controller, None, sc, spec, pushes, on_check)
    if controller in _controller_names():
        return _run_analytic(controller, sc, spec, pushes, on_check)
    if not is_agent(controller):
        raise _unknown(controller)
    policy = load_policy(controller, action_mode=action_mode, env_kwargs=env_kwargs)
    return _run_env(controller, policy, sc, spec, pushes, on_check)


def envelope_search(controller: str, sc: Scenario, spec: RobotSpec | str | None = None,
                    hi: float = 5.0, tol: float = 0.05, **agent_options: Any) -> dict:
    """Largest single push survived along the scenario's push direction (bisection to
    ``tol`` N·s below ``hi``); ``agent_options`` as for :func:`run_episode`."""
    lo = 0.0
    if not run_episode(controller, sc, spec, impulse_scale=tol, **agent_options)["fallen"]:
        lo = tol
    else:
        return {"fallen": True, "critical_impulse": 0.0, "direction": sc.pushes[0]["direction"],
                "pattern": sc.pattern, "evaluations": 1}
    evaluations = 1
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        evaluations += 1
        if run_episode(controller, sc, spec, impulse_scale=mid, **agent_options)["fallen"]:
            hi = mid
        else:
            lo = mid
    return {"fallen": False, "critical_impulse": lo, "direction": sc.pushes[0]["direction"],
            "pattern": sc.pattern, "evaluations": evaluations}
