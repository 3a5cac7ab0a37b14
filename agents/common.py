"""Shared pieces of the RL agents: seeds, hyperparameters, env and model construction,
atomic saving, and :func:`load_agent` for evaluators.

See the package docstring (:mod:`agents`) for the run-folder layout, the seed ranges
and the zero-initialised start.
"""

from __future__ import annotations

import copy
import ctypes
import dataclasses
import os
import pickle
import re
import signal
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = [
    "ALGO_NAMES", "TRAIN_SEED_BASE", "EVAL_SEED_BASE", "SEED_STRIDE", "MAX_SEED", "HYPERPARAMS_DIR",
    "train_env_seed", "eval_env_seed", "limit_threads", "load_hyperparams", "hyperparams_key",
    "apply_overrides", "parse_key_values", "algo_kwargs", "make_env", "EnvFactory", "make_vec_env",
    "build_model", "zero_init_policy", "get_algo_class", "Agent", "load_agent", "evaluate_agent",
    "find_companion", "find_run_config", "atomic_write_text", "save_model_atomic",
    "save_vecnormalize_atomic", "save_replay_buffer_atomic", "dump_yaml", "to_plain",
]

ALGO_NAMES = ("ppo", "sac")

# ---------------------------------------------------------------------------------- seeds
#: Training env ``rank`` of a run with ``--seed s`` is seeded ``TRAIN_SEED_BASE + s*1000 + rank``.
TRAIN_SEED_BASE = 1_000_000
#: Evaluation episodes during training start from ``EVAL_SEED_BASE + s*1000``.
EVAL_SEED_BASE = 10_000_000
SEED_STRIDE = 1000
#: Largest ``--seed``: keeps every training seed below ``EVAL_SEED_BASE``.
MAX_SEED = (EVAL_SEED_BASE - TRAIN_SEED_BASE) // SEED_STRIDE - 1


def _check_seed(seed: int) -> int:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return int(seed)


def train_env_seed(seed: int, rank: int) -> int:
    """Seed of training env ``rank``: in ``[1_000_000, 10_000_000)``, never an evaluation seed."""
    seed = _check_seed(seed)
    if not 0 <= rank < SEED_STRIDE:
        raise ValueError(f"env rank must be in [0, {SEED_STRIDE}), got {rank}")
    return TRAIN_SEED_BASE + seed * SEED_STRIDE + rank


def eval_env_seed(seed: int, index: int = 0) -> int:
    """Seed of the held-out evaluation env of a run: in ``[10_000_000, 19_000_000)``."""
    seed = _check_seed(seed)
    if not 0 <= index < SEED_STRIDE:
        raise ValueError(f"eval index must be in [0, {SEED_STRIDE}), got {index}")
    return EVAL_SEED_BASE + seed * SEED_STRIDE + index


# ---------------------------------------------------------------------------------- threads
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def limit_threads(n: int = 1) -> list[str]:
    """Limit BLAS (OpenBLAS, as loaded by numpy and scipy) to ``n`` threads in this
    process, and set the usual variables for child processes.

    The balancer does many tiny linear-algebra calls per 1 ms tick; with OpenBLAS's
    default thread pool on a loaded machine an env step is up to ~60x slower
    (measured: 6 vs 400 steps/s).  Environment variables already set are kept.
    Returns the libraries that were limited.
    """
    for v in _THREAD_VARS:
        os.environ.setdefault(v, str(n))
    done = []
    try:
        with open("/proc/self/maps") as f:
            libs = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and ".so" in line})
    except OSError:
        libs = []
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                    "openblas_set_num_threads64_", "openblas_set_num_threads"):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(int(n))
                done.append(path)
                break
    return done


# ---------------------------------------------------------------------------------- hyperparameters
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Entry keys that are not constructor arguments of the algorithm.
RUN_KEYS = ("n_timesteps", "n_envs", "normalize", "zero_init", "env_kwargs", "warmup", "save_replay_buffer")
_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")


def hyperparams_key(env_id: str, action_mode: str) -> str:
    return f"{env_id}-{action_mode}"


