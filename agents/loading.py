"""Trained agents for evaluation: :func:`load_agent` (a run of this project, a bundled
agent, or any SB3 model given its action mode), :class:`Agent` and
:func:`bundled_agents`.

What the loader needs besides the model zip, in order:

1. this project's run ``config.yml`` (the model's folder or the one above): env id,
   action mode, env kwargs, and whether observations were normalised;
2. otherwise an rl-zoo3 run folder (``<run>/<env name>/args.yml``, ``config.yml``): its
   env id and env kwargs (the action mode is ``env_kwargs["action_mode"]`` or the env's default);
3. otherwise the caller's ``action_mode`` (and ``env_kwargs``, ``env_id``); without
   one the loader refuses, naming what it looked for.

VecNormalize statistics are looked up next to the model (see
:func:`~balance_env.agents.files.find_vecnormalize`: ``vecnormalize.npz`` before
``vecnormalize.pkl``).

**Nothing from the files runs** (by default).  The model zip is read as JSON and
tensors, the policy rebuilt from the algorithm, the spaces of the env the project builds
for the agent and the readable ``policy_kwargs``; the statistics come from the ``.npz``
(arrays), or a ``.pkl`` read by a restricted unpickler; see
:mod:`balance_env.agents.safeload`.  ``trust=True`` or ``BALANCE_ENV_TRUST_AGENT=1``
lets SB3's own ``load`` and ``pickle.load`` read them instead (with a warning: they run
code from the file), e.g. for a policy class or activation the safe loader does not
rebuild.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

import balance_env  # noqa: F401  (registers the ids)
from balance_env.actions import action_mode_names, make_action_mode
from balance_env.env import BalanceEnv
from balance_env.errors import (
    BalanceEnvFileError,
    BalanceEnvTypeError,
    BalanceEnvValueError,
)
from balance_env.robot import DEFAULT_ROBOT, get_robot

from .envs import limit_threads
from .files import CONFIG_NAME, find_run_config, find_vecnormalize, zoo_params_dir
from .hparams import ALGO_NAMES, DEFAULT_ACTION_MODE, normalize_kwargs
from .models import get_algo_class
from .safeload import (
    ObsNormalization,
    check_saved_algo,
    file_space_shapes,
    load_model_safe,
    read_model_zip,
    read_obs_normalization,
    trusted,
    warn_trusted,
)
from .seeds import EVAL_SEED_BASE

__all__ = ["PRETRAINED_DIR", "Agent", "agent_model_path", "bundled_agents", "load_agent", "evaluate_agent",
           "read_zoo_args"]

#: The bundled agents: ``pretrained/<name>/{model.zip, config.yml, vecnormalize.npz, vecnormalize.pkl}``.
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"


def bundled_agents() -> dict[str, Path]:
    """Name → ``model.zip`` of every bundled agent (a folder under ``pretrained/`` with a
    ``model.zip`` and a ``config.yml``), sorted by name.  ``load_agent("ppo:NAME")`` loads one."""
    if not PRETRAINED_DIR.is_dir():
        return {}
    return {d.name: d / "model.zip" for d in sorted(PRETRAINED_DIR.iterdir())
            if (d / "model.zip").is_file() and (d / CONFIG_NAME).is_file()}


class _ZooLoader(yaml.SafeLoader):
    """SafeLoader that also reads the ``OrderedDict`` rl-zoo3 writes into ``args.yml``."""


def _ordered_dict(loader, node):
    pairs = loader.construct_sequence(node.value[0], deep=True) if isinstance(node, yaml.SequenceNode) else []
    return {k: v for k, v in pairs}


_ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def read_zoo_args(folder: str | Path, name: str = "args.yml") -> dict:
    """rl-zoo3's ``args.yml`` of a run (its command-line arguments; or ``config.yml``,
    its hyperparameters) as a dict."""
    path = Path(folder) / name
    try:
        with open(path) as f:
            args = yaml.load(f, Loader=_ZooLoader)  # noqa: S506  (a SafeLoader with one extra, data-only tag)
    except (OSError, yaml.YAMLError) as exc:
        raise BalanceEnvFileError(f"cannot read rl-zoo3 arguments {path}: {exc}") from exc
    if not isinstance(args, dict):
        raise BalanceEnvValueError(f"{path} is not rl-zoo3's args.yml (not a mapping)")
    return args


def _load_vecnormalize(path: Path, trust: bool = False) -> ObsNormalization:
    """The statistics, frozen for evaluation (``.npz``, or a ``.pkl``: restricted unless trusted)."""
    vn = read_obs_normalization(path, trust)
    vn.norm_reward = False
    return vn


class Agent:
    """A trained policy for evaluation: ``predict(obs) -> action`` (deterministic), with
    the run's observation normalisation applied (``training=False``, stats frozen).

    Attributes:
        algo: ``"ppo"`` or ``"sac"``.
        model: a :class:`~balance_env.agents.safeload.SafeModel` (``predict``, ``policy``,
            the spaces, ``num_timesteps``), or the SB3 model itself when loaded trusted.
        vecnormalize: the observation normalisation statistics, an
            :class:`~balance_env.agents.safeload.ObsNormalization` (``obs_rms``,
            ``normalize_obs``; None if the run did not normalise).
        config: the run's ``config.yml`` (None if the model has none).
        env_id, action_mode, env_kwargs: what to build the matching env from (``env_id``
            may be None for a model saved without a config: the caller builds the env).
        path: the model file.
    """

    def __init__(self, algo: str, model, vecnormalize, config: dict | None, path: Path, env_id: str | None = None,
                 action_mode: str | None = None, env_kwargs: dict | None = None):
        self.algo, self.model, self.vecnormalize, self.config, self.path = algo, model, vecnormalize, config, path
        cfg = config or {}
        self.env_id: str | None = cfg.get("env_id", env_id)
        self.action_mode: str | None = cfg.get("action_mode", action_mode)
        self.env_kwargs: dict = {**(cfg.get("env_kwargs") or {}), **(env_kwargs or {})}
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def normalize(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self.vecnormalize is None:
            return obs
        return self.vecnormalize.normalize_obs(obs)

    def predict(self, obs) -> np.ndarray:
        """Deterministic action for one observation (or a batch, first axis)."""
        action, _ = self.model.predict(self.normalize(obs), deterministic=True)
        return action

    __call__ = predict

    def make_env(self, **env_kwargs):
        """``gym.make`` of the agent's env id and action mode, with its env kwargs updated
        by ``env_kwargs`` (no Monitor); checks that the spaces match the model's."""
        if self.env_id is None or self.action_mode is None:
            raise BalanceEnvValueError(f"{self.path}: the env id and action mode are unknown (no config.yml "
                                       f"next to the model); pass env_id= and action_mode= to load_agent")
        env = gym.make(self.env_id, action_mode=self.action_mode, **{**self.env_kwargs, **env_kwargs})
        for what in ("observation_space", "action_space"):
            got, want = getattr(env, what).shape, getattr(self, what).shape
            if got != want:
                env.close()
                raise BalanceEnvValueError(f"{self.path}: the model's {what} has shape {want}, but "
                                           f"{self.env_id} with action_mode {self.action_mode!r} and env kwargs "
                                           f"{self.env_kwargs} gives {got}")
        return env

    def __repr__(self):
        norm = "normalised obs" if self.vecnormalize is not None else "raw obs"
        return f"Agent({self.algo}:{self.path}, {self.env_id} {self.action_mode}, {norm})"


