"""The typed run configuration of train.py: :class:`RunConfig` (what is trained, with
which hyperparameters and seeds) and :class:`TrainingOptions` (evaluation, checkpoints,
device).

``RUN/config.yml`` is :meth:`RunConfig.to_dict`; :meth:`RunConfig.from_dict` reads one
back and refuses unknown or misspelled keys (naming them and listing the allowed ones).
:meth:`RunConfig.validate` checks every value, including the hyperparameter names
against the algorithm's constructor and policy, before an env or a model is built.
"""

from __future__ import annotations

import copy
import dataclasses
import platform
from typing import Any

import gymnasium
import mujoco
import numba
import numpy
import scipy

import balance_env
from balance_env.errors import BalanceEnvValueError

from .hparams import ACTION_MODES, ALGO_NAMES, normalize_kwargs
from .models import check_hyperparams
from .seeds import SEED_STRIDE, check_seed, eval_env_seed, train_env_seed

__all__ = ["ConfigError", "TrainingOptions", "RunConfig", "versions", "VERSION_KEYS", "version_changes"]

#: Packages whose version a resume must not change (a different release changes the numbers).
VERSION_KEYS = ("mujoco", "numpy", "numba", "scipy", "torch", "stable_baselines3", "gymnasium")


class ConfigError(BalanceEnvValueError):
    """A bad command line or config; train.py reports it as ``train.py: error: ...``."""


def _unknown(given, allowed, where: str) -> None:
    bad = [k for k in given if k not in allowed]
    if bad:
        raise ConfigError(f"unknown key(s) {', '.join(map(repr, bad))} in {where}; allowed: {', '.join(allowed)}")