def load_hyperparams(algo: str, env_id: str, action_mode: str, path: str | Path | None = None) -> dict:
    """The YAML entry ``<env_id>-<action_mode>`` of ``agents/hyperparams/<algo>.yml``
    (a deep copy), with the defaults filled in."""
    algo = _check_algo(algo)
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path) as f:
        table = yaml.safe_load(f) or {}
    key = hyperparams_key(env_id, action_mode)
    if key not in table:
        known = sorted(k for k in table if not str(k).startswith("_"))
        raise KeyError(f"no {algo} hyperparameters for {key!r} in {path}; known entries: {', '.join(known)}")
    hp = copy.deepcopy(table[key])
    hp.setdefault("policy", "MlpPolicy")
    hp.setdefault("n_envs", 1)
    hp.setdefault("normalize", {"norm_obs": True, "norm_reward": False})
    hp.setdefault("zero_init", action_mode != "joint_residual")
    hp.setdefault("env_kwargs", {})
    hp.setdefault("policy_kwargs", {})
    if algo == "sac":
        hp.setdefault("warmup", "policy" if hp["zero_init"] else "random")
        hp.setdefault("save_replay_buffer", False)
    if "n_timesteps" not in hp:
        raise KeyError(f"{path}: entry {key!r} has no n_timesteps")
    return hp


def parse_key_values(items: list[str] | None) -> dict:
    """``["n_steps=128", "policy_kwargs={net_arch: [64, 64]}"]`` → dict (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"hyperparameter override {item!r} must look like KEY=VALUE")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f"hyperparameter override {item!r}: value is not valid YAML ({exc})") from exc
    return out


_MERGED = ("policy_kwargs", "env_kwargs")


def apply_overrides(hp: dict, overrides: dict) -> dict:
    """A copy of ``hp`` with ``overrides``; ``policy_kwargs`` / ``env_kwargs`` dicts are
    merged key by key, ``normalize`` accepts a bool or a dict; other keys replace."""
    hp = copy.deepcopy(hp)
    for k, v in overrides.items():
        if k in _MERGED and isinstance(v, dict) and isinstance(hp.get(k), dict):
            hp[k] = {**hp[k], **copy.deepcopy(v)}
        else:
            hp[k] = copy.deepcopy(v)
    return hp


def normalize_kwargs(hp: dict) -> dict | None:
    """VecNormalize options of an entry (``None``: no normalisation)."""
    norm = hp.get("normalize", False)
    if norm is False or norm is None:
        return None
    if norm is True:
        return {"norm_obs": True, "norm_reward": False}
    if isinstance(norm, dict):
        allowed = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}
        bad = set(norm) - allowed
        if bad:
            raise ValueError(f"unknown normalize option(s) {sorted(bad)}; allowed: {sorted(allowed)}")
        return {"norm_obs": True, "norm_reward": False, **norm}
    raise ValueError(f"normalize must be true, false or a dict of VecNormalize options, got {norm!r}")


def _schedule(value):
    if isinstance(value, str):
        if value.startswith("lin_"):
            from stable_baselines3.common.utils import LinearSchedule

            return LinearSchedule(float(value[4:]), 0.0, 1.0)
        return float(value)
    return value


def algo_kwargs(algo: str, hp: dict) -> dict:
    """Constructor keyword arguments of the algorithm from an entry (names → objects)."""
    import torch.nn as nn

    kw = {k: v for k, v in hp.items() if k not in RUN_KEYS and k != "policy"}
    pk = dict(kw.pop("policy_kwargs", None) or {})
    act = pk.get("activation_fn")
    if isinstance(act, str):
        table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU,
                 "silu": nn.SiLU}
        if act not in table:
            raise ValueError(f"unknown activation_fn {act!r}; allowed: {', '.join(_ACTIVATIONS)}")
        pk["activation_fn"] = table[act]
    kw["policy_kwargs"] = pk
    for k in ("learning_rate", "clip_range", "clip_range_vf"):
        if k in kw and kw[k] is not None:
            kw[k] = _schedule(kw[k])
    if algo == "sac" and isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])
    return kw


# ---------------------------------------------------------------------------------- envs
def make_env(env_id: str, action_mode: str, env_kwargs: dict | None = None, monitor_file: str | None = None):
    """``gym.make(env_id, action_mode=..., **env_kwargs)`` wrapped in a Monitor."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import balance_env  # noqa: F401  (registers the ids)

    kwargs = dict(env_kwargs or {})
    if "action_mode" in kwargs:
        raise ValueError("pass the action mode as action_mode, not inside env_kwargs")
    env = gym.make(env_id, action_mode=action_mode, **kwargs)
    return Monitor(env, filename=monitor_file)


