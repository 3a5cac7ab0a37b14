"""Policies by name: the registry of policy loaders, through which the benchmark scores a
learned controller (``ppo:NAME``, ``sac:PATH``, or any other ``PREFIX:REST``) without the
core importing the package that trains or loads it.

A **policy** (:class:`Policy`) maps an observation of a :class:`~balance_env.env.BalanceEnv`
to an action (``predict(obs)``, deterministic) and says which env it acts in: ``env_id``
(a registered id, or None), ``action_mode`` and ``env_kwargs`` (the env arguments it
was trained with).

A **policy loader** (:class:`PolicyLoader`) resolves the names of one prefix: ``check``
(cheap, up front: the name resolves, its files are readable, what the loader needs is
installed), ``fingerprint`` (what decides the policy's actions, hashed: a results
folder records it), ``load`` (the policy) and ``bundled`` (the names of the policies
that come with it, optionally for one suite).

Loaders are found, at first use, in the entry-point group :data:`ENTRY_POINT_GROUP`
(``balance_env.policies``; the entry point's name is the prefix, its object a loader or a
zero-argument factory of one), and registered in-process with
:func:`register_policy_loader` (which wins over an entry point of the same prefix).
``balance_env.agents`` registers ``ppo`` and ``sac`` this way (``pyproject.toml``); no
module of the core imports it.  An entry point that fails to load is remembered with
its error: a name with its prefix then fails with that error (e.g. the missing extra)
rather than as an unknown controller.
"""

from __future__ import annotations

import threading
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

from .errors import BalanceEnvTypeError, BalanceEnvValueError

__all__ = ["ENTRY_POINT_GROUP", "Policy", "PolicyLoader", "register_policy_loader", "unregister_policy_loader",
           "policy_loaders", "policy_loader", "is_policy_name", "load_policy", "refresh_policy_loaders",
           "loader_errors"]

#: The entry-point group of policy loaders (name: the prefix; object: a loader, or a factory of one).
ENTRY_POINT_GROUP = "balance_env.policies"
_METHODS = ("check", "fingerprint", "load", "bundled")


@runtime_checkable
class Policy(Protocol):
    """What the benchmark runs: ``predict(obs) -> action`` in the env that ``env_id``
    (None: none registered), ``action_mode`` and ``env_kwargs`` describe."""

    env_id: str | None
    action_mode: str
    env_kwargs: dict

    def predict(self, obs) -> Any: ...


@runtime_checkable
class PolicyLoader(Protocol):
    """Resolves the policy names of one prefix (``PREFIX:REST``)."""

    def check(self, name: str, action_mode: str | None = None) -> None:
        """Raise a clear :class:`~balance_env.errors.BalanceEnvError` if ``name`` cannot be
        loaded (given ``action_mode`` for a policy that does not record its own); cheap."""

    def fingerprint(self, name: str) -> str:
        """A short hash of what decides the policy's actions (another policy under the same
        name gets another fingerprint)."""

    def load(self, name: str, action_mode: str | None = None, env_kwargs: dict | None = None) -> Policy:
        """The policy ``name`` (``action_mode`` / ``env_kwargs``: for a policy saved without them)."""

    def bundled(self, suite: str | None = None) -> list[str]:
        """The full names of the policies that come with the loader (for ``suite``: those
        meant for it), sorted."""


_lock = threading.RLock()
_registered: dict[str, PolicyLoader] = {}
_from_entry_points: dict[str, PolicyLoader] | None = None
_errors: dict[str, str] = {}


def _check_prefix(prefix) -> str:
    if not isinstance(prefix, str) or not prefix or ":" in prefix or prefix != prefix.strip().lower():
        raise BalanceEnvValueError(f"a policy prefix is a non-empty lower-case string without ':', got {prefix!r}")
    return prefix