def agent_model_path(path_s: str) -> Path:
    """The model file that the ``PATH`` part of an ``ALGO:PATH`` spec names: a bundled
    agent's ``model.zip`` for a bare bundled name, a run folder's ``model.zip`` (or
    ``final_model.zip``), the path with ``.zip`` added where that exists, else the path
    itself (which may not exist: :func:`load_agent` then says so)."""
    path = Path(path_s).expanduser()
    if not path.exists() and "/" not in path_s and "\\" not in path_s and path.suffix != ".zip":
        bundled = bundled_agents()
        if path_s in bundled:
            return bundled[path_s]
    if path.is_dir():
        for name in ("model.zip", "final_model.zip"):
            if (path / name).is_file():
                return path / name
    if not path.is_file() and path.suffix != ".zip" and Path(f"{path}.zip").is_file():
        path = Path(f"{path}.zip")
    return path


def _resolve_path(spec: str, path_s: str) -> Path:
    path = agent_model_path(path_s)
    if not path.is_file():
        names = ", ".join(bundled_agents()) or "none"
        raise BalanceEnvFileError(f"model file not found: {path} (agent spec {spec!r}; bundled agents: {names})")
    return path


def _modes_with(n_actions: int) -> list[str]:
    """The action modes whose action has ``n_actions`` numbers (on the default robot, HOAP-1)."""
    n_joints = get_robot(DEFAULT_ROBOT).n_joints
    return [m for m in action_mode_names() if make_action_mode(m, n_joints).size() == n_actions]


def _no_mode_error(path: Path) -> BalanceEnvValueError:
    hint = ""
    try:
        shape = file_space_shapes(read_model_zip(path))["action_space"]
        modes = _modes_with(int(np.prod(shape)))
        hint = (f"; its {int(np.prod(shape))} actions fit {', '.join(modes) or 'no action mode of HOAP-1'}"
                f"{' (the action space does not tell them apart)' if len(modes) > 1 else ''}")
    except Exception:  # the message only; a broken file is reported by the load itself
        pass
    return BalanceEnvValueError(f"{path}: no {CONFIG_NAME} in {path.resolve().parent} or its parent and no "
                                f"rl-zoo3 args.yml beside it; pass the model's action_mode (one of "
                                f"{', '.join(action_mode_names())}; balance-evaluate: --agent-action-mode) and its "
                                f"env_kwargs (--agent-env-kwargs){hint}")