@dataclasses.dataclass
class EnvFactory:
    """Picklable env constructor for (Subproc|Dummy)VecEnv."""

    env_id: str
    action_mode: str
    env_kwargs: dict
    monitor_file: str | None = None
    worker: bool = False  # in a SubprocVecEnv worker: one BLAS thread, Ctrl-C left to the parent

    def __call__(self):
        if self.worker:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            limit_threads(1)
        return make_env(self.env_id, self.action_mode, self.env_kwargs, self.monitor_file)


def make_vec_env(env_id: str, action_mode: str, env_kwargs: dict | None, n_envs: int,
                 monitor_dir: str | Path | None = None, prefix: str = "train", subproc: bool | None = None):
    """``n_envs`` Monitor-wrapped envs: a SubprocVecEnv when ``n_envs > 1`` (or
    ``subproc``), else a DummyVecEnv.  Not seeded: call ``venv.seed(first)`` (env i
    gets ``first + i``)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive integer, got {n_envs!r}")
    subproc = n_envs > 1 if subproc is None else subproc
    fns = []
    for i in range(n_envs):
        mon = str(Path(monitor_dir) / f"{prefix}_{i}") if monitor_dir is not None else None
        fns.append(EnvFactory(env_id, action_mode, dict(env_kwargs or {}), mon, worker=subproc))
    return SubprocVecEnv(fns) if subproc else DummyVecEnv(fns)


# ---------------------------------------------------------------------------------- models
def _sac_class():
    from stable_baselines3 import SAC

    class BalanceSAC(SAC):
        """SAC whose warm-up (the first ``learning_starts`` steps) can be collected with
        the policy instead of uniform random actions (``random_warmup = False``), so a
        zero-initialised actor explores near the pure method from the first step.
        Saved models are plain SAC zips (``SAC.load`` reads them)."""

        random_warmup: bool = True

        def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
            if not getattr(self, "random_warmup", True):
                learning_starts = 0
            return super()._sample_action(learning_starts, action_noise, n_envs)

    BalanceSAC.__name__ = BalanceSAC.__qualname__ = "BalanceSAC"
    return BalanceSAC


_ALGO_CACHE: dict[str, type] = {}


def get_algo_class(algo: str):
    """``"ppo"`` → ``stable_baselines3.PPO``; ``"sac"`` → :class:`BalanceSAC` (a SAC)."""
    algo = _check_algo(algo)
    if algo not in _ALGO_CACHE:
        if algo == "ppo":
            from stable_baselines3 import PPO

            _ALGO_CACHE[algo] = PPO
        else:
            _ALGO_CACHE[algo] = _sac_class()
    return _ALGO_CACHE[algo]


def _check_algo(algo: str) -> str:
    if algo not in ALGO_NAMES:
        raise ValueError(f"unknown algorithm {algo!r}; expected one of: {', '.join(ALGO_NAMES)}")
    return algo


def zero_init_policy(model, log_std_init: float | None = None) -> None:
    """Make the deterministic action exactly zero (the pure method): zero the weights and
    bias of the mean-action layer (PPO ``policy.action_net``, SAC ``actor.mu``).
    Exploration: PPO's ``log_std`` parameter is set to ``log_std_init``; SAC's
    ``actor.log_std`` layer gets zero weights and bias ``log_std_init``."""
    import torch
    from stable_baselines3 import PPO, SAC

    with torch.no_grad():
        if isinstance(model, PPO):
            layer = model.policy.action_net
            layer.weight.zero_()
            layer.bias.zero_()
            if log_std_init is not None:
                model.policy.log_std.fill_(float(log_std_init))
        elif isinstance(model, SAC):
            actor = model.actor
            if actor.use_sde:
                raise ValueError("zero_init with gSDE is not supported")
            actor.mu.weight.zero_()
            actor.mu.bias.zero_()
            if log_std_init is not None:
                actor.log_std.weight.zero_()
                actor.log_std.bias.fill_(float(log_std_init))
        else:
            raise TypeError(f"zero_init_policy supports PPO and SAC, got {type(model).__name__}")


def build_model(algo: str, env, hp: dict, seed: int | None = None, device: str = "cpu", verbose: int = 0):
    """A fresh model for ``env`` from a hyperparameter entry; zero-initialised when
    ``hp["zero_init"]`` (see :func:`zero_init_policy`)."""
    cls = get_algo_class(algo)
    kw = algo_kwargs(algo, hp)
    model = cls(hp.get("policy", "MlpPolicy"), env, seed=seed, device=device, verbose=verbose, **kw)
    if hp.get("zero_init", False):
        zero_init_policy(model, kw["policy_kwargs"].get("log_std_init"))
    if algo == "sac":
        warmup = hp.get("warmup", "random")
        if warmup not in ("policy", "random"):
            raise ValueError(f"warmup must be 'policy' or 'random', got {warmup!r}")
        model.random_warmup = warmup == "random"
    return model


# ---------------------------------------------------------------------------------- saving
def to_plain(obj):
    """Numpy scalars/arrays, tuples and Paths → plain YAML-able Python."""
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (str, Path)):
        return str(obj)  # also str subclasses such as torch's TorchVersion
    if obj is None or isinstance(obj, (bool, int, float)):
        return obj
    return repr(obj)


def dump_yaml(data) -> str:
    return yaml.safe_dump(to_plain(data), sort_keys=False, default_flow_style=None, width=110)


def _atomic(path: str | Path, write: Callable[[str], None]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temp file in the same folder + os.replace)."""
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    return _atomic(path, write)


