"""The benchmark's ``ppo:`` and ``sac:`` policies: the :class:`balance_env.policies.PolicyLoader`
of each algorithm (:data:`ppo`, :data:`sac`), which ``pyproject.toml`` registers in the
entry-point group ``balance_env.policies``.  The core resolves ``ppo:NAME`` through them
and never imports this package.

A name is ``ALGO:NAME`` (a bundled agent, :func:`~.loading.bundled_agents`) or
``ALGO:PATH`` (a model zip, ``.zip`` may be left out, or a run folder); see
:func:`~.loading.agent_model_path`.  The policy is the :class:`~.loading.Agent` that
:func:`~.loading.load_agent` loads (nothing from the files is unpickled unless trusted).

Importing this module imports neither torch nor SB3; :meth:`SB3PolicyLoader.check`
imports neither either (it only finds out whether they are installed).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import zipfile
from pathlib import Path
from typing import Any

import yaml

from balance_env.errors import BalanceEnvFileError, BalanceEnvTypeError, BalanceEnvValueError

from .files import find_companion, find_run_config, find_vecnormalize, zoo_params_dir
from .loading import Agent, agent_model_path, bundled_agents, load_agent
from .safeload import check_saved_algo, read_obs_normalization, trusted

__all__ = ["SB3PolicyLoader", "ppo", "sac", "RL_MODULES"]

#: What the ``rl`` extra installs that loading an agent needs.
RL_MODULES = ("stable_baselines3", "torch")


def _missing(modules: tuple[str, ...]) -> list[str]:
    out = []
    for mod in modules:
        try:
            if importlib.util.find_spec(mod) is None:
                out.append(mod)
        except (ImportError, ValueError):  # ValueError: a module set to None in sys.modules
            out.append(mod)
    return out


class SB3PolicyLoader:
    """The policies ``<algo>:NAME`` / ``<algo>:PATH`` of one SB3 algorithm."""

    def __init__(self, algo: str):
        self.algo = algo

    def __repr__(self):
        return f"SB3PolicyLoader({self.algo!r})"

    def _require_rl(self, name: str) -> None:
        missing = _missing(RL_MODULES)
        if missing:
            raise BalanceEnvValueError(f"controller {name!r} needs the rl extra (pip install 'balance_env[rl]'): "
                                       f"{', '.join(missing)} not installed")

    @staticmethod
    def path(name: str) -> Path:
        """The model file that ``name``'s ``PATH`` (or bundled ``NAME``) part names."""
        return agent_model_path(name.partition(":")[2])

    def check(self, name: str, action_mode: str | None = None) -> None:
        """A clear error for a missing agent file, an unreadable model archive, a model that
        says nothing of its action mode (no ``config.yml``, no rl-zoo3 ``args.yml``) when
        ``action_mode`` is not given either, (unless trusted: ``BALANCE_ENV_TRUST_AGENT=1``)
        VecNormalize statistics that the safe loader refuses, or the rl extra missing.
        Cheap: no model is loaded (no torch)."""
        if not name.partition(":")[2]:
            raise BalanceEnvValueError(f"controller {name!r} has no model path after the ':'")
        path = self.path(name)
        if not path.is_file():
            raise BalanceEnvFileError(f"agent file not found: {path} (controller {name!r}; a bundled agent is "
                                      f"ALGO:NAME, else ALGO:PATH to a model.zip)")
        _check_model_zip(name, path)
        if action_mode is None and find_run_config(path) is None and zoo_params_dir(path) is None:
            raise BalanceEnvValueError(f"{path}: no config.yml beside it or above it and no rl-zoo3 args.yml "
                                       f"(controller {name!r}); give the model's action mode "
                                       f"(--agent-action-mode) and env kwargs (--agent-env-kwargs)")
        stats, _ = find_vecnormalize(path)
        if stats is not None and not trusted():
            read_obs_normalization(stats)  # a refused pickle fails here, before any episode
        self._require_rl(name)

    def fingerprint(self, name: str) -> str:
        """SHA-256 (16 hex digits) of the files that decide an agent's actions: the model,
        its VecNormalize statistics and its run's ``config.yml`` (those that exist).  A
        retrained agent under the same name gets another fingerprint."""
        path = self.path(name)
        # the .pkl where there is one (so that an agent's fingerprint did not change when its
        # .npz was added beside it), else the .npz
        stats = find_companion(path, "vecnormalize")[0] or find_companion(path, "vecnormalize", "npz")[0]
        h = hashlib.sha256()
        for p in (path, stats, find_run_config(path)):
            if p is not None and Path(p).is_file():
                h.update(Path(p).name.encode())
                h.update(Path(p).read_bytes())
        return h.hexdigest()[:16]

    def load(self, name: str, action_mode: str | None = None, env_kwargs: dict | None = None) -> Agent:
        """The agent (:func:`~.loading.load_agent` of the model file ``name`` names)."""
        self._require_rl(name)
        kw: dict[str, Any] = {}
        if action_mode is not None:
            kw["action_mode"] = action_mode
        if env_kwargs is not None:
            if not isinstance(env_kwargs, dict):
                raise BalanceEnvTypeError(f"env_kwargs must be a dict, got {type(env_kwargs).__name__}")
            kw["env_kwargs"] = dict(env_kwargs)
        return load_agent(f"{self.algo}:{self.path(name)}", **kw)

    def bundled(self, suite: str | None = None) -> list[str]:
        """``<algo>:NAME`` of every bundled agent of this algorithm, sorted by name; with
        ``suite``, only those trained on that suite's pattern (Stand ids for the stand-*
        suites, Walk ids for the walk-* suites; all for the envelope)."""
        out = []
        for name, model in sorted(bundled_agents().items()):
            cfg_path = model.parent / "config.yml"
            cfg = yaml.safe_load(cfg_path.read_text()) if cfg_path.is_file() else {}
            if cfg.get("algo", "ppo") != self.algo:
                continue
            env_id = str(cfg.get("env_id", ""))
            if suite is not None and suite != "envelope":
                if ("Stand" if suite.startswith("stand") else "Walk") not in env_id:
                    continue
            out.append(f"{self.algo}:{name}")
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
            data = json.loads(z.read("data"))
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, BalanceEnvValueError):
            raise
        raise BalanceEnvValueError(f"{path} is not a readable SB3 model zip ({type(exc).__name__}: {exc}; "
                                   f"controller {name!r})") from exc
    check_saved_algo(path, data, name.partition(":")[0].strip().lower(), name)


#: The ``ppo:`` policies (entry point ``balance_env.policies``: ``ppo``).
ppo = SB3PolicyLoader("ppo")
#: The ``sac:`` policies (entry point ``balance_env.policies``: ``sac``).
sac = SB3PolicyLoader("sac")