def _check_loader(prefix: str, loader) -> PolicyLoader:
    missing = [m for m in _METHODS if not callable(getattr(loader, m, None))]
    if missing:
        raise BalanceEnvTypeError(f"policy loader {prefix!r} ({loader!r}) lacks {', '.join(missing)}: a loader has "
                                  f"{', '.join(_METHODS)} (balance_env.policies.PolicyLoader)")
    return loader


def register_policy_loader(prefix: str, loader: PolicyLoader) -> None:
    """Resolve ``PREFIX:REST`` names with ``loader`` in this process (over an entry point
    of the same prefix)."""
    prefix = _check_prefix(prefix)
    with _lock:
        _registered[prefix] = _check_loader(prefix, loader)


def unregister_policy_loader(prefix: str) -> None:
    """Undo :func:`register_policy_loader` (an entry point of the prefix applies again)."""
    with _lock:
        _registered.pop(prefix, None)


def refresh_policy_loaders() -> None:
    """Read the entry points of :data:`ENTRY_POINT_GROUP` again (e.g. after installing a
    package that adds one)."""
    global _from_entry_points
    with _lock:
        _from_entry_points = None
        _errors.clear()


def _entry_point_loaders() -> dict[str, PolicyLoader]:
    global _from_entry_points
    with _lock:
        if _from_entry_points is None:
            found: dict[str, PolicyLoader] = {}
            for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
                if ep.name in found:
                    continue
                try:
                    obj = ep.load()
                    if not callable(getattr(obj, "load", None)) and callable(obj):
                        obj = obj()  # a factory
                    found[ep.name] = _check_loader(_check_prefix(ep.name), obj)
                except Exception as exc:  # noqa: BLE001  (kept and reported when the prefix is used)
                    _errors[ep.name] = f"the policy loader {ep.name!r} ({ep.value}) could not be loaded: " \
                                       f"{type(exc).__name__}: {exc}"
            _from_entry_points = found
        return _from_entry_points


def policy_loaders() -> dict[str, PolicyLoader]:
    """Prefix -> loader, sorted by prefix: the entry points', then this process's own."""
    with _lock:
        loaders = {**_entry_point_loaders(), **_registered}
    return dict(sorted(loaders.items()))


def loader_errors() -> dict[str, str]:
    """Prefix -> why its entry point did not load (and no in-process loader replaces it)."""
    with _lock:
        loaders = policy_loaders()
        return {p: e for p, e in sorted(_errors.items()) if p not in loaders}


def _prefix(name) -> str | None:
    if not isinstance(name, str):
        return None
    prefix, sep, _ = name.partition(":")
    return prefix if sep else None


def is_policy_name(name) -> bool:
    """Whether ``name`` is ``PREFIX:REST`` with a known prefix (also one whose loader
    failed to load: using it reports why)."""
    prefix = _prefix(name)
    return prefix is not None and (prefix in policy_loaders() or prefix in loader_errors())


def policy_loader(name: str) -> PolicyLoader:
    """The loader of ``name``'s prefix; a :class:`~balance_env.errors.BalanceEnvValueError`
    naming the known prefixes, or why the prefix's loader did not load."""
    prefix = _prefix(name)
    loaders = policy_loaders()
    if prefix in loaders:
        return loaders[prefix]
    failed = loader_errors()
    if prefix in failed:
        raise BalanceEnvValueError(f"policy {name!r}: {failed[prefix]}")
    known = ", ".join(f"{p}:" for p in loaders) or "none"
    raise BalanceEnvValueError(f"policy {name!r}: unknown prefix {prefix!r} (a policy is PREFIX:NAME; known "
                               f"prefixes: {known}; loaders come from the {ENTRY_POINT_GROUP!r} entry points, e.g. "
                               f"ppo: and sac: with balance_env's rl extra: pip install 'balance_env[rl]')")


def load_policy(name: str, **options) -> Policy:
    """The policy ``name`` (``PREFIX:REST``) from its prefix's loader; ``options``
    (``action_mode``, ``env_kwargs``) go to :meth:`PolicyLoader.load`."""
    return policy_loader(name).load(name, **options)