def save_model_atomic(model, path: str | Path) -> Path:
    return _atomic(path, model.save)


def save_vecnormalize_atomic(vecnormalize, path: str | Path) -> Path:
    return _atomic(path, vecnormalize.save)


def save_replay_buffer_atomic(model, path: str | Path) -> Path:
    return _atomic(path, model.save_replay_buffer)


_CKPT_RE = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps$")


def find_companion(model_path: str | Path, kind: str = "vecnormalize") -> tuple[Path | None, list[Path]]:
    """The ``kind`` file (``vecnormalize`` or ``replay_buffer``) saved next to a model:
    ``<model>_<kind>.pkl``, SB3's checkpoint name ``<prefix>_<kind>_<N>_steps.pkl`` for
    ``<prefix>_<N>_steps.zip``, or ``<kind>.pkl`` in the same folder.  Returns
    (the first that exists or None, the candidates tried)."""
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    cands = [p.parent / f"{stem}_{kind}.pkl"]
    m = _CKPT_RE.match(stem)
    if m:
        cands.append(p.parent / f"{m['prefix']}_{kind}_{m['steps']}_steps.pkl")
    cands.append(p.parent / f"{kind}.pkl")
    for c in cands:
        if c.is_file():
            return c, cands
    return None, cands


def find_run_config(model_path: str | Path) -> Path | None:
    """``config.yml`` of the run a model belongs to: in the model's folder or the one above
    (checkpoints live in ``RUN/checkpoints/``)."""
    d = Path(model_path).resolve().parent
    for folder in (d, d.parent):
        if (folder / "config.yml").is_file():
            return folder / "config.yml"
    return None


