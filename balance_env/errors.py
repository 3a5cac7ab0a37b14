"""The package's exceptions: one base, :class:`BalanceEnvError`, for everything it raises
on purpose.

Each concrete class also subclasses the built-in a caller would expect
(``ValueError``, ``TypeError``, ``KeyError``, ``FileNotFoundError``, ``RuntimeError``),
so ``except ValueError`` keeps working while ``except BalanceEnvError`` catches them all.
Library code never raises ``SystemExit``; the command-line front ends turn these into
messages and exit codes.
"""

from __future__ import annotations

import difflib
import re

__all__ = [
    "BalanceEnvError", "BalanceEnvValueError", "BalanceEnvTypeError", "BalanceEnvKeyError",
    "BalanceEnvFileError", "BalanceEnvRuntimeError", "BalanceEnvLockedError",
]


class BalanceEnvError(Exception):
    """Base of every error ``balance_env`` raises on purpose."""


class BalanceEnvValueError(BalanceEnvError, ValueError):
    """A value out of its allowed set or range (the message names it and what is allowed)."""


class BalanceEnvTypeError(BalanceEnvError, TypeError):
    """An argument of the wrong type (the message names it and the allowed types)."""


class BalanceEnvKeyError(BalanceEnvError, KeyError):
    """An unknown name (a joint, a body, a controller); the message lists those that exist."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0]) if self.args else ""


class BalanceEnvFileError(BalanceEnvError, FileNotFoundError):
    """A file that should exist does not, or cannot be read as what it should be."""


class BalanceEnvRuntimeError(BalanceEnvError, RuntimeError):
    """An operation called in the wrong state (e.g. ``step`` before ``reset``)."""


class BalanceEnvLockedError(BalanceEnvError, RuntimeError):
    """A folder another live process is writing (it holds the folder's lock,
    :func:`balance_env.fileio.folder_lock`); ``pid`` is that process's id (``None`` if
    unknown) and ``path`` the folder."""

    def __init__(self, message: str, path=None, pid: int | None = None):
        super().__init__(message)
        self.path, self.pid = path, pid


__all__ += ["did_you_mean"]


def did_you_mean(word, choices, cutoff: float = 0.6) -> str:
    """The end of an "unknown name" message: ``"; did you mean 'residual'?"`` for the
    name of ``choices`` closest to ``word`` (:func:`difflib.get_close_matches`, case
    ignored, ``cutoff`` its similarity threshold), or ``""`` when none is close or
    ``word`` is not a string.

    A choice whose last part (after a ``/`` or ``:``) is ``word`` itself comes first:
    ``HOAP1Stand-v2`` (no namespace) suggests ``balance_env/HOAP1Stand-v2`` and
    ``stand_residual_ppo`` (no algorithm) ``ppo:stand_residual_ppo``."""
    if not isinstance(word, str) or not word.strip():
        return ""
    by_lower: dict[str, str] = {}
    for c in choices:
        if isinstance(c, str) and c != word:
            by_lower.setdefault(c.lower(), c)
    key = word.strip().lower()
    tail = [c for low, c in by_lower.items() if re.split(r"[/:]", low)[-1] == key and low != key]
    found = tail[:1] or [by_lower[m] for m in difflib.get_close_matches(key, list(by_lower), n=1, cutoff=cutoff)]
    return f"; did you mean {found[0]!r}?" if found else ""