def _env_spaces(env_id: str | None, action_mode: str, env_kwargs: dict | None):
    """(observation space, action space) of the env the project builds for the agent:
    ``gym.make(env_id, ...)``, or ``BalanceEnv(...)`` when the env id is unknown (as the
    benchmark runs such a model)."""
    kwargs = dict(env_kwargs or {})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the -v0/-v1 ids of the bundled agents are out of date, on purpose
        try:
            env = gym.make(env_id, action_mode=action_mode, **kwargs) if env_id is not None else \
                BalanceEnv(action_mode=action_mode, **kwargs)
        except gym.error.Error as exc:
            raise BalanceEnvValueError(f"cannot make the agent's env {env_id!r}: {exc}") from exc
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def load_agent(spec: str, action_mode: str | None = None, env_kwargs: dict | None = None,
               env_id: str | None = None, device: str = "cpu", trust: bool = False) -> Agent:
    """Load ``"ppo:PATH"`` / ``"sac:PATH"`` (a model zip, ``.zip`` may be left out, or a
    run folder) or ``"ppo:NAME"`` (a bundled agent, see :func:`bundled_agents`).

    ``action_mode``, ``env_kwargs`` and ``env_id`` describe a model saved without this
    project's ``config.yml`` (e.g. trained by rl-zoo3 or by hand); with a config they must
    agree with it (``env_kwargs`` are merged over the config's).  Without a config or
    rl-zoo3 arguments the action mode must be given: the action space cannot tell
    ``weights``, ``joint_residual``, ``joint_offset`` and ``posture_offset`` apart (20
    numbers each), nor any mode's scales.

    By default nothing from the files is unpickled (:mod:`balance_env.agents.safeload`):
    the policy is rebuilt for the spaces of the env the project builds for the agent
    (``gym.make(env_id, action_mode=..., **env_kwargs)``) with the weights of
    ``policy.pth`` (``weights_only``), and the statistics come from ``vecnormalize.npz``
    (or a ``vecnormalize.pkl`` through a restricted unpickler).  ``trust=True`` (or
    ``BALANCE_ENV_TRUST_AGENT=1``) uses SB3's ``load`` and ``pickle.load`` instead, which
    run code from the files: it warns so.

    Raises:
        BalanceEnvValueError: unknown algorithm prefix (lists ppo, sac) or action mode; a
            file that is not a valid SB3 model or VecNormalize statistics file (names the
            path); a model saved by the other algorithm; a model with neither a config
            nor an action mode; (untrusted) a policy the safe loader does not rebuild
            (another policy class, an unknown activation), weights that do not fit the
            rebuilt policy, a pickle that refers to anything but statistics.
        BalanceEnvFileError: the model (or the VecNormalize stats the run says it saved)
            does not exist; names the path(s).
    """
    if not isinstance(spec, str):
        raise BalanceEnvTypeError(f"agent spec must be a string like 'ppo:path/to/model.zip', got "
                                  f"{type(spec).__name__}")
    algo, sep, path_s = spec.partition(":")
    algo = algo.strip().lower()
    if not sep or algo not in ALGO_NAMES:
        raise BalanceEnvValueError(f"agent spec {spec!r}: unknown algorithm prefix {algo!r}; expected 'ALGO:PATH' "
                                   f"or 'ALGO:NAME' with ALGO one of: {', '.join(ALGO_NAMES)}")
    if not path_s:
        raise BalanceEnvValueError(f"agent spec {spec!r} has no model path after '{algo}:'")
    if action_mode is not None and action_mode not in action_mode_names():
        raise BalanceEnvValueError(f"unknown action_mode {action_mode!r}; allowed: {', '.join(action_mode_names())}")
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise BalanceEnvTypeError(f"env_kwargs must be a dict, got {type(env_kwargs).__name__}")
    trust = trusted(trust)
    path = _resolve_path(spec, path_s)
    cfg_path = find_run_config(path)
    config = None
    wants_norm = None
    if cfg_path is not None:
        with open(cfg_path) as f:
            config = yaml.safe_load(f)
        saved_algo = (config or {}).get("algo")
        if saved_algo is not None and saved_algo != algo:
            raise BalanceEnvValueError(f"{path} was trained with {saved_algo} (see {cfg_path}), but the spec says "
                                       f"{algo}:")
        for name, given in (("action_mode", action_mode), ("env_id", env_id)):
            if given is not None and config.get(name) not in (None, given):
                raise BalanceEnvValueError(f"{name}={given!r} conflicts with {cfg_path} ({name}: {config[name]!r})")
        wants_norm = normalize_kwargs(config.get("hyperparams", {})) is not None
    else:
        zoo = zoo_params_dir(path)
        if zoo is not None:
            args = read_zoo_args(zoo)
            zoo_hp = read_zoo_args(zoo, "config.yml") if (zoo / "config.yml").is_file() else {}
            zoo_kwargs = dict(args.get("env_kwargs") or zoo_hp.get("env_kwargs") or {})
            zoo_mode = zoo_kwargs.pop("action_mode", DEFAULT_ACTION_MODE)
            if action_mode is not None and action_mode != zoo_mode:
                raise BalanceEnvValueError(f"action_mode={action_mode!r} conflicts with the rl-zoo3 run "
                                           f"{zoo / 'args.yml'} (action mode {zoo_mode!r})")
            action_mode = zoo_mode
            env_id = env_id or args.get("env")
            env_kwargs = {**zoo_kwargs, **(env_kwargs or {})}
    limit_threads(1)
    check_saved_algo(path, _check_zip(path, algo), algo, spec)  # a sac: name for a PPO model: said here, plainly
    if trust:
        warn_trusted(path)
        if config is None and action_mode is None:
            raise _no_mode_error(path)
        cls = get_algo_class(algo)
        custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = cls.load(path, device=device, custom_objects=custom)
        except Exception as exc:
            raise BalanceEnvValueError(f"{path} is not a valid SB3 {algo.upper()} model "
                                       f"({type(exc).__name__}: {exc})") from exc
    else:
        if config is None and action_mode is None:
            raise _no_mode_error(path)
        cfg = config or {}
        the_env_id = cfg.get("env_id", env_id)
        the_mode = cfg.get("action_mode", action_mode)
        the_kwargs = {**(cfg.get("env_kwargs") or {}), **(env_kwargs or {})}
        spaces = _env_spaces(the_env_id, the_mode, the_kwargs)
        config_pk = (cfg.get("hyperparams") or {}).get("policy_kwargs")
        model = load_model_safe(path, algo, spaces, device=device, config_kwargs=config_pk)
    vn_path, tried = find_vecnormalize(path)
    vn = None
    if vn_path is not None:
        vn = _load_vecnormalize(vn_path, trust)
        if vn.shape != tuple(model.observation_space.shape):
            raise BalanceEnvValueError(f"{vn_path}: statistics for observations of shape "
                                       f"{vn.shape}, the model takes {model.observation_space.shape}")
    elif wants_norm:
        raise BalanceEnvFileError(f"{path}: the run normalised observations but no VecNormalize statistics were "
                                  f"found; tried {', '.join(str(c) for c in tried)}")
    elif wants_norm is None:
        warnings.warn(f"{path}: no VecNormalize statistics found (tried {', '.join(str(c) for c in tried)}); "
                      f"using raw observations", stacklevel=2)
    return Agent(algo, model, vn, config, path, env_id=env_id, action_mode=action_mode, env_kwargs=env_kwargs)