def _load_vecnormalize(path: Path):
    from stable_baselines3.common.vec_env import VecNormalize

    try:
        with open(path, "rb") as f:
            vn = pickle.load(f)
    except Exception as exc:
        raise ValueError(f"{path} is not a valid VecNormalize statistics file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(vn, VecNormalize):
        raise ValueError(f"{path} is not a VecNormalize statistics file (it holds a {type(vn).__name__})")
    vn.training = False
    vn.norm_reward = False
    return vn


# ---------------------------------------------------------------------------------- loading for evaluation
class Agent:
    """A trained policy for evaluation: ``predict(obs) -> action`` (deterministic), with
    the run's observation normalisation applied (``training=False``, stats frozen).

    Attributes:
        algo: ``"ppo"`` or ``"sac"``.
        model: the SB3 model.
        vecnormalize: the VecNormalize statistics (None if the run did not normalise).
        config: the run's ``config.yml`` (None if not found).
        env_id, action_mode, env_kwargs: what to build the matching env from.
        path: the model file.
    """

    def __init__(self, algo: str, model, vecnormalize, config: dict | None, path: Path):
        self.algo, self.model, self.vecnormalize, self.config, self.path = algo, model, vecnormalize, config, path
        cfg = config or {}
        self.env_id: str | None = cfg.get("env_id")
        self.action_mode: str | None = cfg.get("action_mode")
        self.env_kwargs: dict = dict(cfg.get("env_kwargs") or {})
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
        """``gym.make`` of the run's env id and action mode, with the run's env kwargs
        updated by ``env_kwargs`` (no Monitor)."""
        import gymnasium as gym

        import balance_env  # noqa: F401

        if self.env_id is None or self.action_mode is None:
            raise ValueError(f"{self.path}: no config.yml found next to the model; build the env yourself")
        return gym.make(self.env_id, action_mode=self.action_mode, **{**self.env_kwargs, **env_kwargs})

    def __repr__(self):
        norm = "normalised obs" if self.vecnormalize is not None else "raw obs"
        return f"Agent({self.algo}:{self.path}, {self.env_id} {self.action_mode}, {norm})"


def load_agent(spec: str, device: str = "cpu") -> Agent:
    """Load ``"ppo:path/to/model.zip"`` or ``"sac:path/to/model.zip"``.

    The VecNormalize statistics are looked up next to the model (see
    :func:`find_companion`); the run's ``config.yml`` (same folder or the one above)
    gives the env id, action mode and env kwargs.

    Raises:
        ValueError: unknown algorithm prefix (lists ppo, sac); a file that is not a
            valid SB3 model or VecNormalize pickle (names the path); a model saved by
            the other algorithm.
        FileNotFoundError: the model (or the VecNormalize stats the run says it saved)
            does not exist; names the path(s).
    """
    if not isinstance(spec, str):
        raise TypeError(f"agent spec must be a string like 'ppo:path/to/model.zip', got {type(spec).__name__}")
    algo, sep, path_s = spec.partition(":")
    algo = algo.strip().lower()
    if not sep or algo not in ALGO_NAMES:
        raise ValueError(f"agent spec {spec!r}: unknown algorithm prefix {algo!r}; expected 'ALGO:PATH' with "
                         f"ALGO one of: {', '.join(ALGO_NAMES)}")
    if not path_s:
        raise ValueError(f"agent spec {spec!r} has no model path after '{algo}:'")
    path = Path(path_s).expanduser()
    if not path.is_file() and path.suffix != ".zip" and Path(f"{path}.zip").is_file():
        path = Path(f"{path}.zip")
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    cfg_path = find_run_config(path)
    config = None
    if cfg_path is not None:
        with open(cfg_path) as f:
            config = yaml.safe_load(f)
        saved_algo = (config or {}).get("algo")
        if saved_algo is not None and saved_algo != algo:
            raise ValueError(f"{path} was trained with {saved_algo} (see {cfg_path}), but the spec says {algo}:")
    limit_threads(1)
    cls = get_algo_class(algo)
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = cls.load(path, device=device, custom_objects=custom)
    except Exception as exc:
        raise ValueError(f"{path} is not a valid SB3 {algo.upper()} model ({type(exc).__name__}: {exc})") from exc
    vn_path, tried = find_companion(path, "vecnormalize")
    vn = None
    wants_norm = normalize_kwargs((config or {}).get("hyperparams", {})) is not None if config else None
    if vn_path is not None:
        vn = _load_vecnormalize(vn_path)
        if vn.observation_space.shape != model.observation_space.shape:
            raise ValueError(f"{vn_path}: statistics for observations of shape {vn.observation_space.shape}, "
                             f"the model takes {model.observation_space.shape}")
    elif wants_norm:
        raise FileNotFoundError(f"{path}: the run normalised observations but no VecNormalize statistics were "
                                f"found; tried {', '.join(str(c) for c in tried)}")
    elif wants_norm is None:
        warnings.warn(f"{path}: no config.yml and no VecNormalize statistics found; using raw observations",
                      stacklevel=2)
    return Agent(algo, model, vn, config, path)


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


def __getattr__(name: str):
    # BalanceSAC is built on first use so that importing this module stays light.
    if name == "BalanceSAC":
        return get_algo_class("sac")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
