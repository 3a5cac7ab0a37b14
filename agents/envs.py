"""Training envs: BLAS thread limits, ``gym.make`` wrapped in a Monitor, and the
picklable factory that (Subproc|Dummy)VecEnv workers call.

SB3 is imported inside the functions that need it: importing this module stays light.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import signal
from pathlib import Path

import gymnasium as gym

import balance_env  # noqa: F401  (registers the ids)
from balance_env.errors import BalanceEnvValueError

__all__ = ["limit_threads", "make_env", "EnvFactory", "make_vec_env"]

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def limit_threads(n: int = 1) -> list[str]:
    """Limit BLAS (OpenBLAS, as loaded by numpy and scipy) to ``n`` threads in this
    process, and set the usual variables for child processes.

    The balancer does many tiny linear-algebra calls per 1 ms tick; with OpenBLAS's
    default thread pool on a loaded machine an env step is many times slower.
    Environment variables already set are kept.  Returns the libraries that were limited.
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


def make_env(env_id: str, action_mode: str, env_kwargs: dict | None = None, monitor_file: str | None = None):
    """``gym.make(env_id, action_mode=..., **env_kwargs)`` wrapped in a Monitor."""
    from stable_baselines3.common.monitor import Monitor

    kwargs = dict(env_kwargs or {})
    if "action_mode" in kwargs:
        raise BalanceEnvValueError("pass the action mode as action_mode, not inside env_kwargs")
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

    if not isinstance(n_envs, int) or isinstance(n_envs, bool) or n_envs < 1:
        raise BalanceEnvValueError(f"n_envs must be a positive integer, got {n_envs!r}")
    subproc = n_envs > 1 if subproc is None else subproc
    fns = []
    for i in range(n_envs):
        mon = str(Path(monitor_dir) / f"{prefix}_{i}") if monitor_dir is not None else None
        fns.append(EnvFactory(env_id, action_mode, dict(env_kwargs or {}), mon, worker=subproc))
    return SubprocVecEnv(fns) if subproc else DummyVecEnv(fns)