def _check_zip(path: Path, algo: str) -> dict:
    """A readable SB3 zip (its data JSON and its members), before anything is built; its
    data (JSON, nothing unpickled)."""
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            if "data" not in names or "policy.pth" not in names:
                raise ValueError(f"it lacks 'data'/'policy.pth' (has {names[:6]})")
            bad = z.testzip()
            if bad is not None:
                raise ValueError(f"corrupt member {bad!r}")
            data = json.loads(z.read("data"))
            if not isinstance(data, dict):
                raise ValueError("its 'data' entry is not a JSON object")
            return data
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, UnicodeDecodeError) as exc:
        raise BalanceEnvValueError(f"{path} is not a valid SB3 {algo.upper()} model "
                                   f"({type(exc).__name__}: {exc})") from exc


def evaluate_agent(agent: Agent, episodes: int = 2, seed: int = EVAL_SEED_BASE, **env_kwargs) -> list[dict]:
    """Run ``episodes`` episodes of ``agent`` on its env (seeded ``seed`` for the first
    episode, continuing the env's generator after); per episode: return, length, fallen,
    is_success."""
    env = agent.make_env(**env_kwargs)
    out = []
    try:
        obs, _ = env.reset(seed=int(seed))
        for _ in range(episodes):
            ret, n, done, info = 0.0, 0, False, {}
            while not done:
                obs, r, term, trunc, info = env.step(agent.predict(obs))
                ret += r
                n += 1
                done = term or trunc
            out.append({"return": float(ret), "length": n, "fallen": bool(info.get("fallen", False)),
                        "is_success": info.get("is_success")})
            obs, _ = env.reset()
    finally:
        env.close()
    return out