def _int(v, name: str, lo: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v < lo:
        raise ConfigError(f"{name} must be an integer >= {lo}, got {v!r}")
    return v


@dataclasses.dataclass
class TrainingOptions:
    """How a run is trained and logged (not what is learnt): every ``eval_freq`` env steps
    ``eval_episodes`` episodes on the held-out eval env (0 = never), a checkpoint every
    ``checkpoint_freq`` steps (0 = never), the torch device and intra-op threads, the
    TensorBoard folder (None: ``RUN/tensorboard``), and the vector env of the training
    envs (``vec_env``: ``auto`` = SubprocVecEnv when ``n_envs > 1``, else DummyVecEnv;
    ``dummy``: all envs in the learner's process; ``subproc``: one process per env).  The
    vector env changes the speed only: the same seeds give the same run either way."""

    eval_freq: int = 25_000
    eval_episodes: int = 5
    checkpoint_freq: int = 100_000
    device: str = "cpu"
    torch_threads: int = 1
    tensorboard_log: str | None = None
    vec_env: str = "auto"

    VEC_ENVS = ("auto", "dummy", "subproc")

    @classmethod
    def from_dict(cls, d: dict | None, where: str = "training") -> TrainingOptions:
        d = dict(d or {})
        _unknown(d, [f.name for f in dataclasses.fields(cls)], where)
        return cls(**d)

    def validate(self) -> None:
        for name, lo in (("eval_freq", 0), ("eval_episodes", 1), ("checkpoint_freq", 0), ("torch_threads", 1)):
            _int(getattr(self, name), name.replace("_", "-"), lo)
        if not isinstance(self.device, str):
            raise ConfigError(f"device must be a string such as 'cpu' or 'cuda', got {self.device!r}")
        if self.vec_env not in self.VEC_ENVS:
            raise ConfigError(f"vec_env must be one of {', '.join(self.VEC_ENVS)}, got {self.vec_env!r}")
        if self.tensorboard_log is not None and not isinstance(self.tensorboard_log, str):
            raise ConfigError(f"tensorboard_log must be a folder name or null, got {self.tensorboard_log!r}")


@dataclasses.dataclass
class RunConfig:
    """Everything a run uses (``RUN/config.yml``).

    ``hyperparams`` is the entry of the hyperparameter file without ``n_timesteps``,
    ``n_envs`` and ``env_kwargs`` (top-level fields here); ``seeds`` is derived
    (:meth:`validate` fills it from ``seed``, ``n_envs`` and ``seeds["first_rank"]``).
    The fields from ``source`` on record where the run came from (informational)."""

    algo: str
    env_id: str
    action_mode: str
    seed: int
    n_timesteps: int
    n_envs: int
    env_kwargs: dict
    hyperparams: dict
    training: TrainingOptions = dataclasses.field(default_factory=TrainingOptions)
    seeds: dict = dataclasses.field(default_factory=lambda: {"first_rank": 0})
    source: dict | None = None
    effective_hyperparams: dict | None = None
    env_spec: dict | None = None
    versions: dict | None = None
    command: str | None = None
    argv: list | None = None
    created: str | None = None
    resumed: list = dataclasses.field(default_factory=list)

    REQUIRED = ("algo", "env_id", "action_mode", "seed", "n_timesteps", "n_envs", "env_kwargs", "hyperparams")

    @classmethod
    def fields(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, d: Any, where: str = "config") -> RunConfig:
        """A config from its dict (``config.yml``); unknown keys and missing required
        ones are :class:`ConfigError`."""
        if not isinstance(d, dict):
            raise ConfigError(f"{where} is not a train.py config (a mapping with {', '.join(cls.REQUIRED)})")
        missing = [k for k in cls.REQUIRED if k not in d]
        if missing:
            raise ConfigError(f"{where} is not a train.py config: missing {', '.join(missing)}")
        _unknown(d, cls.fields(), where)
        d = copy.deepcopy(d)
        d["training"] = TrainingOptions.from_dict(d.get("training"), f"{where}: training")
        d.setdefault("seeds", {"first_rank": 0})
        d["resumed"] = d.get("resumed") or []
        return cls(**d)

    def to_dict(self) -> dict:
        d = {f: copy.deepcopy(getattr(self, f)) for f in self.fields()}
        d["training"] = dataclasses.asdict(self.training)
        return d

    def hyperparams_entry(self) -> dict:
        """The flat hyperparameter entry (as in the YAML)."""
        return {**self.hyperparams, "n_timesteps": self.n_timesteps, "n_envs": self.n_envs,
                "env_kwargs": self.env_kwargs}

    def normalize(self) -> dict | None:
        return normalize_kwargs(self.hyperparams_entry())

    def validate(self) -> RunConfig:
        """Check every value (raises :class:`ConfigError`) and fill ``seeds``; returns self."""
        if self.algo not in ALGO_NAMES:
            raise ConfigError(f"unknown algo {self.algo!r}; expected one of: {', '.join(ALGO_NAMES)}")
        if self.action_mode not in ACTION_MODES:
            raise ConfigError(f"unknown action mode {self.action_mode!r}; allowed: {', '.join(ACTION_MODES)}")
        if not isinstance(self.env_id, str):
            raise ConfigError(f"env_id must be a string, got {self.env_id!r}")
        try:
            check_seed(self.seed)
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc
        _int(self.n_timesteps, "n_timesteps", 1)
        _int(self.n_envs, "n_envs", 1)
        self.training.validate()
        if not isinstance(self.env_kwargs, dict):
            raise ConfigError(f"env_kwargs must be a mapping, got {self.env_kwargs!r}")
        if "action_mode" in self.env_kwargs:
            raise ConfigError("set the action mode with --action-mode (action_mode), not in env_kwargs")
        if not isinstance(self.hyperparams, dict):
            raise ConfigError(f"hyperparams must be a mapping, got {self.hyperparams!r}")
        try:
            normalize_kwargs(self.hyperparams)
            check_hyperparams(self.algo, self.hyperparams)
        except (ValueError, TypeError) as exc:
            raise ConfigError(str(exc)) from exc
        self.seeds = self._seeds()
        return self

    def _seeds(self) -> dict:
        if not isinstance(self.seeds, dict):
            raise ConfigError(f"seeds must be a mapping, got {self.seeds!r}")
        s, r0, n = self.seed, self.seeds.get("first_rank", 0), self.n_envs
        _int(r0, "seeds.first_rank", 0)
        if r0 + n > SEED_STRIDE:
            raise ConfigError(f"too many env ranks for seed {s} ({r0 + n} > {SEED_STRIDE}); start a new run")
        return {"model": s, "first_rank": r0, "train_envs": [train_env_seed(s, r0 + i) for i in range(n)],
                "eval_env": eval_env_seed(s)}


def versions() -> dict:
    """Versions of Python and of the packages a run's numbers depend on."""
    import stable_baselines3
    import torch

    return {"python": platform.python_version(), "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "numpy": numpy.__version__,
            "mujoco": mujoco.__version__, "numba": numba.__version__, "scipy": scipy.__version__,
            "balance_env": balance_env.__version__}


def version_changes(old: dict | None, new: dict) -> list[str]:
    """``"mujoco 4.0.1 -> 4.1.0"`` for every :data:`VERSION_KEYS` package whose recorded
    version differs (packages the old record lacks are not compared)."""
    old = old or {}
    return [f"{k} {old[k]} -> {new.get(k)}" for k in VERSION_KEYS if k in old and str(old[k]) != str(new.get(k))]
