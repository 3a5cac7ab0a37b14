"""The episode runner: one scenario, one controller, the same measurements for all.

Controllers (:func:`controller_names`): the analytic ones by name (``open_loop``,
``cog_jacobian``, ``legs_only``, ``ankles_only``, ``cog_jacobian_clamped``,
``cog_jacobian_world``, ``cog_jacobian_guarded``), ``joint_residual`` (the environment
in its pure-RL mode with a zero action: open loop again, through the other code path,
as a check), and saved agents ``ppo:PATH`` / ``sac:PATH`` or bundled ones ``ppo:NAME``
(:func:`bundled_controllers`).

A scenario's ``world`` (a :class:`balance_env.world.WorldSample` dict) is built with
:func:`balance_env.world.build_model` and simulated by ``Simulation(..., world=)`` (servo
and floor departures at run time); its sensing, when not the oracle, is the sensor of
:func:`balance_env.sensing.make_sensor` (noise from a generator fixed by the scenario's
index) and is what the controller sees; the metrics are always the true state.

Every episode is checked for a fall every 10 ms, after the control period's last
1 ms tick (the rule of :func:`balance_env.sim.fallen`, reference height
``RobotSpec.stand_trunk_height``), and its metrics are sampled at the same instants,
whichever path runs it.  Agents need the ``rl`` extra (torch, SB3); they are imported
only when an agent runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ..controllers import CONTROLLERS, make_controller
from ..env import BalanceEnv
from ..errors import BalanceEnvFileError, BalanceEnvTypeError, BalanceEnvValueError
from ..pattern import Pattern
from ..patterns import named_pattern
from ..robot import RobotSpec, hoap1
from ..rollout import Rollout, StepStatus
from ..sensing import SensingConfig, make_sensor
from ..sensors import Measurement
from ..sim import Push, Simulation, fallen
from ..support import support_margin
from ..world import WorldSample, build_model, world_model
from .suites import Scenario

__all__ = [
    "CHECK_PERIOD", "AGENT_ALGOS", "run_episode", "envelope_search", "controller_names", "check_controller",
    "is_agent", "bundled_controllers", "agent_path", "agent_fingerprint",
]

CHECK_PERIOD = 10  # ticks between fall checks / metric samples (the env's default control period)
AGENT_ALGOS = ("ppo", "sac")

#: ``on_check(sim)``: called at every fall check, after the period's last tick.
CheckHook = Callable[[Simulation], None]


def controller_names() -> list[str]:
    """The named (non-agent) controllers the runner knows."""
    return [*CONTROLLERS, "joint_residual"]


def is_agent(name: str) -> bool:
    """Whether ``name`` is a saved-agent controller (``ALGO:PATH`` or ``ALGO:NAME``)."""
    algo, sep, _ = name.partition(":")
    return bool(sep) and algo in AGENT_ALGOS


def _agents():
    """The optional RL layer (``balance_env.agents``; the ``rl`` extra)."""
    try:
        import balance_env.agents as agents
        import balance_env.agents.files  # noqa: F401  (find_run_config, zoo_params_dir)
        import balance_env.agents.loading  # noqa: F401  (agent_model_path)
        import balance_env.agents.safeload  # noqa: F401  (trusted, read_obs_normalization)
    except ImportError as exc:
        raise BalanceEnvValueError(f"agents need the rl extra (pip install 'balance_env[rl]'): {exc}") from exc
    return agents


def _bundled() -> dict[str, Path]:
    """Bundled agent name -> model file."""
    return _agents().bundled_agents()


def agent_path(name: str) -> Path:
    """The model file of an agent controller: ``ALGO:NAME`` of a bundled agent, else
    ``ALGO:PATH`` (a ``.zip`` suffix may be left out); see
    :func:`balance_env.agents.loading.agent_model_path`."""
    return _agents().loading.agent_model_path(name.partition(":")[2])


def agent_fingerprint(name: str) -> str:
    """SHA-256 (16 hex digits) of the files that decide an agent's actions: the model,
    its VecNormalize statistics and its run's ``config.yml`` (those that exist).  A
    retrained agent under the same name gets another fingerprint."""
    path = agent_path(name)
    files = _agents().files
    # the .pkl where there is one (so that an agent's fingerprint did not change when its
    # .npz was added beside it), else the .npz
    stats = files.find_companion(path, "vecnormalize")[0] or files.find_companion(path, "vecnormalize", "npz")[0]
    h = hashlib.sha256()
    for p in (path, stats, files.find_run_config(path)):
        if p is not None and Path(p).is_file():
            h.update(Path(p).name.encode())
            h.update(Path(p).read_bytes())
    return h.hexdigest()[:16]


def bundled_controllers(suite: str | None = None) -> list[str]:
    """``ALGO:NAME`` of every bundled agent, sorted by name; with ``suite``, only those
    trained on that suite's pattern (Stand ids for the stand-* suites, Walk ids for the
    walk-* suites; all for the envelope)."""
    import yaml

    out = []
    for name, model in sorted(_bundled().items()):
        cfg_path = model.parent / "config.yml"
        cfg = yaml.safe_load(cfg_path.read_text()) if cfg_path.is_file() else {}
        env_id = str(cfg.get("env_id", ""))
        if suite is not None and suite != "envelope":
            if ("Stand" if suite.startswith("stand") else "Walk") not in env_id:
                continue
        out.append(f"{cfg.get('algo', 'ppo')}:{name}")
    return out


def _check_model_zip(name: str, path: Path) -> None:
    """Open an SB3 model archive and read its data (CRC of every member, the JSON
    ``data`` entry) without importing torch: a corrupt file fails here, up front."""
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
            if bad is not None:
                raise BalanceEnvValueError(f"{path}: corrupt member {bad!r} (controller {name!r})")
            names = z.namelist()
            if "data" not in names or "policy.pth" not in names:
                raise BalanceEnvValueError(f"{path} is not an SB3 model: it lacks 'data'/'policy.pth' "
                                           f"(has {names[:6]}; controller {name!r})")
            json.loads(z.read("data"))
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, BalanceEnvValueError):
            raise
        raise BalanceEnvValueError(f"{path} is not a readable SB3 model zip ({type(exc).__name__}: {exc}; "
                                   f"controller {name!r})") from exc


def check_controller(name: str, action_mode: str | None = None) -> None:
    """Raise a clear error for an unknown controller name, a missing agent file, an
    unreadable model archive, a model that says nothing of its action mode (no
    ``config.yml``, no rl-zoo3 ``args.yml``) when ``action_mode`` is not given either, or
    (unless trusted: ``BALANCE_ENV_TRUST_AGENT=1``) VecNormalize statistics that the safe
    loader refuses (a ``.pkl`` that refers to anything but statistics).  Cheap: no model
    is loaded (no torch)."""
    if not isinstance(name, str):
        raise BalanceEnvTypeError(f"a controller must be a string, got {type(name).__name__}")
    if name in CONTROLLERS or name == "joint_residual":
        return
    if is_agent(name):
        if not name.partition(":")[2]:
            raise BalanceEnvValueError(f"controller {name!r} has no model path after the ':'")
        path = agent_path(name)
        if not path.is_file():
            raise BalanceEnvFileError(f"agent file not found: {path} (controller {name!r}; a bundled agent is "
                                      f"ALGO:NAME, else ALGO:PATH to a model.zip)")
        _check_model_zip(name, path)
        files = _agents().files
        if action_mode is None and files.find_run_config(path) is None and files.zoo_params_dir(path) is None:
            raise BalanceEnvValueError(f"{path}: no config.yml beside it or above it and no rl-zoo3 args.yml "
                                       f"(controller {name!r}); give the model's action mode "
                                       f"(--agent-action-mode) and env kwargs (--agent-env-kwargs)")
        safeload = _agents().safeload
        stats, _ = files.find_vecnormalize(path)
        if stats is not None and not safeload.trusted():
            safeload.read_obs_normalization(stats)  # a refused pickle fails here, before any episode
        return
    raise BalanceEnvValueError(f"unknown controller {name!r}; known: {', '.join(controller_names())}, "
                               f"{', '.join(a + ':PATH' for a in AGENT_ALGOS)}")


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


def _world_sim(sc: Scenario, spec: RobotSpec) -> tuple[Simulation, Callable[[Simulation], Measurement] | None]:
    """The scenario's simulation and the controller's sensor (``None``: exact state)."""
    if sc.world is None:
        return Simulation(spec, world_model(spec, mass_factors=sc.mass_factors,
                                            trunk_com_offset=sc.trunk_com_offset)), None
    sample = WorldSample.from_dict(sc.world).check(spec)
    sim = Simulation(spec, build_model(spec, sample), world=sample)
    sensing = SensingConfig.coerce(sample.sensing)
    if sensing.exact:
        return sim, None
    sensor = make_sensor(spec, sensing, _sensor_rng(sc))
    sensor.reset()
    return sim, sensor


def _run_analytic(name: str, sc: Scenario, spec: RobotSpec, pushes: list[dict], on_check: CheckHook | None) -> dict:
    pattern = named_pattern(spec, sc.pattern)
    sim, sense = _world_sim(sc, spec)
    ro = Rollout(sim, make_controller(name, spec), pattern, sense=sense, check_period=CHECK_PERIOD)
    for p in pushes:
        ro.schedule(Push(p["start"], tuple(p["impulse"]), p.get("duration", 0.05)))
    ro.reset()
    mon = _Monitor(spec, pattern)

    def check(r: Rollout, status: StepStatus) -> None:
        if on_check is not None:
            on_check(r.sim)
        mon.sample(r.sim, status.meas if sense is None else None)  # the metrics: the true state

    res = ro.run(sc.duration, on_check=check)
    return mon.result(res.fell, round(res.time_of_fall, 3) if res.fell else None, res.unstable)


def _load_agent(name: str, action_mode: str | None, env_kwargs: dict | None):
    algo = name.partition(":")[0]
    kw: dict[str, Any] = {}
    if action_mode is not None:
        kw["action_mode"] = action_mode
    if env_kwargs is not None:
        kw["env_kwargs"] = dict(env_kwargs)
    return _agents().load_agent(f"{algo}:{agent_path(name)}", **kw)


def _run_env(name: str, sc: Scenario, spec: RobotSpec, pushes: list[dict], on_check: CheckHook | None,
             action_mode: str | None, agent_env_kwargs: dict | None) -> dict:
    if name == "joint_residual":
        agent, env_kwargs = None, {"action_mode": "joint_residual"}
    else:
        agent = _load_agent(name, action_mode, agent_env_kwargs)
        # the id's registered arguments first (e.g. the -v2 ids' observation extras), then the run's
        registered = dict(gym.spec(agent.env_id).kwargs) if agent.env_id in gym.registry else {}
        env_kwargs = {**registered, **agent.env_kwargs}
        env_kwargs["action_mode"] = agent.action_mode
        period = env_kwargs.get("control_period", CHECK_PERIOD * 0.001)
        if abs(period - CHECK_PERIOD * 0.001) > 1e-12:
            raise BalanceEnvValueError(f"agent {name!r} was trained with control_period {period} s; the benchmark "
                                       f"runs agents at {CHECK_PERIOD * 0.001} s")
    env_kwargs.update(pattern=sc.pattern, pushes=None, control_period=CHECK_PERIOD * 0.001,
                      episode_duration=sc.duration, world=None)
    env = BalanceEnv(robot=spec, **env_kwargs)
    options: dict[str, Any] = {"pushes": pushes}
    if sc.world is not None:
        options["world"] = dict(sc.world)
    if sc.mass_factors is not None:
        options["mass_factors"] = list(sc.mass_factors)
    if sc.trunk_com_offset is not None:
        options["trunk_com_offset"] = list(sc.trunk_com_offset)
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


def run_episode(controller: str, sc: Scenario, spec: RobotSpec | None = None,
                impulse_scale: float | None = None, *, action_mode: str | None = None,
                env_kwargs: dict | None = None, on_check: CheckHook | None = None) -> dict:
    """Run one scenario with one controller; returns the episode's metrics.

    ``impulse_scale`` (envelope search) replaces the pushes' magnitude, in N·s.
    ``action_mode`` and ``env_kwargs`` (agents only) describe a model saved without
    this project's ``config.yml`` (e.g. one rl-baselines3-zoo trained); they are handed
    to :func:`balance_env.agents.load_agent`.  ``on_check(sim)`` is called at every fall
    check (every 10 ms, after the period's last tick), e.g. to record the trajectory."""
    spec = spec or hoap1()
    if (action_mode is not None or env_kwargs is not None) and not is_agent(controller):
        raise BalanceEnvValueError(f"action_mode/env_kwargs apply to agents (ALGO:PATH) only, not to {controller!r}")
    pushes = [dict(p) for p in sc.pushes]
    if impulse_scale is not None:
        for p in pushes:
            p["impulse"] = [impulse_scale * np.cos(p["direction"]), impulse_scale * np.sin(p["direction"]), 0.0]
    if controller in CONTROLLERS:
        return _run_analytic(controller, sc, spec, pushes, on_check)
    return _run_env(controller, sc, spec, pushes, on_check, action_mode, env_kwargs)


def envelope_search(controller: str, sc: Scenario, spec: RobotSpec | None = None,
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
