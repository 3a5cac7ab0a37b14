"""Hyperparameter files (``hyperparams/<algo>.yml``): entries, command-line overrides,
VecNormalize options.

An entry is looked up as ``<env id>-<action mode>``; for the env's default action mode
(``residual``) the entry keyed by the bare env id is used, which rl-baselines3-zoo reads
too (``python -m rl_zoo3.train --env <id> -conf hyperparams/ppo.yml``).  Such an entry
holds only what zoo understands: algorithm arguments, ``n_timesteps``, ``n_envs``,
``normalize``, ``env_kwargs`` and ``callback``; the zero-initialised start is asked for
there as ``callback: balance_env.agents.callbacks.ZeroInitCallback`` (train.py reads it
as ``zero_init: true``).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from balance_env.actions import ACTION_MODES as _ENV_ACTION_MODES
from balance_env.errors import BalanceEnvFileError, BalanceEnvKeyError, BalanceEnvValueError

__all__ = ["ALGO_NAMES", "ACTION_MODES", "DEFAULT_ACTION_MODE", "HYPERPARAMS_DIR", "RUN_KEYS",
           "ZERO_INIT_CALLBACK", "check_algo", "hyperparams_key", "load_hyperparams", "parse_key_values",
           "apply_overrides", "normalize_kwargs"]

ALGO_NAMES = ("ppo", "sac")
#: The env's action modes (one list: :data:`balance_env.actions.ACTION_MODES`).
ACTION_MODES = _ENV_ACTION_MODES
#: BalanceEnv's default ``action_mode``: its entry is keyed by the bare env id.
DEFAULT_ACTION_MODE = "residual"
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Entry keys that are not constructor arguments of the algorithm.
RUN_KEYS = ("n_timesteps", "n_envs", "normalize", "zero_init", "env_kwargs", "warmup", "save_replay_buffer")
#: rl-zoo3's ``callback`` value that asks for the zero-initialised start.
ZERO_INIT_CALLBACK = "balance_env.agents.callbacks.ZeroInitCallback"
_NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon")
_MERGED = ("policy_kwargs", "env_kwargs")


def check_algo(algo: str) -> str:
    if algo not in ALGO_NAMES:
        raise BalanceEnvValueError(f"unknown algorithm {algo!r}; expected one of: {', '.join(ALGO_NAMES)}")
    return algo


def hyperparams_key(env_id: str, action_mode: str, table: dict | None = None) -> str:
    """The entry a run reads: ``<env id>-<mode>``, or for the default action mode the bare
    ``<env id>`` (when ``table`` has no ``<env id>-residual``)."""
    keys = [f"{env_id}-{action_mode}"] + ([env_id] if action_mode == DEFAULT_ACTION_MODE else [])
    for key in keys:
        if table is not None and key in table:
            return key
    return keys[-1]


def _zoo_callback(entry: dict, where: str) -> None:
    """Turn rl-zoo3's ``callback`` key into ``zero_init`` (in place)."""
    if "callback" not in entry:
        return
    cb = entry.pop("callback")
    names = cb if isinstance(cb, list) else [cb]
    other = [n for n in names if n != ZERO_INIT_CALLBACK]
    if other:
        raise BalanceEnvValueError(f"{where}: callback {other!r} is not supported by train.py; the only "
                                   f"callback it reads is {ZERO_INIT_CALLBACK!r} (= zero_init: true)")
    entry.setdefault("zero_init", True)


def load_hyperparams(algo: str, env_id: str, action_mode: str, path: str | Path | None = None) -> dict:
    """The entry :func:`hyperparams_key` of ``hyperparams/<algo>.yml`` (or ``path``), a
    deep copy, with the defaults filled in."""
    algo = check_algo(algo)
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    try:
        with open(path) as f:
            table = yaml.safe_load(f) or {}
    except OSError as exc:
        raise BalanceEnvFileError(f"cannot read hyperparameter file {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise BalanceEnvValueError(f"hyperparameter file {path} is not valid YAML: {exc}") from exc
    if not isinstance(table, dict):
        raise BalanceEnvValueError(f"hyperparameter file {path} must map entry names to entries")
    key = hyperparams_key(env_id, action_mode, table)
    if key not in table:
        known = sorted(str(k) for k in table if not str(k).startswith("_"))
        raise BalanceEnvKeyError(f"no {algo} hyperparameters for {key!r} in {path}; known entries: "
                                 f"{', '.join(known)}")
    hp = copy.deepcopy(table[key])
    if not isinstance(hp, dict):
        raise BalanceEnvValueError(f"{path}: entry {key!r} must be a mapping, got {hp!r}")
    _zoo_callback(hp, f"{path}: entry {key!r}")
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
        raise BalanceEnvKeyError(f"{path}: entry {key!r} has no n_timesteps")
    return hp


def parse_key_values(items: list[str] | None) -> dict:
    """``["n_steps=128", "policy_kwargs={net_arch: [64, 64]}"]`` → dict (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BalanceEnvValueError(f"hyperparameter override {item!r} must look like KEY=VALUE")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise BalanceEnvValueError(f"hyperparameter override {item!r}: value is not valid YAML ({exc})") from exc
    return out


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
        bad = set(norm) - set(_NORMALIZE_KEYS)
        if bad:
            raise BalanceEnvValueError(f"unknown normalize option(s) {sorted(bad)}; allowed: {list(_NORMALIZE_KEYS)}")
        return {"norm_obs": True, "norm_reward": False, **norm}
    raise BalanceEnvValueError(f"normalize must be true, false or a dict of VecNormalize options, got {norm!r}")
