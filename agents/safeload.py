"""Loading an agent without running code from its files.

An SB3 model zip holds a JSON ``data`` entry whose non-JSON values (the policy class, the
spaces, the schedules, ...) are cloudpickled into ``":serialized:"`` fields, and
``PPO.load`` unpickles every one of them: a crafted file runs code when it is loaded.
A ``vecnormalize.pkl`` is a plain pickle.  By default the agents of this project are
loaded without unpickling either:

* :func:`read_model_zip` reads ``data`` as JSON and never decodes a ``":serialized:"``
  field (what is kept of such a field is the readable first-level items SB3 writes
  beside it), and reads ``policy.pth`` with ``torch.load(..., weights_only=True)``
  (tensors only);
* :func:`build_policy` rebuilds the policy from the algorithm (PPO: ``ActorCriticPolicy``,
  SB3's ``MlpPolicy``; SAC: ``SACPolicy``), the spaces the caller gives (those of the
  env the project builds for the agent), the ``policy_kwargs`` from the readable parts of
  ``data`` (or the run's ``config.yml``), activation functions by name from a fixed
  table, and constant schedules (scoring needs none); the file's state dict must match
  the rebuilt policy key for key and shape for shape (:func:`check_state_dict`), else a
  :class:`~balance_env.errors.BalanceEnvValueError` says what differs;
* normalisation statistics (:class:`ObsNormalization`) come from ``vecnormalize.npz``
  (arrays, ``numpy.load(allow_pickle=False)``), which training writes beside every
  ``vecnormalize.pkl``.  A ``.pkl`` alone (an older run, rl-zoo3's) is read with a
  restricted unpickler (:func:`read_vecnormalize_pkl`): numpy arrays, dtypes and scalars
  are the only callables it reaches; every other name (VecNormalize, RunningMeanStd, the
  gymnasium spaces, numpy's generator) is replaced by an inert record of its state, and
  any other global (``os.system``, ``pathlib.Path.write_text``) is refused.

``trust=True`` (or ``BALANCE_ENV_TRUST_AGENT=1``: :func:`trusted`) lets the loader use
SB3's own ``load`` and ``pickle.load`` instead, with a warning that this runs code from
the file.

Nothing here imports torch or SB3 at import time.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pickle
import re
import warnings
import zipfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from balance_env.errors import BalanceEnvFileError, BalanceEnvValueError
from balance_env.fileio import atomic_file

from .models import get_algo_class

__all__ = ["TRUST_ENV", "trusted", "warn_trusted", "ModelFile", "read_model_zip", "file_space_shapes",
           "file_box", "policy_kwargs_of", "build_policy", "check_state_dict", "SafeModel", "load_model_safe",
           "ObsNormalization", "read_vecnormalize_npz", "read_vecnormalize_pkl", "read_obs_normalization",
           "write_vecnormalize_npz", "convert_vecnormalize", "NPZ_FORMAT", "saved_algo", "check_saved_algo"]

#: The environment variable that, set to ``1``, makes every load trusted (SB3's full loader).
TRUST_ENV = "BALANCE_ENV_TRUST_AGENT"
#: The ``format`` entry of a ``vecnormalize.npz``.
NPZ_FORMAT = "balance_env.vecnormalize/1"


def trusted(trust: bool = False) -> bool:
    """``trust``, or ``BALANCE_ENV_TRUST_AGENT=1`` in the environment."""
    return bool(trust) or os.environ.get(TRUST_ENV, "").strip() == "1"


def warn_trusted(path: Path | str, what: str = "SB3's full loader") -> None:
    warnings.warn(f"{path}: loading with {what} (trust_agent / {TRUST_ENV}=1): this unpickles the objects "
                  f"stored in the file and so runs code from it; load only files you trust", stacklevel=3)


# ---------------------------------------------------------------------- the model zip
@dataclasses.dataclass
class ModelFile:
    """What :func:`read_model_zip` read: ``data`` (the JSON, each ``":serialized:"``
    field reduced to its readable items, ``":type:"`` kept), the policy's state dict
    (tensors), and the SB3 version that wrote it (``None`` if not recorded)."""

    path: Path
    data: dict
    policy_state: OrderedDict
    sb3_version: str | None


def _readable(value):
    """A ``data`` entry without its pickle: a serialized entry becomes the dict of the
    readable items SB3 wrote beside the pickle (``":type:"`` included)."""
    if isinstance(value, dict) and ":serialized:" in value:
        return {k: v for k, v in value.items() if k != ":serialized:"}
    return value


def read_model_zip(path: str | Path, device: str = "cpu") -> ModelFile:
    """Read an SB3 model zip without unpickling anything (see the module docstring)."""
    import torch

    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            if "data" not in names or "policy.pth" not in names:
                raise BalanceEnvValueError(f"{path} is not an SB3 model: it lacks 'data'/'policy.pth' "
                                           f"(has {names[:6]})")
            raw = json.loads(z.read("data"))
            pth = z.read("policy.pth")
            version = z.read("_stable_baselines3_version").decode().strip() \
                if "_stable_baselines3_version" in names else None
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, BalanceEnvValueError):
            raise
        raise BalanceEnvValueError(f"{path} is not a readable SB3 model zip ({type(exc).__name__}: {exc})") from exc
    if not isinstance(raw, dict):
        raise BalanceEnvValueError(f"{path}: its 'data' entry is not a JSON object")
    data = {k: _readable(v) for k, v in raw.items()}
    if not zipfile.is_zipfile(io.BytesIO(pth)) and not pth.startswith(b"\x80"):  # torch.save writes either
        raise BalanceEnvValueError(f"{path}: policy.pth is not a PyTorch file (neither the zip archive nor the "
                                   f"pickle torch.save writes; {len(pth)} bytes): the model file is damaged")
    try:
        state = torch.load(io.BytesIO(pth), map_location=device, weights_only=True)
    except Exception as exc:  # weights_only refuses anything but tensors and plain containers
        first = (str(exc).strip().splitlines() or [""])[0][:300]
        raise BalanceEnvValueError(f"{path}: policy.pth is not a plain state dict of tensors ({type(exc).__name__}: "
                                   f"{first}); if you trust the file, load it with trust=True "
                                   f"({TRUST_ENV}=1)") from exc
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise BalanceEnvValueError(f"{path}: policy.pth is not a state dict of tensors")
    return ModelFile(path, data, OrderedDict(state), version)


#: Fields of a model's ``data`` that only that algorithm's models have (SB3 saves every
#: constructor argument): PPO's epochs and clipping, SAC's entropy target and soft update.
_ALGO_FIELDS = {"ppo": ("n_epochs", "clip_range", "gae_lambda"), "sac": ("target_entropy", "tau", "ent_coef")}
#: The module of each algorithm's own policy class (PPO's is SB3's ActorCriticPolicy, A2C's too).
_POLICY_MODULES = {"stable_baselines3.sac.policies": "sac", "stable_baselines3.td3.policies": "td3",
                   "stable_baselines3.dqn.policies": "dqn"}


def saved_algo(data: dict) -> str | None:
    """The algorithm that saved a model, from its ``data`` JSON (read as JSON: nothing is
    unpickled): ``"sac"`` (``td3``, ``dqn``) by the module of its policy class, ``"ppo"`` /
    ``"sac"`` by fields only that algorithm saves; None when the data does not tell."""
    if not isinstance(data, dict):
        return None
    desc = data.get("policy_class")
    module = desc.get("__module__") if isinstance(desc, dict) else None
    if module in _POLICY_MODULES:
        return _POLICY_MODULES[module]
    for algo, fields in _ALGO_FIELDS.items():
        if all(f in data for f in fields):
            return algo
    return None


def check_saved_algo(path: Path | str, data: dict, algo: str, name: str | None = None) -> None:
    """Refuse a model saved by another algorithm than the ``algo:`` of its name (a ``sac:``
    name for a PPO model): a :class:`~balance_env.errors.BalanceEnvValueError` naming both."""
    saved = saved_algo(data)
    if saved is not None and saved != algo:
        spec = name if name is not None else f"{algo}:{path}"
        rest = spec.partition(":")[2] or str(path)
        raise BalanceEnvValueError(f"{path} is a {saved.upper()} model (its saved data says so), but {spec!r} "
                                   f"names it as {algo.upper()} ({algo}:); use {saved}:{rest}")


def file_space_shapes(mf: ModelFile) -> dict[str, tuple[int, ...]]:
    """The observation and action space shapes the file records (its readable ``_shape``
    items); the spaces must be ``gymnasium.spaces.Box``."""
    out = {}
    for what in ("observation_space", "action_space"):
        desc = mf.data.get(what)
        if not isinstance(desc, dict):
            raise BalanceEnvValueError(f"{mf.path}: 'data' has no readable {what}")
        typ = str(desc.get(":type:", ""))
        if "spaces.box.Box" not in typ:
            raise BalanceEnvValueError(f"{mf.path}: the model's {what} is {typ or 'unknown'}; the safe loader "
                                       f"takes Box spaces only (this project's), or load with trust=True")
        shape = desc.get("_shape")
        if not isinstance(shape, list) or not all(isinstance(n, int) and n >= 0 for n in shape):
            raise BalanceEnvValueError(f"{mf.path}: the model's {what} has no readable shape ({shape!r})")
        out[what] = tuple(shape)
    return out


def _bounds(text, shape, dtype) -> np.ndarray | None:
    if not isinstance(text, str) or "..." in text:
        return None
    try:
        values = np.array(text.replace("[", " ").replace("]", " ").split(), dtype=np.float64)
    except ValueError:
        return None
    if values.size != int(np.prod(shape)):
        return None
    return values.reshape(shape).astype(dtype)


def file_box(mf: ModelFile, what: str):
    """The Box the file describes (shape, dtype and bounds from its readable items;
    unbounded where the bounds cannot be read)."""
    shape = file_space_shapes(mf)[what]
    desc = mf.data[what]
    try:
        dtype = np.dtype(str(desc.get("dtype", "float32")))
    except TypeError:
        dtype = np.dtype(np.float32)
    low, high = _bounds(desc.get("low"), shape, dtype), _bounds(desc.get("high"), shape, dtype)
    if low is None or high is None:
        low, high = np.full(shape, -np.inf, dtype), np.full(shape, np.inf, dtype)
    return gym.spaces.Box(low, high, shape=shape, dtype=dtype)


# ---------------------------------------------------------------------- the policy
#: (module, name) of the policy class each algorithm's ``MlpPolicy`` is.
_POLICIES = {"ppo": ("stable_baselines3.common.policies", "ActorCriticPolicy"),
             "sac": ("stable_baselines3.sac.policies", "SACPolicy")}
_DROPPED = ("device", "optimizer_class", "optimizer_kwargs")  # not used to predict


def _activations() -> dict[str, type]:
    import torch.nn as nn

    classes = (nn.Tanh, nn.ReLU, nn.ELU, nn.LeakyReLU, nn.GELU, nn.SiLU, nn.Sigmoid, nn.Softplus, nn.Identity)
    table: dict[str, type] = {}
    for c in classes:
        table[f"<class '{c.__module__}.{c.__qualname__}'>"] = c
    table.update({"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU,
                  "silu": nn.SiLU})
    return table


def _check_policy_class(mf: ModelFile, algo: str) -> None:
    module, name = _POLICIES[algo]
    desc = mf.data.get("policy_class")
    if desc is None:
        return  # not recorded: the algorithm's MlpPolicy
    if not isinstance(desc, dict):
        raise BalanceEnvValueError(f"{mf.path}: unreadable policy_class entry {desc!r}")
    m = re.match(r"<function (\w+)\.__init__ at ", str(desc.get("__init__", "")))
    got = (desc.get("__module__"), m.group(1) if m else None)
    if got != (module, name):
        raise BalanceEnvValueError(f"{mf.path}: the model's policy class is {got[1] or '?'} (module {got[0]}); the "
                                   f"safe loader rebuilds {algo.upper()}'s MlpPolicy ({module}.{name}) only; "
                                   f"if you trust the file, load it with trust=True ({TRUST_ENV}=1)")


def policy_kwargs_of(mf: ModelFile, algo: str, config_kwargs: dict | None = None) -> dict:
    """The policy's constructor keyword arguments from the readable parts of ``data``
    (or, when the file has none, ``config_kwargs``: the run's ``hyperparams.policy_kwargs``):
    activation functions by name from a fixed table, the optimizer and device left out
    (prediction needs neither); a value that is a Python object the table does not
    know is refused."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    raw = mf.data.get("policy_kwargs")
    if not isinstance(raw, dict):
        raw = dict(config_kwargs or {})
    kw = {k: v for k, v in raw.items() if not k.startswith(":")}
    for k in _DROPPED:
        kw.pop(k, None)
    acts = _activations()
    if "activation_fn" in kw:
        act = kw["activation_fn"]
        if not isinstance(act, str) or act not in acts:
            raise BalanceEnvValueError(f"{mf.path}: activation_fn {act!r} is not one the safe loader rebuilds "
                                       f"({', '.join(sorted(k for k in acts if not k.startswith('<')))}); if you "
                                       f"trust the file, load it with trust=True ({TRUST_ENV}=1)")
        kw["activation_fn"] = acts[act]
    if "features_extractor_class" in kw:
        fe = kw["features_extractor_class"]
        if fe not in (f"<class '{FlattenExtractor.__module__}.{FlattenExtractor.__qualname__}'>", "FlattenExtractor"):
            raise BalanceEnvValueError(f"{mf.path}: features_extractor_class {fe!r}: the safe loader rebuilds "
                                       f"FlattenExtractor only; if you trust the file, load it with trust=True")
        kw["features_extractor_class"] = FlattenExtractor
    for k, v in kw.items():
        if isinstance(v, str) and v.startswith("<"):
            raise BalanceEnvValueError(f"{mf.path}: policy_kwargs[{k!r}] is a Python object ({v}) that the safe "
                                       f"loader does not rebuild; if you trust the file, load it with trust=True "
                                       f"({TRUST_ENV}=1)")
    arch = kw.get("net_arch")
    if arch and isinstance(arch, list) and isinstance(arch[0], dict):  # SB3 < 1.8's format, as SB3 reads it
        kw["net_arch"] = arch[0]
    return kw


def build_policy(mf: ModelFile, algo: str, observation_space, action_space, device: str = "cpu",
                 config_kwargs: dict | None = None):
    """The algorithm's MlpPolicy for the spaces, with the file's weights (checked by
    :func:`check_state_dict`), in evaluation mode."""
    _check_policy_class(mf, algo)
    cls = get_algo_class(algo)
    policy_cls = cls.policy_aliases["MlpPolicy"]
    kw = policy_kwargs_of(mf, algo, config_kwargs)
    if algo == "ppo":
        kw.setdefault("use_sde", bool(mf.data.get("use_sde", False)))  # PPO passes it beside policy_kwargs
    try:
        policy = policy_cls(observation_space, action_space, lambda _: 0.0, **kw)
    except (TypeError, ValueError, AssertionError) as exc:
        raise BalanceEnvValueError(f"{mf.path}: cannot rebuild the {algo.upper()} policy from policy_kwargs "
                                   f"{kw} ({type(exc).__name__}: {exc})") from exc
    policy = policy.to(device)
    check_state_dict(policy, mf.policy_state, mf.path)
    policy.load_state_dict(mf.policy_state, strict=True)
    policy.set_training_mode(False)
    return policy


def check_state_dict(policy, state: dict, path: Path | str) -> None:
    """The file's weights must be the rebuilt policy's, key for key and shape for shape."""
    want = policy.state_dict()
    missing = [k for k in want if k not in state]
    extra = [k for k in state if k not in want]
    shapes = [f"{k}: file {tuple(state[k].shape)}, policy {tuple(want[k].shape)}"
              for k in want if k in state and tuple(state[k].shape) != tuple(want[k].shape)]
    if missing or extra or shapes:
        parts = []
        if missing:
            parts.append(f"missing {missing[:4]}{' ...' if len(missing) > 4 else ''}")
        if extra:
            parts.append(f"unexpected {extra[:4]}{' ...' if len(extra) > 4 else ''}")
        if shapes:
            parts.append(f"other shapes ({'; '.join(shapes[:4])}{' ...' if len(shapes) > 4 else ''})")
        raise BalanceEnvValueError(f"{path}: the weights in policy.pth do not fit the policy rebuilt from the file's "
                                   f"policy_kwargs and the env's spaces: {', '.join(parts)}")


class SafeModel:
    """What evaluation needs of an SB3 model, loaded safely: ``predict`` (SB3's
    ``BaseAlgorithm.predict``: the policy's), ``policy``, the spaces, ``num_timesteps``."""

    def __init__(self, algo: str, policy, mf: ModelFile):
        self.algo, self.policy, self.path = algo, policy, mf.path
        self.observation_space, self.action_space = policy.observation_space, policy.action_space
        self.num_timesteps = int(mf.data.get("num_timesteps", 0) or 0)
        self.policy_kwargs = {k: v for k, v in (mf.data.get("policy_kwargs") or {}).items() if not k.startswith(":")}
        self.sb3_version = mf.sb3_version

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.policy.predict(observation, state, episode_start, deterministic)

    def __repr__(self):
        return f"SafeModel({self.algo}, {self.path}, {self.num_timesteps} steps)"


def load_model_safe(path: str | Path, algo: str, spaces: tuple | None = None, device: str = "cpu",
                    config_kwargs: dict | None = None) -> SafeModel:
    """Read ``path`` (:func:`read_model_zip`) and rebuild its policy (:func:`build_policy`)
    for ``spaces`` = (observation space, action space) of the env the project builds for
    it.  Where those spaces' shapes are not the file's (or ``spaces`` is None) the
    policy gets the Box spaces the file describes, so that the mismatch is reported
    where the agent meets an env (``Agent.make_env``)."""
    mf = read_model_zip(path, device)
    shapes = file_space_shapes(mf)
    if spaces is not None and (tuple(spaces[0].shape), tuple(spaces[1].shape)) == \
            (shapes["observation_space"], shapes["action_space"]):
        obs_space, act_space = spaces
    else:
        obs_space, act_space = file_box(mf, "observation_space"), file_box(mf, "action_space")
    return SafeModel(algo, build_policy(mf, algo, obs_space, act_space, device, config_kwargs), mf)


# ---------------------------------------------------------------------- normalisation statistics
@dataclasses.dataclass
class RunningStats:
    """SB3's ``RunningMeanStd`` as data: ``mean``, ``var`` (float64) and ``count``."""

    mean: Any
    var: Any
    count: float


class ObsNormalization:
    """A run's VecNormalize statistics as arrays, frozen for evaluation (``training``
    False): :meth:`normalize_obs` is ``VecNormalize.normalize_obs`` (the same operations,
    so the same bits).  Attributes as SB3's: ``obs_rms``, ``ret_rms``, ``clip_obs``,
    ``clip_reward``, ``gamma``, ``epsilon``, ``norm_obs``, ``norm_reward``."""

    training = False

    def __init__(self, obs_rms: RunningStats, ret_rms: RunningStats, clip_obs: float, clip_reward: float,
                 gamma: float, epsilon: float, norm_obs: bool, norm_reward: bool, source: Path | None = None):
        self.obs_rms, self.ret_rms = obs_rms, ret_rms
        self.clip_obs, self.clip_reward, self.gamma, self.epsilon = clip_obs, clip_reward, gamma, epsilon
        self.norm_obs, self.norm_reward = norm_obs, norm_reward
        self.source = source

    @property
    def shape(self) -> tuple[int, ...]:
        """The observation shape the statistics are for."""
        return tuple(np.shape(self.obs_rms.mean))

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return np.array(obs, copy=True)
        rms = self.obs_rms
        return np.clip((obs - rms.mean) / np.sqrt(rms.var + self.epsilon), -self.clip_obs,
                       self.clip_obs).astype(np.float32)

    @classmethod
    def from_vecnormalize(cls, vn, source: Path | None = None) -> ObsNormalization:
        """From an SB3 ``VecNormalize`` (Box observations only)."""
        rms = vn.obs_rms
        if isinstance(rms, dict):
            raise BalanceEnvValueError(f"{source or 'VecNormalize'}: statistics of a Dict observation space; this "
                                       f"project's observations are Box")
        return cls(RunningStats(np.asarray(rms.mean, np.float64).copy(), np.asarray(rms.var, np.float64).copy(),
                                float(rms.count)),
                   RunningStats(vn.ret_rms.mean, vn.ret_rms.var, float(vn.ret_rms.count)),
                   float(vn.clip_obs), float(vn.clip_reward), float(vn.gamma), float(vn.epsilon),
                   bool(vn.norm_obs), bool(vn.norm_reward), source)

    def arrays(self) -> dict[str, np.ndarray]:
        """What :func:`write_vecnormalize_npz` stores."""
        return {"format": np.array(NPZ_FORMAT), "obs_mean": np.asarray(self.obs_rms.mean, np.float64),
                "obs_var": np.asarray(self.obs_rms.var, np.float64), "obs_count": np.float64(self.obs_rms.count),
                "ret_mean": np.asarray(self.ret_rms.mean, np.float64),
                "ret_var": np.asarray(self.ret_rms.var, np.float64), "ret_count": np.float64(self.ret_rms.count),
                "clip_obs": np.float64(self.clip_obs), "clip_reward": np.float64(self.clip_reward),
                "gamma": np.float64(self.gamma), "epsilon": np.float64(self.epsilon),
                "norm_obs": np.bool_(self.norm_obs), "norm_reward": np.bool_(self.norm_reward)}

    def vecnormalize(self, venv, training: bool = True):
        """An SB3 ``VecNormalize`` around ``venv`` holding these statistics, as
        ``VecNormalize.load`` would restore it (a resumed run)."""
        from stable_baselines3.common.vec_env import VecNormalize

        vn = VecNormalize(venv, training=training, norm_obs=self.norm_obs, norm_reward=self.norm_reward,
                          clip_obs=self.clip_obs, clip_reward=self.clip_reward, gamma=self.gamma,
                          epsilon=self.epsilon)
        if vn.obs_rms.mean.shape != self.shape:
            raise BalanceEnvValueError(f"{self.source}: statistics for observations of shape {self.shape}, the env "
                                       f"has {vn.obs_rms.mean.shape}")
        vn.obs_rms.mean, vn.obs_rms.var = self.obs_rms.mean.copy(), self.obs_rms.var.copy()
        vn.obs_rms.count = float(self.obs_rms.count)
        vn.ret_rms.mean, vn.ret_rms.var = self.ret_rms.mean, self.ret_rms.var
        vn.ret_rms.count = float(self.ret_rms.count)
        return vn

    def __repr__(self):
        return f"ObsNormalization({self.shape}, norm_obs={self.norm_obs}, from {self.source})"


def _scalar(a: np.ndarray):
    return a[()] if a.ndim == 0 else a


def read_vecnormalize_npz(path: str | Path) -> ObsNormalization:
    """A ``vecnormalize.npz`` (``numpy.load(allow_pickle=False)``)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise BalanceEnvValueError(f"{path} is not a readable VecNormalize statistics file ({type(exc).__name__}: "
                                   f"{exc})") from exc
    need = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "clip_obs", "clip_reward",
            "gamma", "epsilon", "norm_obs", "norm_reward")
    missing = [k for k in need if k not in d]
    if missing or str(d.get("format", "")) != NPZ_FORMAT:
        raise BalanceEnvValueError(f"{path} is not a {NPZ_FORMAT} file (format {d.get('format')!r}; missing "
                                   f"{missing})")
    if d["obs_mean"].shape != d["obs_var"].shape:
        raise BalanceEnvValueError(f"{path}: obs_mean {d['obs_mean'].shape} and obs_var {d['obs_var'].shape} differ")
    return ObsNormalization(RunningStats(d["obs_mean"].astype(np.float64), d["obs_var"].astype(np.float64),
                                         float(d["obs_count"])),
                            RunningStats(_scalar(d["ret_mean"]), _scalar(d["ret_var"]), float(d["ret_count"])),
                            float(d["clip_obs"]), float(d["clip_reward"]), float(d["gamma"]), float(d["epsilon"]),
                            bool(d["norm_obs"]), bool(d["norm_reward"]), path)


class _Record:
    """An inert stand-in for a class the restricted unpickler does not build: it keeps
    the arguments and state it is given and runs nothing."""

    _where = "?"

    def __init__(self, *args, **kwargs):
        self._args = args

    def __setstate__(self, state):
        self._state = state

    def get(self, key, default=None):
        state = getattr(self, "_state", None)
        return state.get(key, default) if isinstance(state, dict) else default


#: Names a VecNormalize pickle refers to, recorded but never built (module, name).
_RECORDED = {
    ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
    ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
    ("gymnasium.spaces.box", "Box"), ("gymnasium.spaces.dict", "Dict"), ("gym.spaces.box", "Box"),
    ("numpy.random._pickle", "__generator_ctor"), ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._pickle", "__randomstate_ctor"), ("numpy.random._pcg64", "PCG64"),
    ("numpy.random._mt19937", "MT19937"), ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    ("numpy.random.bit_generator", "SeedSequence"),
}
#: Data constructors the restricted unpickler may call (numpy arrays, dtypes, scalars; an ordered dict).
_NUMPY = {("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "_reconstruct"),
          ("numpy._core.multiarray", "scalar"), ("numpy.core.multiarray", "scalar"),
          ("numpy", "ndarray"), ("numpy", "dtype"), ("collections", "OrderedDict")}


class _StatsUnpickler(pickle.Unpickler):
    def __init__(self, f, path):
        super().__init__(f)
        self.path = path
        self.records: dict[tuple[str, str], type] = {}

    def find_class(self, module, name):
        if (module, name) in _NUMPY:
            return super().find_class(module, name)
        if (module, name) in _RECORDED:
            if (module, name) not in self.records:
                self.records[module, name] = type(name, (_Record,), {"_where": f"{module}.{name}"})
            return self.records[module, name]
        raise BalanceEnvValueError(f"{self.path}: refused: the pickle refers to {module}.{name}, which is not part "
                                   f"of VecNormalize statistics (loading it would run code from the file); if you "
                                   f"trust the file, load it with trust=True ({TRUST_ENV}=1)")

    def persistent_load(self, pid):
        raise BalanceEnvValueError(f"{self.path}: refused: the pickle holds a persistent id")


def read_vecnormalize_pkl(path: str | Path, trust: bool = False) -> ObsNormalization:
    """A ``vecnormalize.pkl``: restricted (see the module docstring), or with
    ``pickle.load`` when :func:`trusted`."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            if trusted(trust):
                from stable_baselines3.common.vec_env import VecNormalize

                warn_trusted(path, "pickle.load")
                vn = pickle.load(f)  # noqa: S301  (trusted by the caller)
                if not isinstance(vn, VecNormalize):
                    raise BalanceEnvValueError(f"{path} is not a VecNormalize statistics file (it holds a "
                                               f"{type(vn).__name__})")
                return ObsNormalization.from_vecnormalize(vn, path)
            obj = _StatsUnpickler(f, path).load()
    except BalanceEnvValueError:
        raise
    except Exception as exc:
        raise BalanceEnvValueError(f"{path} is not a valid VecNormalize statistics file "
                                   f"({type(exc).__name__}: {exc})") from exc
    return _from_records(obj, path)


def _from_records(obj, path: Path) -> ObsNormalization:
    def fail(why):
        raise BalanceEnvValueError(f"{path} is not a VecNormalize statistics file ({why})")

    if not isinstance(obj, _Record) or obj._where.rpartition(".")[2] != "VecNormalize":
        fail(f"it holds a {getattr(obj, '_where', type(obj).__name__)}")
    rms, ret = obj.get("obs_rms"), obj.get("ret_rms")
    if isinstance(rms, dict):
        fail("statistics of a Dict observation space; this project's observations are Box")
    for r in (rms, ret):
        if not isinstance(r, _Record) or r._where.rpartition(".")[2] != "RunningMeanStd":
            fail("no RunningMeanStd statistics")
    mean, var = np.asarray(rms.get("mean"), np.float64), np.asarray(rms.get("var"), np.float64)
    if mean.shape != var.shape or mean.dtype.kind != "f":
        fail(f"mean {mean.shape} and var {var.shape}")
    try:
        return ObsNormalization(RunningStats(mean, var, float(rms.get("count"))),
                                RunningStats(ret.get("mean"), ret.get("var"), float(ret.get("count"))),
                                float(obj.get("clip_obs")), float(obj.get("clip_reward")), float(obj.get("gamma")),
                                float(obj.get("epsilon")), bool(obj.get("norm_obs")), bool(obj.get("norm_reward")),
                                path)
    except (TypeError, ValueError) as exc:
        fail(f"{type(exc).__name__}: {exc}")


def read_obs_normalization(path: str | Path, trust: bool = False) -> ObsNormalization:
    """The statistics file ``path``: ``.npz`` (arrays) or ``.pkl`` (:func:`read_vecnormalize_pkl`)."""
    path = Path(path)
    if not path.is_file():
        raise BalanceEnvFileError(f"VecNormalize statistics not found: {path}")
    if path.suffix == ".npz":
        return read_vecnormalize_npz(path)
    return read_vecnormalize_pkl(path, trust)


def write_vecnormalize_npz(stats, path: str | Path) -> Path:
    """Write the statistics (an :class:`ObsNormalization` or an SB3 ``VecNormalize``) to
    ``path`` (``.npz``; atomically, as every run file: :func:`balance_env.fileio.atomic_file`)."""
    if not isinstance(stats, ObsNormalization):
        stats = ObsNormalization.from_vecnormalize(stats)
    arrays = stats.arrays()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path, "wb") as f:
        np.savez(f, **arrays)
    return path


def convert_vecnormalize(pkl: str | Path, npz: str | Path | None = None) -> Path:
    """Write ``vecnormalize.npz`` beside ``pkl`` (or to ``npz``) from a ``vecnormalize.pkl``
    read with the restricted unpickler (no code from the file runs)."""
    pkl = Path(pkl)
    out = Path(npz) if npz is not None else pkl.with_suffix(".npz")
    return write_vecnormalize_npz(read_vecnormalize_pkl(pkl), out)
