"""SB3 models: the algorithm classes (PPO, and SAC with a policy warm-up), constructor
arguments from a hyperparameter entry (checked against the class before anything is
built), and the zero-initialised start.

Zero-initialised start: a zero action is the pure method (the balancer unchanged, bit for
bit).  :func:`zero_init_policy` zeroes the weights and bias of the mean-action layer (PPO
``policy.action_net``, SAC ``actor.mu``), so the untrained agent's deterministic action
is exactly 0 whatever the observation, and learning starts from the method.

SB3 and torch are imported inside the functions: importing this module stays light.
"""

from __future__ import annotations

import inspect

from balance_env.errors import BalanceEnvTypeError, BalanceEnvValueError

from .hparams import RUN_KEYS, check_algo
from .plain import to_plain

__all__ = ["ACTIVATIONS", "get_algo_class", "allowed_hyperparams", "check_hyperparams", "algo_kwargs",
           "effective_hyperparams", "zero_init_policy", "build_model"]

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
#: Constructor arguments train.py sets itself (not hyperparameters).
_NOT_HYPERPARAMS = {"self", "policy", "env", "verbose", "device", "seed", "tensorboard_log", "_init_setup_model",
                    "kwargs"}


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
    """``"ppo"`` → ``stable_baselines3.PPO``; ``"sac"`` → ``BalanceSAC`` (a SAC)."""
    algo = check_algo(algo)
    if algo not in _ALGO_CACHE:
        try:
            import stable_baselines3  # noqa: F401
            import torch  # noqa: F401
        except ImportError as exc:
            raise ImportError(f"the RL agents need the rl extra (pip install 'balance_env[rl]'): {exc}") from exc
        if algo == "ppo":
            from stable_baselines3 import PPO

            _ALGO_CACHE[algo] = PPO
        else:
            _ALGO_CACHE[algo] = _sac_class()
    return _ALGO_CACHE[algo]


def allowed_hyperparams(algo: str) -> tuple[set[str], set[str]]:
    """(entry keys, ``policy_kwargs`` keys) that ``algo`` accepts with ``MlpPolicy``."""
    cls = get_algo_class(algo)
    keys = {k for k in inspect.signature(cls.__init__).parameters if k not in _NOT_HYPERPARAMS}
    keys |= set(RUN_KEYS) | {"policy"}
    policy_cls = cls.policy_aliases["MlpPolicy"]
    pkeys = {k for k in inspect.signature(policy_cls.__init__).parameters
             if k not in {"self", "observation_space", "action_space", "lr_schedule"}}
    return keys, pkeys


def check_hyperparams(algo: str, hp: dict) -> None:
    """Raise :class:`BalanceEnvValueError` for a key ``algo`` does not take (naming it and
    listing the allowed ones), before a model is built."""
    keys, pkeys = allowed_hyperparams(algo)
    bad = sorted(set(hp) - keys)
    if bad:
        raise BalanceEnvValueError(f"unknown {algo} hyperparameter(s) {', '.join(bad)}; allowed: "
                                   f"{', '.join(sorted(keys))}")
    if hp.get("policy", "MlpPolicy") != "MlpPolicy":
        raise BalanceEnvValueError(f"policy must be 'MlpPolicy' (observations are flat vectors), got "
                                   f"{hp['policy']!r}")
    for key in ("zero_init", "save_replay_buffer"):
        if key in hp and not isinstance(hp[key], bool):
            raise BalanceEnvTypeError(f"{key} must be true or false, got {hp[key]!r}")
    if hp.get("warmup", "random") not in ("policy", "random"):
        raise BalanceEnvValueError(f"warmup must be 'policy' or 'random', got {hp['warmup']!r}")
    if algo != "sac" and ("warmup" in hp or "save_replay_buffer" in hp):
        raise BalanceEnvValueError("warmup and save_replay_buffer apply to sac only")
    pk = hp.get("policy_kwargs") or {}
    if not isinstance(pk, dict):
        raise BalanceEnvTypeError(f"policy_kwargs must be a mapping, got {pk!r}")
    bad = sorted(set(pk) - pkeys)
    if bad:
        raise BalanceEnvValueError(f"unknown {algo} policy_kwargs {', '.join(bad)}; allowed: "
                                   f"{', '.join(sorted(pkeys))}")
    algo_kwargs(algo, hp)


def _schedule(value):
    if isinstance(value, str):
        if value.startswith("lin_"):
            from stable_baselines3.common.utils import LinearSchedule

            return LinearSchedule(float(value[4:]), 0.0, 1.0)
        try:
            return float(value)
        except ValueError:
            raise BalanceEnvValueError(f"a schedule must be a number or 'lin_<x>', got {value!r}") from None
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
            raise BalanceEnvValueError(f"unknown activation_fn {act!r}; allowed: {', '.join(ACTIVATIONS)}")
        pk["activation_fn"] = table[act]
    kw["policy_kwargs"] = pk
    for k in ("learning_rate", "clip_range", "clip_range_vf"):
        if k in kw and kw[k] is not None:
            kw[k] = _schedule(kw[k])
    if algo == "sac" and isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])
    return kw


def effective_hyperparams(algo: str, hp: dict) -> dict:
    """Every constructor argument of the algorithm as this SB3 version will use it (the
    entry's values over SB3's defaults); informational: reruns read the entry."""
    cls = get_algo_class(algo)
    eff = {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
           if k not in _NOT_HYPERPARAMS and p.default is not inspect.Parameter.empty}
    given = {k: v for k, v in hp.items() if k not in RUN_KEYS and k != "policy"}
    return to_plain({**eff, **given})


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
                raise BalanceEnvValueError("zero_init with gSDE is not supported")
            actor.mu.weight.zero_()
            actor.mu.bias.zero_()
            if log_std_init is not None:
                actor.log_std.weight.zero_()
                actor.log_std.bias.fill_(float(log_std_init))
        else:
            raise BalanceEnvTypeError(f"zero_init_policy supports PPO and SAC, got {type(model).__name__}")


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
            raise BalanceEnvValueError(f"warmup must be 'policy' or 'random', got {warmup!r}")
        model.random_warmup = warmup == "random"
    return model
