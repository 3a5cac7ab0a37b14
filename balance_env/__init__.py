"""balance_env: the COG-Jacobian whole-body balancer (Sugihara & Nakamura, IROS 2002)
on a MuJoCo HOAP-1, as a library and as Gymnasium environments.

Environment ids (``gym.make("balance_env:balance_env/HOAP1Stand-v2")`` works without a
prior import):

* ``balance_env/HOAP1Stand-v2``: standing pattern, a random push every 1–2 s of
  0.25–1.0 ``J_cap``; 10 s episodes (1000 agent steps of 10 ms).
* ``balance_env/HOAP1Walk-v2``: the default 10-step walk, random pushes every 1–2 s of
  0.1–0.4 ``J_cap``; episodes as long as the walk plus 1 s (10.36 s, 1036 agent steps).

Version 2 (:data:`ENV_VERSION`) simulates the realistic default world
(:data:`balance_env.world.REALISTIC_WORLD`: the creep-free contact and the COG estimated
through the nominal model, not the simulator's oracle) and observes the extras of
:mod:`balance_env.observations`.  The older ids stay registered unchanged, so that the
agents trained on them and the results made with them keep their meaning: ``-v1`` and
``-v0`` (registered with the same arguments) take the physical ``world=`` options, with
the model's contact, oracle sensing and the base observation by default.  CHANGELOG.md
says what differs between the versions.

Layout (the method's block diagram, bottom to top):

* robot: :mod:`.robot_spec` (the frozen :class:`RobotSpec`), :mod:`.mjcf` (building one
  from an MJCF by body names), :mod:`.robot` (the named robots ``hoap1``, ``biped25``,
  ``strider``); :mod:`.kinematics`, :mod:`.sensors`, :mod:`.support`;
* pattern: :mod:`.pattern` (the table the balancer modifies), :mod:`.posture` and
  :mod:`.ik` (standing posture, whole-body IK), :mod:`.footsteps`, :mod:`.preview` and
  :mod:`.walking` (the walking pattern), :mod:`.patterns` (the named, cached ones);
* phase 1: :mod:`.phase1` (inverted pendulum → referential COG displacement);
* phase 2: :mod:`.phase2` (COG Jacobian, whole-body weighted least squares; :mod:`.wls`);
* :mod:`.balancer` composes the phases; :mod:`.controllers` names it and its variants;
* servos and physics: :mod:`.sim`, :mod:`.pushes`, :mod:`.world` (how the simulated
  robot departs from the model);
* :mod:`.rollout`: the one closed loop (measure → controller → physics, fall check);
* the Gymnasium env: :mod:`.env` with :mod:`.actions`, :mod:`.observations`,
  :mod:`.rewards`, :mod:`.render`;
* :mod:`.benchmark` (suites, runner, statistics, report, the ``balance-evaluate`` CLI)
  and :mod:`.paper` (the paper's figures); learned agents in ``balance_env.agents``
  (the ``rl`` extra).

Robots, controllers, action modes and suites are registries, each a table of built-in
entries plus ``register_*`` / ``unregister_*`` in its own module (:mod:`.robot`,
:mod:`.controllers`, :mod:`.actions`, :mod:`.benchmark.suites`; docs/extending.md).

Errors raised on purpose derive from :class:`balance_env.errors.BalanceEnvError`.
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

from .actions import ActionMode, action_mode_names, register_action_mode, unregister_action_mode
from .balancer import Balancer, BalancerConfig
from .controllers import (
    CONTROLLERS,
    Controller,
    OpenLoop,
    controller_names,
    make_controller,
    register_controller,
    unregister_controller,
)
from .env import ENV_VERSION, BalanceEnv
from .errors import BalanceEnvError
from .mjcf import from_mjcf
from .pattern import Pattern, PatternSample, standing_pattern
from .patterns import named_pattern
from .pushes import PushConfig
from .robot import biped25, get_robot, hoap1, register_robot, robot_names, strider, unregister_robot
from .robot_spec import RobotSpec, RobotSpecError
from .rollout import Rollout
from .sim import Push, Simulation
from .walking import walking_pattern
from .world import REALISTIC_WORLD, WorldConfig, WorldSample, build_model, world_model

__all__ = [
    "ENV_VERSION", "STAND_ID", "STAND_ID_V0", "STAND_ID_V1", "WALK_ID", "WALK_ID_V0", "WALK_ID_V1",
    "REALISTIC_WORLD", "WorldSample", "build_model",
    "BalanceEnv", "BalanceEnvError", "Balancer", "BalancerConfig", "CONTROLLERS",
    "Controller", "OpenLoop", "Pattern", "PatternSample", "Push", "PushConfig", "RobotSpec", "RobotSpecError",
    "Rollout", "Simulation", "WorldConfig", "biped25", "from_mjcf", "hoap1", "make_controller", "named_pattern",
    "standing_pattern", "strider", "walking_pattern", "world_model",
    "ActionMode", "action_mode_names", "register_action_mode", "unregister_action_mode", "controller_names",
    "register_controller", "unregister_controller", "get_robot", "register_robot", "robot_names", "unregister_robot",
]

__version__ = "0.1.0"

STAND_ID = f"balance_env/HOAP1Stand-v{ENV_VERSION}"
WALK_ID = f"balance_env/HOAP1Walk-v{ENV_VERSION}"
STAND_ID_V1 = "balance_env/HOAP1Stand-v1"
WALK_ID_V1 = "balance_env/HOAP1Walk-v1"
STAND_ID_V0 = "balance_env/HOAP1Stand-v0"
WALK_ID_V0 = "balance_env/HOAP1Walk-v0"

_STAND = {"pattern": "stand", "pushes": {"magnitude": (0.25, 1.0), "unit": "jcap", "interval": (1.0, 2.0)}}
_WALK = {"pattern": "walk", "pushes": {"magnitude": (0.1, 0.4), "unit": "jcap", "interval": (1.0, 2.0)}}
_CURRENT = {"world": REALISTIC_WORLD, "observation_extras": "all"}



def _register(env_id: str, kwargs: dict, max_episode_steps: int) -> None:
    """Register ``env_id`` (unless it is already) with gym.make's hook
    :func:`balance_env.env.fit_time_limit`: ``max_episode_steps`` is the TimeLimit of the
    default episode, extended by the hook to a longer ``episode_duration`` (or a shorter
    ``control_period``) that the kwargs of ``gym.make`` ask for."""
    if env_id not in registry:
        hook = WrapperSpec("FitTimeLimit", "balance_env.env:fit_time_limit", {"registered": max_episode_steps})
        register(id=env_id, entry_point="balance_env.env:BalanceEnv", max_episode_steps=max_episode_steps,
                 kwargs=kwargs, additional_wrappers=(hook,))


for _id, _kwargs in ((STAND_ID, {**_STAND, **_CURRENT}), (STAND_ID_V1, _STAND), (STAND_ID_V0, _STAND)):
    _register(_id, _kwargs, 1000)  # 10 s of 10 ms steps
for _id, _kwargs in ((WALK_ID, {**_WALK, **_CURRENT}), (WALK_ID_V1, _WALK), (WALK_ID_V0, _WALK)):
    # max_episode_steps is a bound: the env itself truncates at the walk's end + 1 s (1036 steps)
    _register(_id, _kwargs, 1100)
